"""Env wrappers that keep the task API (`reset(key, task)`, `step`).

`WithPosition(env)`: the observation gains the robot's centre of mass in
the plane (`env.com`), the ground-truth (x, y) that HIRO's goals use in Fig.
A.7; the robot's own entries (`agent_obs_size`) stay first.

`AgentObservation(env)`: the observation is the robot's own entries only
(the first `agent_obs_size`), what a skill reads; a skill pretrained on it
reads the same inputs in any task of that robot (Fig. 2.12's DIAYN skills).

`ActionRepeat(env, k)`: each action is held for `k` control steps, and the
step's reward is their sum; the flat baseline with temporally correlated
exploration that HiPPO is compared with (thesis ch. 2.7, Fig. 2.9, "PPO with
action repeat"). An episode that ends inside the `k` steps stops there: the
state it ended in is kept, and later steps add no reward. The wrapped env's
`config.episode_length` counts decisions (the inner length over `k`,
rounded up) and `dt` is `k` control steps, so a trainer that reads the
horizon from the env's config gives the same simulated time per episode.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jp

from envs import base


class Wrapper:
  """An env whose every attribute not set here is the inner env's (tasks,
  goals, sizes, the model); subclasses replace what they change."""

  def __init__(self, env: base.MjxTaskEnv):
    self.env = env
    self.config = env.config

  def __getattr__(self, name: str) -> Any:
    return getattr(self.env, name)

  @property
  def unwrapped(self) -> base.MjxTaskEnv:
    return self.env


class ActionRepeat(Wrapper):
  """`env` with each action applied for `repeat` control steps."""

  def __init__(self, env: base.MjxTaskEnv, repeat: int):
    if not isinstance(repeat, int) or repeat < 1:
      raise ValueError(f'action repeat must be a positive integer, got '
                       f'{repeat!r}')
    super().__init__(env)
    self.repeat = repeat
    self.config = dataclasses.replace(
        env.config, ctrl_dt=env.config.ctrl_dt * repeat,
        episode_length=math.ceil(env.config.episode_length / repeat))
    self._jit_step = jax.jit(self._step)

  @property
  def dt(self) -> float:
    return self.config.ctrl_dt

  def reset(self, rng: jax.Array, task: base.Task | None = None) -> base.State:
    return self.env.reset(rng, task)

  def step(self, state: base.State, action: jax.Array) -> base.State:
    return self._jit_step(state, action)

  def _step(self, state: base.State, action: jax.Array) -> base.State:
    def held(carry, _):
      state, total, ended = carry
      stepped = self.env.step(state, action)
      # An episode that has ended stays as it ended.
      state = jax.tree.map(lambda old, new: jp.where(ended, old, new),
                           state, stepped)
      total = total + jp.where(ended, 0.0, stepped.reward)
      ended = ended | (stepped.done > 0)
      return (state, total, ended), None

    zero = jp.zeros_like(state.reward)
    (state, total, ended), _ = jax.lax.scan(
        held, (state, zero, jp.zeros(state.done.shape, bool)), None,
        length=self.repeat)
    return state.replace(reward=total, done=ended.astype(state.done.dtype))


class WithPosition(Wrapper):
  """`env` whose observation ends with the robot's (x, y) (`env.com`)."""

  def __init__(self, env: base.MjxTaskEnv):
    if not hasattr(env, 'com'):
      raise ValueError(f'{type(env).__name__} has no centre of mass to add')
    super().__init__(env)

  @property
  def observation_size(self) -> int:
    return self.env.observation_size + 2

  def _with_position(self, state: base.State) -> base.State:
    position = self.env.com(state.pipeline_state).astype(state.obs.dtype)
    return state.replace(obs=jp.concatenate([state.obs, position], -1))

  def reset(self, rng: jax.Array, task: base.Task | None = None) -> base.State:
    return self._with_position(self.env.reset(rng, task))

  def step(self, state: base.State, action: jax.Array) -> base.State:
    inner = state.replace(obs=state.obs[..., :-2])
    return self._with_position(self.env.step(inner, action))


class AgentObservation(Wrapper):
  """`env` whose observation is its first `agent_obs_size` entries."""

  @property
  def observation_size(self) -> int:
    return self.env.agent_obs_size

  def _own(self, state: base.State) -> base.State:
    return state.replace(obs=state.obs[..., :self.env.agent_obs_size])

  def reset(self, rng: jax.Array, task: base.Task | None = None) -> base.State:
    return self._own(self.env.reset(rng, task))

  def step(self, state: base.State, action: jax.Array) -> base.State:
    # The inner step rebuilds its whole observation from the physics.
    return self._own(self.env.step(state, action))
