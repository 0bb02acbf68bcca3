"""The smallest configs that still run a whole outer iteration.

Tests that compile the same program share one config from here, so that
all but the first find it in the test run's compilation cache
(tests/conftest.py) instead of compiling it again.
"""

import envs
from mjx_scales import curricula, curriculum_training, networks, ppo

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


def point_trainer(learning_rate: float, num_goals: int = 8):
  """PPO on uniform goals of the 2-D point mass, 8 envs of 15 steps: a
  curriculum trainer that compiles in seconds."""
  env = envs.make('point_2d')
  nets = networks.ActorCritic(
      networks.gaussian_policy(env.observation_size, env.action_size, (8,)),
      networks.value_net(env.observation_size, (8,)))
  curriculum = curricula.make_uniform(env.sample_goals, num_goals=num_goals)
  config = curriculum_training.CurriculumTrainingConfig(
      num_envs=8, horizon=15, policy_iterations=2, eval_every=2,
      bootstrap_points=8)
  return curriculum_training.make_curriculum_trainer(
      env, nets, ppo.make_ppo(nets, ppo.PPOConfig(
          learning_rate=learning_rate, num_minibatches=2)), curriculum, config)
