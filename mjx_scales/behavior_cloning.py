"""Pure goal-conditioned behavioural cloning on demonstrations, as a pure function.

Thesis ch. 4.4-4.5's imitation baseline: the policy regresses the expert's
actions (Eq. 4.1), with or without expert relabelling (Fig. 4.1: any later
state of a demonstration is a goal it also reaches), and never steps the
environment beyond its evaluation: Fig. 4.4 draws it as a horizontal line.
An iteration is `updates_per_iteration` Adam steps, then the coverage of
the fixed test goals that HER's epochs report (`her_training.test_goals`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jp
import optax
from flax import struct

from mjx_scales import ddpg, normalizer, replay, rollout, sweep
from mjx_scales.curriculum_training import last_eval_iteration
from mjx_scales.her_training import coverage_evaluator
from mjx_scales.networks import Network
from mjx_scales.trainer import Trainer, on_params


@dataclasses.dataclass(frozen=True)
class BCConfig:
  horizon: int = 300
  # HER's epoch (50 cycles x 200 batches) in gradient steps, so a BC
  # iteration takes as many actor steps as BC+HER's.
  updates_per_iteration: int = 10_000
  batch_size: int = 96  # goalGAIL's expert batch (docs/reference-facts.md).
  learning_rate: float = 1e-3
  expert_relabel: bool = True
  eval_every: int = 1
  eval_episodes_per_goal: int = 1
  num_eval_goals: int = 256
  normalize_observations: bool = True


@struct.dataclass
class BCParams:
  actor: Any
  obs_stats: normalizer.RunningStats


@struct.dataclass
class BCTrainState:
  params: BCParams
  opt_state: Any
  demos: replay.EpisodeReplay
  key: jax.Array
  iteration: jax.Array  # shape=(), int32
  eval_success: jax.Array  # [K]


def make_bc_trainer(env, actor: Network, config: BCConfig,
                    make_demos: Callable[[jax.Array], replay.EpisodeReplay]
                    ) -> Trainer:
  """The `Trainer` of cloning, as `her_training.make_her_trainer`'s; it
  simulates no training steps (env_steps_per_iteration 0).

  actor: obs -> action in [-1, 1] (`networks.deterministic_policy`);
  make_demos(key) -> the expert's episodes, built once inside init.
  """
  if env.goal_size == 0:
    raise ValueError('goal-conditioned cloning needs a goal-conditioned task')
  for name in ('updates_per_iteration', 'batch_size', 'eval_every'):
    if getattr(config, name) <= 0:
      raise ValueError(f'{name} must be positive, got '
                       f'{getattr(config, name)}')
  obs_size = env.observation_size
  tx = optax.adam(config.learning_rate)
  relabel_p = 1.0 if config.expert_relabel else 0.0

  def greedy(params: BCParams, obs, key):
    del key
    return actor.apply(params.actor,
                       normalizer.normalize(params.obs_stats, obs)), {}

  evaluate = coverage_evaluator(
      env, rollout.stateless(greedy), config.num_eval_goals, config.horizon,
      config.eval_episodes_per_goal)

  def expert_sample(demos, key, size):
    return replay.sample(demos, key, size, relabel_p, env.goal_reached,
                         env.obs_with_goal)

  def init(key: jax.Array) -> BCTrainState:
    key, param_key, demo_key, stats_key, eval_key = jax.random.split(key, 5)
    demos = make_demos(demo_key)
    stats = normalizer.identity(obs_size)
    if config.normalize_observations:
      # The statistics of what the actor is trained on: relabelled goals
      # included, as HER's see its critic's inputs.
      seen = expert_sample(demos, stats_key,
                           demos.capacity * demos.obs.shape[1])
      stats = normalizer.update(normalizer.init(obs_size), seen.obs,
                                jp.ones(seen.obs.shape[:1]))
    params = BCParams(actor.init(param_key), stats)
    return BCTrainState(params, tx.init(params.actor), demos, key,
                        jp.zeros((), jp.int32), evaluate(params, eval_key))

  def gradient_step(demos, obs_stats, carry, key):
    actor_params, opt_state = carry
    batch = expert_sample(demos, key, config.batch_size)
    loss, grads = jax.value_and_grad(ddpg.cloning_loss, argnums=1)(
        actor, actor_params, normalizer.normalize(obs_stats, batch.obs),
        batch.action)
    updates, opt_state = tx.update(grads, opt_state, actor_params)
    return (optax.apply_updates(actor_params, updates), opt_state), loss

  def step(state: BCTrainState):
    key, update_key, eval_key = jax.random.split(state.key, 3)
    (actor_params, opt_state), losses = jax.lax.scan(
        lambda c, k: gradient_step(state.demos, state.params.obs_stats, c, k),
        (state.params.actor, state.opt_state),
        jax.random.split(update_key, config.updates_per_iteration))
    params = state.params.replace(actor=actor_params)
    iteration = state.iteration + 1
    eval_success = sweep.cond(
        iteration % config.eval_every == 0,
        lambda: evaluate(params, eval_key), lambda: state.eval_success)
    metrics = {
        'bc_loss': jp.mean(losses), 'coverage': jp.mean(eval_success),
        'eval_iteration': last_eval_iteration(iteration, config.eval_every),
        'env_steps': jp.zeros(()), 'iteration': iteration,
        'eval_success': eval_success}
    return BCTrainState(params, opt_state, state.demos, key, iteration,
                        eval_success), metrics

  return Trainer(init=init, step=step,
                 evaluate=on_params(evaluate, greedy_only=True),
                 env_steps_per_iteration=0, task_metric='coverage')
