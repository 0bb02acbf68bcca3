"""An auto-reset wrapper that starts every episode on a fresh task.

Brax's `AutoResetWrapper` (what `brax.envs.wrappers.training.wrap` puts
outermost) caches each env slot's first state at `reset` and, when the
slot's episode ends, copies that state back: with these envs every slot
then replays its first task (start and goal) forever. `FreshTaskAutoReset`
has the same interface and place in the stack, but resets a finished slot
with `env.reset(key, task)` on a task drawn afresh from a task source, on
the device, inside the same step:

  env = envs.make('point_2d')
  stack = training.EpisodeWrapper(training.VmapWrapper(env), 500, 1)
  stack = FreshTaskAutoReset(stack, uniform_tasks(env))

A task source is `key -> Task` for one slot: `uniform_tasks(env)` (the
env's own task distribution) or `proposed_goals(env, goals)` (goals drawn
uniformly from an array, e.g. a curriculum's proposals for this outer
iteration, with the env's start states).
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jp
from brax.envs import base as brax_base

from envs.base import MjxTaskEnv, Task

TaskSource = Callable[[jax.Array], Task]
# The info entry holding each slot's key for its next fresh task.
RESET_KEY = 'fresh_task_key'


def uniform_tasks(env: MjxTaskEnv) -> TaskSource:
  """Tasks from the env's own distribution (`env.sample_task`)."""
  return env.sample_task


def proposed_goals(env: MjxTaskEnv, goals: jax.Array) -> TaskSource:
  """Tasks whose goal is one row of `goals` [K, goal_size], drawn
  uniformly, from the env's start distribution."""
  goals = jp.asarray(goals)

  def source(key: jax.Array) -> Task:
    pick_key, start_key = jax.random.split(key)
    goal = goals[jax.random.randint(pick_key, (), 0, goals.shape[0])]
    qpos, qvel = env.sample_start(start_key)
    return Task(goal=goal, qpos=qpos, qvel=qvel)
  return source


class FreshTaskAutoReset(brax_base.Wrapper):
  """Resets each finished slot on a fresh task from `task_source`.

  Args:
    env: the env it wraps, as Brax's AutoResetWrapper would wrap it
      (usually `EpisodeWrapper(VmapWrapper(task_env))`); its innermost env
      must be a task env (`reset(key, task)`).
    task_source: key -> Task for one slot.
  """

  def __init__(self, env: brax_base.Env, task_source: TaskSource):
    super().__init__(env)
    self._task_env = env.unwrapped
    if not isinstance(self._task_env, MjxTaskEnv):
      raise TypeError('FreshTaskAutoReset needs a task env (envs.base.'
                      f'MjxTaskEnv) inside, got {type(self._task_env)!r}')
    self._task_source = task_source

  def _fresh(self, keys: jax.Array) -> brax_base.State:
    """Reset states [B] (or one, for a scalar slot) on fresh tasks."""
    def one(key):
      task_key, reset_key = jax.random.split(key)
      return self._task_env.reset(reset_key, self._task_source(task_key))
    return one(keys) if keys.ndim == 1 else jax.vmap(one)(keys)

  def reset(self, rng: jax.Array) -> brax_base.State:
    # The inner stack's own reset sets its bookkeeping (steps, episode
    # metrics); its first task is replaced by a fresh one here too.
    state = self.env.reset(rng)
    split = lambda k: jax.random.split(k)
    keys = split(rng) if rng.ndim == 1 else jax.vmap(split)(rng)
    state = self._replace(state, jp.ones_like(state.done), keys[..., 1, :])
    state.info[RESET_KEY] = keys[..., 0, :]
    return state

  def step(self, state: brax_base.State, action: jax.Array
           ) -> brax_base.State:
    if 'steps' in state.info:  # as Brax: a finished slot counts afresh
      steps = state.info['steps']
      state.info.update(steps=jp.where(state.done, jp.zeros_like(steps),
                                       steps))
    state = state.replace(done=jp.zeros_like(state.done))
    state = self.env.step(state, action)
    split = lambda k: jax.random.split(k)
    keys = state.info[RESET_KEY]
    keys = split(keys) if keys.ndim == 1 else jax.vmap(split)(keys)
    state.info[RESET_KEY] = keys[..., 0, :]
    return jax.lax.cond(jp.any(state.done),
                        lambda s: self._replace(s, s.done, keys[..., 1, :]),
                        lambda s: s, state)

  def _replace(self, state: brax_base.State, where: jax.Array,
               keys: jax.Array) -> brax_base.State:
    """`state` with the slots in `where` swapped for fresh reset states:
    the simulation, observation and the task's info entries (task, goal
    achieved, success); the wrappers' bookkeeping in info stays."""
    fresh = self._fresh(keys)

    def pick(new, old):
      mask = jp.reshape(where, where.shape + (1,) * (old.ndim - where.ndim))
      return jp.where(mask > 0, new, old)

    info = dict(state.info)
    for key, value in fresh.info.items():
      if key in info:
        info[key] = jax.tree.map(pick, value, info[key])
    return state.replace(
        pipeline_state=jax.tree.map(pick, fresh.pipeline_state,
                                    state.pipeline_state),
        obs=jax.tree.map(pick, fresh.obs, state.obs), info=info)
