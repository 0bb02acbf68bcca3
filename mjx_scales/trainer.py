"""The trainer contract every method's factory meets, as PureJaxRL's
`make_train` and optax's NamedTuples of pure functions.

A `Trainer` is the whole of a method as the library builds it: pure
functions over a train-state pytree plus two static facts. Nothing in it
knows about run folders, plots or the launcher, so a notebook can run one:

    trainer = curriculum_training.make_curriculum_trainer(
        env, nets, opt, curriculum, cfg)
    state = jax.jit(trainer.init)(jax.random.PRNGKey(0))
    step = jax.jit(trainer.step)
    for _ in range(10):
      state, metrics = step(state)
    print(metrics[trainer.task_metric])

The optimiser contract the trainers take (`PolicyOptimizer`) sits beside it.
"""

from __future__ import annotations

import dataclasses

from typing import Any, Callable, Mapping, NamedTuple

import jax

from mjx_scales.optimizers import PolicyOptimizer

__all__ = ['Evaluate', 'Metrics', 'PolicyOptimizer', 'Trainer', 'TrainState']

# A train state is any pytree of arrays (params, optimiser state, normaliser,
# curriculum buffers, RNG key, iteration counter): everything a resumed run
# needs.
TrainState = Any
# Scalars (shape []) are the logged metrics; any other array (per-goal
# success [K], this iteration's goals [B, d]) is for plots only.
Metrics = Mapping[str, jax.Array]
# (state, key, episodes, deterministic) -> [K] per-point task values.
Evaluate = Callable[[TrainState, jax.Array, int, bool], jax.Array]


class Trainer(NamedTuple):
  """One method's training loop: pure functions and static facts.

  Attributes:
    init: key -> train state. Pure and jittable.
    step: train state -> (train state, metrics): one outer iteration, pure
      and jittable, no host round-trips; its RNG key lives in the state.
      `metrics[task_metric]` is a scalar.
    evaluate: (train state, key, episodes, deterministic) -> [K] the task
      metric's per-point values measured afresh on the method's test points
      (goals of the coverage metric, starts from rho_0, or one point: the
      env's own task distribution), `episodes` episodes each, acting with
      the policy's mode if `deterministic` (a policy that is deterministic
      anyway ignores it). episodes and deterministic are static under jit;
      the task metric is the values' mean. None where the task metric is no
      measurement on test points (skill pretraining's mutual information is
      a statistic of the training batch).
    env_steps_per_iteration: env steps (of the robot, not of a manager)
      one outer iteration simulates for training; evaluation rollouts are
      not counted.
    task_metric: the headline metric's key in step's metrics (e.g.
      'coverage', 'success_rho0', 'return').
    env_batch: the envs of the step's training rollouts, which a mesh with
      an envs axis splits over its devices (`sharding.shard_envs`); 0: the
      trainer does not support that split.
  """

  init: Callable[[jax.Array], TrainState]
  step: Callable[[TrainState], tuple[TrainState, Metrics]]
  evaluate: Evaluate | None
  env_steps_per_iteration: int
  task_metric: str
  env_batch: int = 0


def on_params(evaluate: Callable[..., jax.Array],
              greedy_only: bool = False) -> Evaluate:
  """The contract's evaluate from one over the state's policy params:
  `evaluate(params, key, episodes, deterministic)`, or with `greedy_only`
  `evaluate(params, key, episodes)` of a policy that always acts
  deterministically (DDPG's actor, greedy trials), which ignores the flag."""

  def on_state(state: TrainState, key: jax.Array, episodes: int,
               deterministic: bool) -> jax.Array:
    if greedy_only:
      return evaluate(state.params, key, episodes)
    return evaluate(state.params, key, episodes, deterministic)

  return on_state


def resolve_horizon(config, env, steps_per_step: int = 1):
  """`config` (a trainer's config with a `horizon` field) with horizon 0
  replaced by the env's own episode length: the one place that reading of
  0 is made. A manager whose every step is `steps_per_step` of the task's
  (a hierarchy's switch time) gets the episode in its own steps, at least
  one."""
  if config.horizon:
    return config
  return dataclasses.replace(config, horizon=max(
      1, env.config.episode_length // steps_per_step))
