"""SNN4HRL's skill-pretraining task, shared by its robots (thesis ch. 2.4, A.1).

A robot on a plane, rewarded for the speed of its centre of mass (CoM) in
any direction minus `ctrl_cost` |a|^2 on the [-1, 1] action, observing
itself egocentrically: qpos[2:] + qvel, the planar root's xy left out. The
CoM rides in the metrics as `com_x`, `com_y` (the mutual-information bonus,
Eq. 2.1, bins them) and `com_speed`. A robot supplies `com(data)` [2] and
`heading(data)` [] (the bearing its downstream sensors measure from), and
`_arena_mjcf(arena)`, its model among the downstream task's geoms, whose
`conaffinity` is `wall_affinity`.

Dynamics perturbations (HiPPO's zero-shot transfer, Table 2.1): the
config's `mass_scale`, `damping_scale`, `inertia_scale` and
`friction_scale` multiply every body's mass, every joint's damping, every
body's inertia and every geom's friction of the built model, one at a
time or together (1: the training robot).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jp
import mujoco
import numpy as np
from mujoco import mjx

from envs import base


@dataclasses.dataclass(frozen=True)
class DynamicsFields:
  """Multipliers on the built model (Table 2.1's perturbed robots)."""

  mass_scale: float = 1.0
  damping_scale: float = 1.0
  inertia_scale: float = 1.0
  friction_scale: float = 1.0


def perturb(model: mujoco.MjModel, config: DynamicsFields) -> None:
  """Scales `model`'s masses, joint damping, inertias and frictions in
  place by the config's multipliers."""
  scales = (config.mass_scale, config.damping_scale, config.inertia_scale,
            config.friction_scale)
  if min(scales) <= 0:
    raise ValueError(f'dynamics multipliers must be > 0, got {scales}')
  model.body_mass[:] *= config.mass_scale
  model.dof_damping[:] *= config.damping_scale
  model.body_inertia[:] *= config.inertia_scale
  model.geom_friction[:] *= config.friction_scale


class CoMSpeedTask(base.MjxTaskEnv):
  """Base of the pretraining robots (envs/swimmer.py, envs/ego_ant.py)."""

  # The contype bits of the geoms that walls should meet.
  wall_affinity: int = 1

  def __init__(self, config=None, **overrides):
    super().__init__(config, **overrides)
    self._check_reward()

  def _check_reward(self) -> None:
    """Rejects a config whose `reward` this env does not compute."""
    if self.config.reward != 'com_speed':
      raise ValueError(f"{type(self).__name__}'s reward is 'com_speed', got "
                       f'{self.config.reward!r}')

  def _build_mjmodel(self) -> mujoco.MjModel:
    model = super()._build_mjmodel()
    perturb(model, self.config)
    return model

  def com(self, data: mjx.Data) -> jax.Array:
    raise NotImplementedError

  def heading(self, data: mjx.Data) -> jax.Array:
    raise NotImplementedError

  def _arena_mjcf(self, arena: str = '') -> str:
    raise NotImplementedError

  def _reset(self, rng: jax.Array, task: base.Task | None) -> base.State:
    state = super()._reset(rng, task)
    com = self.com(state.data)
    return state.replace(metrics=dict(state.metrics, com_x=com[0],
                                      com_y=com[1], com_speed=jp.zeros(())))

  def _step(self, state: base.State, action: jax.Array) -> base.State:
    before = self.com(state.data)
    state = super()._step(state, action)
    com = self.com(state.data)
    speed = jp.linalg.norm(com - before) / self.config.ctrl_dt
    action = jp.clip(action, -1.0, 1.0)
    reward = speed - self.config.ctrl_cost * jp.sum(jp.square(action))
    metrics = dict(state.metrics, com_x=com[0], com_y=com[1], com_speed=speed)
    return state.replace(reward=reward, metrics=metrics)

  def _get_obs(self, data: mjx.Data, info: dict) -> jax.Array:
    return jp.concatenate([data.qpos[2:], data.qvel])

  @property
  def agent_obs_size(self) -> int:
    """The robot's own observation, what a skill sees (S_agent, ch. 2.3)."""
    return self.mj_model.nq - 2 + self.mj_model.nv

  def eval_goals(self) -> np.ndarray:
    return np.zeros((1, 0), np.float32)
