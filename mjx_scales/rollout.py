"""The rollout engine: `lax.scan` over time, `vmap` over envs, one task per env.

One engine serves every policy. A policy is a pair of pure functions with a
carry, so a flat Gaussian policy (empty carry) and a hierarchical one (the
carry holds the manager's latent and how long it stays committed) go through
the same scan.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jp
from flax import struct

from mjx_scales import sharding

Carry = Any


class Policy(NamedTuple):
  """init_carry(key, batch) -> carry; step(params, carry, obs [B, O], key) ->
  (action [B, A], carry, extras dict of [B, ...])."""

  init_carry: Callable[[jax.Array, int], Carry]
  step: Callable[[Any, Carry, jax.Array, jax.Array],
                 tuple[jax.Array, Carry, dict]]


@struct.dataclass
class Trajectory:
  """A batch of episodes, time-major.

  Attributes:
    obs: [T, B, O] observation the action was taken from.
    action: [T, B, A].
    reward: [T, B], zero once the env has no episode left to play.
    done: [T, B], 1 at the step an episode terminates (success or failure).
    valid: [T, B], 1 while an episode is running (the step counts).
    extras: policy outputs per step (e.g. 'log_prob': [T, B]).
    metrics: env metrics per step ('distance': [T, B]), plus the env's
      info['success'] [T, B] and info['achieved_goal'] [T, B, goal_size].
    episode: [T, B] int32, which of the env's queued tasks the step plays
      (always 0 for one episode per env).
    hit: [T, B], 1 from the first successful step of an episode to its end.
  """

  obs: jax.Array
  action: jax.Array
  reward: jax.Array
  done: jax.Array
  valid: jax.Array
  extras: dict
  metrics: dict
  episode: jax.Array | None = None
  hit: jax.Array | None = None


def stateless(step_fn: Callable) -> Policy:
  """Wraps step_fn(params, obs, key) -> (action, extras) as a Policy."""

  def step(params, carry, obs, key):
    action, extras = step_fn(params, obs, key)
    return action, carry, extras

  return Policy(lambda key, batch: (), step)


def run_episodes(env, policy: Policy, params, tasks, key: jax.Array,
                 horizon: int):
  """Runs one episode per env on `tasks`, for `horizon` steps.

  Args:
    env: an `envs.MjxTaskEnv` (unbatched reset/step; vmapped here).
    policy: the acting policy.
    params: its parameters.
    tasks: an `envs.Task` batch, leading axis B.
    key: PRNG key.
    horizon: T, static.

  Returns:
    (trajectory, final env state [B], final alive mask [B]). An env stays
    masked after it terminates: its steps are still computed (shapes are
    static) but carry no reward and are not valid.
  """
  queued = jax.tree.map(lambda x: x[:, None], tasks)
  return run_task_queues(env, policy, params, queued, key, horizon)


def run_task_queues(env, policy: Policy, params, tasks, key: jax.Array,
                    horizon: int):
  """Each env plays its queue of tasks back to back within `horizon` steps.

  rllab fills a batch of env steps rather than a number of episodes, so an
  env whose episode ends early starts the next one: goals that are reached
  fast get more attempts. Env b plays tasks[b, 0], then tasks[b, 1] when
  that one terminates, and so on; once its queue of E is spent it is masked
  as in `run_episodes` (E = 1 is `run_episodes`). The last episode may be
  cut by the horizon; `episode_ends` tells which episodes finished.

  Args:
    tasks: an `envs.Task` batch with leading axes [B, E].
    (the rest as `run_episodes`.)

  Returns:
    (trajectory, final env state [B], final alive mask [B]).
  """
  batch, queue = jax.tree.leaves(tasks)[0].shape[:2]
  reset_key, carry_key, scan_key = jax.random.split(key, 3)
  reset_keys = jax.random.split(reset_key, batch * queue).reshape(
      batch, queue, -1)
  # With an envs mesh axis each device resets and steps its slice of the
  # envs (mjx_scales/sharding.py); without one these are no-ops.
  reset_keys, tasks = sharding.shard_envs((reset_keys, tasks))
  pool = sharding.shard_envs(jax.vmap(jax.vmap(env.reset))(reset_keys, tasks))
  state = jax.tree.map(lambda x: x[:, 0], pool)
  carry = policy.init_carry(carry_key, batch)
  alive = jp.ones((batch,), jp.float32)
  episode = jp.zeros((batch,), jp.int32)
  hit = jp.zeros((batch,), jp.float32)
  rows = jp.arange(batch)

  def body(loop, step_key):
    state, carry, alive, episode, hit = sharding.shard_envs(loop)
    if queue > 1:
      step_key, fresh_key = jax.random.split(step_key)
    action, next_carry, extras = policy.step(params, carry, state.obs,
                                             step_key)
    next_state = jax.vmap(env.step)(state, action)
    done = next_state.done * alive
    metrics = dict(next_state.metrics, success=next_state.info['success'],
                   achieved_goal=next_state.info['achieved_goal'])
    metrics = jax.tree.map(lambda m: _mask(m, alive), metrics)
    reward = _mask(next_state.reward, alive)
    hit = jp.maximum(hit, metrics['success'])
    step = Trajectory(state.obs, action, reward, done, alive, extras, metrics,
                      episode, hit)
    alive_next = alive * (1.0 - done)
    if queue > 1:
      # An env whose episode just ended starts its next queued task.
      start = (done > 0) & (episode + 1 < queue)
      episode = episode + start
      queued = jax.tree.map(lambda x: x[rows, episode], pool)
      next_state = jax.tree.map(lambda new, old: _select(start, new, old),
                                queued, next_state)
      next_carry = jax.tree.map(lambda new, old: _select(start, new, old),
                                policy.init_carry(fresh_key, batch),
                                next_carry)
      alive_next = jp.maximum(alive_next, start.astype(jp.float32))
      hit = jp.where(start, 0.0, hit)
    return (next_state, next_carry, alive_next, episode, hit), step

  (state, _, alive, _, _), traj = jax.lax.scan(
      body, sharding.shard_envs((state, carry, alive, episode, hit)),
      jax.random.split(scan_key, horizon))
  state, alive = sharding.shard_envs((state, alive))
  return sharding.shard_envs(traj, axis=1), state, alive


def episode_ends(traj: Trajectory, final_alive: jax.Array) -> jax.Array:
  """[T, B] 1 at the last step of every finished episode.

  An episode finishes when it terminates, or when the first episode of an
  env runs the whole horizon (the time limit). A later episode still
  running at the end was cut by the batch, not by the time limit, so it has
  no outcome yet and is left out.
  """
  timed_out = final_alive * (traj.episode[-1] == 0)
  return traj.done.at[-1].set(jp.maximum(traj.done[-1], timed_out))


def cut_episode(traj: Trajectory, final_alive: jax.Array) -> jax.Array:
  """[T, B] 1 on the steps of an episode the batch cut short."""
  cut = final_alive * (traj.episode[-1] > 0)
  return traj.valid * cut * (traj.episode == traj.episode[-1])


def _select(pred: jax.Array, new: jax.Array, old: jax.Array) -> jax.Array:
  pred = pred.reshape(pred.shape + (1,) * (new.ndim - pred.ndim))
  return jp.where(pred, new, old)


def _mask(x: jax.Array, alive: jax.Array) -> jax.Array:
  # `where`, not a product, so a NaN in a finished episode cannot leak.
  alive = alive.reshape(alive.shape + (1,) * (x.ndim - alive.ndim))
  return jp.where(alive > 0, x, jp.zeros_like(x))


def episode_success(traj: Trajectory) -> jax.Array:
  """[B] 1 if the env's (first) episode reached its goal at any step."""
  return jp.max(traj.metrics['success'] * traj.valid, axis=0)


def episode_return(traj: Trajectory) -> jax.Array:
  """[B] undiscounted return."""
  return jp.sum(traj.reward, axis=0)
