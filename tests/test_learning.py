"""End-to-end learning: the quick-start presets reach the issue's coverage bar.

PPO runs in the default suite (until it reaches the bar, within 60
iterations; 1.5-4 minutes on 2 CPU cores); TRPO is marked slow (`pytest -m
slow`), its recorded run is in the README.
"""

import jax
import pytest

from train import presets


def _coverage_reached(name: str, bar: float) -> float:
  """Trains preset `name` until its coverage reaches `bar` (checked after
  each iteration; the metric is measured every eval_every) or its
  iterations run out, and returns the last coverage."""
  exp = presets.build_experiment(presets.PRESETS[name](), name)
  state = jax.jit(exp.init)(jax.random.PRNGKey(0))
  step = jax.jit(exp.step)
  coverage = 0.0
  for steps in range(1, exp.num_iterations + 1):
    state, metrics = step(state)
    coverage = float(metrics['coverage'])
    if coverage >= bar:
      break
  assert int(state.iteration) == steps
  return coverage


@pytest.mark.optimized
def test_ppo_point_mass_reaches_coverage_0_9():
  # Stopping at the bar keeps the claim (the quick-start preset gets there
  # within its iterations) and skips the iterations after it.
  assert _coverage_reached('point_ppo', 0.9) >= 0.9


@pytest.mark.slow
@pytest.mark.optimized
def test_trpo_point_mass_reaches_coverage_0_9():
  assert _coverage_reached('point_trpo', 0.9) >= 0.9
