"""N-dimensional point mass with a low-dimensional feasible strip (thesis ch. 3.5, A.3).

The full goal space is [-5, 5]^N; the point can only move inside
[-5, 5] x [-1, 1] x [-0.3, 0.3]^(N-2), enforced by joint limits. Actions are
accelerations up to 5 m/s^2 per dimension (A.3), velocity is clipped to 5 m/s,
and the success tolerance is eps_N = 0.3 sqrt(N / 2) (ch. 3.5).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jp
import numpy as np
from mujoco import mjx

from envs import base

_BOUND = 5.0
_STRIP = 1.0
_THIN = 0.3
_MAX_ACCEL = 5.0
_MAX_SPEED = 5.0


@dataclasses.dataclass(frozen=True)
class PointNDConfig(base.EnvConfig):
  dim: int = 2
  ctrl_dt: float = 0.02
  sim_dt: float = 0.02
  episode_length: int = 400  # A.3: "400 timesteps to reach the goal".


def feasible_box(dim: int) -> tuple[np.ndarray, np.ndarray]:
  high = np.array([_BOUND, _STRIP] + [_THIN] * (dim - 2))
  return -high, high


class PointND(base.MjxTaskEnv):
  """Goal-conditioned N-d double integrator; goal = position."""

  # No contacts: MJX outruns the C callback's hand-off on a CPU.
  mjx_faster_on_cpu = True

  config_class = PointNDConfig

  def __init__(self, config=None, **overrides):
    super().__init__(config, **overrides)
    if not 2 <= self.config.dim <= 6:
      raise ValueError(f'point_nd dim must be in 2..6, got {self.config.dim}')

  def mjcf(self) -> str:
    low, high = feasible_box(self.config.dim)
    # Joint limits are the strip's walls. The limit rows are decoupled, so one
    # Newton iteration solves them; MJX's default 100 cost 5x the step time.
    # One body per dimension: independent unit masses keep the mass matrix
    # the identity for any N (slides sharing an axis in one body would not).
    bodies = '\n'.join(
        f'    <body name="x{i}" pos="0 {0.5 * i} 0">\n'
        f'      <joint name="x{i}" type="slide" axis="1 0 0" limited="true" '
        f'range="{low[i]} {high[i]}"/>\n'
        f'      <geom type="sphere" size="0.1" mass="1" contype="0" '
        f'conaffinity="0"/>\n    </body>'
        for i in range(self.config.dim))
    motors = '\n'.join(
        f'    <motor joint="x{i}" gear="1" ctrllimited="true" '
        f'ctrlrange="-{_MAX_ACCEL} {_MAX_ACCEL}"/>'
        for i in range(self.config.dim))
    return f"""
<mujoco model="point_{self.config.dim}d">
  <option timestep="{self.config.sim_dt}" gravity="0 0 0" integrator="Euler"
          iterations="1" ls_iterations="4">
    <flag contact="disable"/>
  </option>
  <worldbody>
{bodies}
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>"""

  @property
  def goal_size(self) -> int:
    return self.config.dim

  @property
  def goal_eps(self) -> float:
    return 0.3 * np.sqrt(self.config.dim / 2.0)

  def goal_bounds(self):
    dim = self.config.dim
    return -_BOUND * np.ones(dim), _BOUND * np.ones(dim)

  def _post_step(self, data: mjx.Data) -> mjx.Data:
    return data.replace(qvel=jp.clip(data.qvel, -_MAX_SPEED, _MAX_SPEED))

  def _get_obs(self, data: mjx.Data, info: dict) -> jax.Array:
    return jp.concatenate([data.qpos, data.qvel, info['task'].goal])

  def achieved_goal(self, data: mjx.Data) -> jax.Array:
    return data.qpos

  def is_feasible_goal(self, goals: jax.Array) -> jax.Array:
    low, high = feasible_box(self.config.dim)
    return jp.all((goals >= low) & (goals <= high), axis=-1)

  def sample_goals(self, key: jax.Array, num: int) -> jax.Array:
    low, high = feasible_box(self.config.dim)
    return jax.random.uniform(key, (num, self.config.dim), minval=low,
                              maxval=high)

  def eval_goals(self) -> np.ndarray:
    """N = 2: a 21 x 5 grid over the strip; N > 2: 256 fixed uniform draws."""
    dim = self.config.dim
    low, high = feasible_box(dim)
    if dim == 2:
      xs, ys = np.meshgrid(np.linspace(low[0], high[0], 21),
                           np.linspace(low[1], high[1], 5), indexing='ij')
      return np.stack([xs.ravel(), ys.ravel()], -1).astype(np.float32)
    rng = np.random.default_rng(0)
    return rng.uniform(low, high, size=(256, dim)).astype(np.float32)

