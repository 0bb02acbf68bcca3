"""The smallest configs that still run a whole outer iteration.

Tests that compile the same program share one config from here, so that
all but the first find it in the test run's compilation cache
(tests/conftest.py) instead of compiling it again.
"""

# brownian_gmaze with no escape expansions (each would compile another
# Brownian rollout); every test of it runs SEEDS seeds as one sweep.
BROWNIAN_GMAZE = dict(num_envs=12, policy_iterations=2, num_new_starts=16,
                      num_old_starts=8, brownian_horizon=10,
                      brownian_rollouts=8, brownian_rounds=2,
                      num_eval_starts=20, horizon=60, eval_every=1,
                      brownian_escape_factor=1)
SEEDS = 2


def as_flags(config: dict) -> list[str]:
  """['--field', 'value', ...], as the launcher takes overrides."""
  return [a for k, v in config.items() for a in (f'--{k}', str(v))]


def as_pairs(config: dict) -> list[str]:
  """['field=value', ...], as `benchmarks/outer_iteration.py --set` takes them."""
  return [f'{k}={v}' for k, v in config.items()]
