"""Swimmer and Snake in a viscous plane: SNN4HRL's skill-pretraining robots (ch. 2.4-2.5, A.1).

Model (written here, after docs/reference-facts.md's rllab robots): a chain of
`num_links` capsules (length 1, radius 0.1) on a planar root (slide x, slide
y, hinge z); `num_links - 1` hinges of +-100 deg, each with a +-50 N m motor.
3 links is the Swimmer, 5 the Snake (A.2). Fluid: viscosity 0.1 and density
4000 through MuJoCo's inertia-box drag (supported by MJX), Euler, no
contacts, timestep 1 ms and 50 sub-steps per 0.05 s control step.

Pretraining task (docs/reference-facts.md, SNN4HRL): reward the speed of
the centre of mass in any direction, minus 0.5e-2 |a|^2 on the [-1, 1]
action; no termination, 500 steps (envs/locomotion.py, shared with the
Ant). The observation is egocentric, qpos[2:] + qvel (the CoM xy is left
out); the CoM rides in the metrics as `com_x`, `com_y`, which the
mutual-information bonus (Eq. 2.1) bins.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jp
from mujoco import mjx

from envs import base, locomotion, tuning

_LINK = 1.0
_RADIUS = 0.1
_MAX_TORQUE = 50.0
_JOINT_RANGE_DEG = 100.0


def bearing_readings(com: jax.Array, heading: jax.Array, points: jax.Array,
                     n_bins: int, span: float,
                     sensor_range: float) -> jax.Array:
  """[P, n_bins] the downstream tasks' point sensor (Gather's objects, the
  mazes' goal): point p reads 1 - d / range in the bin of its bearing
  relative to the heading, wrapped into [-pi, pi), 0 elsewhere and beyond
  the range or the span.

  Args:
    com: [2] the robot's CoM; heading: [] its heading (rad).
    points: [P, 2].
  """
  rel = points - com
  dist = jp.sqrt(jp.sum(jp.square(rel), -1))
  angle = jp.arctan2(rel[:, 1], rel[:, 0]) - heading
  angle = jp.mod(angle + jp.pi, 2 * jp.pi) - jp.pi  # into [-pi, pi)
  half = 0.5 * span
  seen = (dist <= sensor_range) & (jp.abs(angle) <= half)
  # Rounding can put a bearing of exactly +half (or a hair below pi) one
  # past the last bin.
  bins = jp.clip(jp.floor((angle + half) * (n_bins / span)), 0,
                 n_bins - 1).astype(jp.int32)
  intensity = jp.where(seen, 1.0 - dist / sensor_range, 0.0)
  return jp.where(bins[:, None] == jp.arange(n_bins), intensity[:, None], 0.0)


@dataclasses.dataclass(frozen=True)
class SwimmerConfig(locomotion.DynamicsFields, base.EnvConfig):
  """Attributes:
    num_links: 3 (Swimmer) or more (5: Snake).
    ctrl_cost: weight of |a|^2 (a in [-1, 1]) in the proxy reward.
    reset_noise: half-width of the uniform noise on the start joint angles
      (0: the same pose every episode, as the thesis's visitation plots).
  """

  num_links: int = 3
  ctrl_dt: float = 0.05
  sim_dt: float = 0.001
  episode_length: int = 500
  reward: str = 'com_speed'
  ctrl_cost: float = 0.5e-2
  reset_noise: float = 0.0


class Swimmer(locomotion.CoMSpeedTask):
  """A planar link chain rewarded for moving its centre of mass."""

  config_class = SwimmerConfig

  def __init__(self, config=None, **overrides):
    super().__init__(config, **overrides)
    if self.config.num_links < 2:
      raise ValueError(f'num_links must be >= 2, got {self.config.num_links}')

  def mjx_tuning(self) -> tuning.MjxTuning:
    """Newton 4 iterations and 6 line-search steps (MuJoCo's defaults 100
    and 50; the mazes' MJCF sets 10 and 10), eulerdamp off.

    The joints have no damping, so eulerdamp only adds a mass-matrix
    factorisation per step (MuJoCo C skips it then; MJX does not). The
    constraints are the joint limits and, in Gather and the mazes,
    frictionless wall contacts: Newton converges in 1-3 iterations, and
    MJX's vmapped line search runs every one of its `ls_iterations` steps,
    50 times per control step at the 1 ms timestep.

    Newton stops at a tolerance of 1e-10 (MuJoCo's default 1e-8): when a
    joint limit becomes active inside an iteration, MuJoCo C and MJX stop
    at 1e-8 on different sides of the exact solution (limit forces 1e-3
    apart), and the Snake's joints parted by 1.4e-6 over 100 float64 steps;
    at 1e-10 they agree to 5e-14. The 4-iteration cap bounds what it costs.
    """
    return tuning.MjxTuning(iterations=4, ls_iterations=6, tolerance=1e-10,
                            eulerdamp=False)

  def mjcf(self) -> str:
    return self._arena_mjcf()

  def _arena_mjcf(self, arena: str = '') -> str:
    """The link chain's MJCF, optionally in an arena it collides with.

    Args:
      arena: worldbody geoms (e.g. walls, `conaffinity` bit 1) that the links
        collide with; the links never collide with each other. Empty: the
        model has no contacts at all.
    """
    links = self.config.num_links
    # Links carry contype 1 only when there is something to touch.
    contype = 1 if arena else 0
    flag = '' if arena else '\n    <flag contact="disable"/>'
    body = ''
    # Innermost first: link k hangs off the tail of link k - 1 (the torso's
    # tail is half a link behind its centre, the root).
    for k in reversed(range(1, links)):
      attach = -0.5 * _LINK if k == 1 else -_LINK
      body = f"""
        <body name="link{k}" pos="{attach} 0 0">
          <joint name="rot{k}" type="hinge" axis="0 0 1" limited="true"
                 range="{-_JOINT_RANGE_DEG} {_JOINT_RANGE_DEG}"/>
          <geom name="link{k}" type="capsule" fromto="0 0 0 {-_LINK} 0 0"/>{body}
        </body>"""
    motors = '\n'.join(
        f'    <motor joint="rot{k}" gear="1" ctrllimited="true" '
        f'ctrlrange="{-_MAX_TORQUE} {_MAX_TORQUE}"/>' for k in range(1, links))
    return f"""
<mujoco model="swimmer{links}">
  <compiler angle="degree"/>
  <option timestep="{self.config.sim_dt}" viscosity="0.1" density="4000"
          integrator="Euler" gravity="0 0 0">{flag}
  </option>
  <default>
    <geom size="{_RADIUS}" density="1000" contype="{contype}" conaffinity="0"/>
  </default>
  <worldbody>{arena}
    <body name="torso" pos="{0.5 * (links - 1) * _LINK} 0 0">
      <joint name="slide_x" type="slide" axis="1 0 0"/>
      <joint name="slide_y" type="slide" axis="0 1 0"/>
      <joint name="heading" type="hinge" axis="0 0 1"/>
      <geom name="link0" type="capsule" fromto="{0.5 * _LINK} 0 0 {-0.5 * _LINK} 0 0"/>{body}
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>"""

  def _post_init(self) -> None:
    self._torso = 1  # body 0 is the world.

  def com(self, data: mjx.Data) -> jax.Array:
    """[2] the whole robot's centre of mass in the plane."""
    return data.subtree_com[self._torso, :2]

  def heading(self, data: mjx.Data) -> jax.Array:
    """[] the root hinge's angle (rad)."""
    return data.qpos[2]

  def sample_start(self, key: jax.Array):
    noise = self.config.reset_noise
    qpos = self._init_qpos.at[3:].add(jax.random.uniform(
        key, (self.mj_model.nq - 3,), minval=-noise, maxval=noise))
    return qpos, jp.zeros(self.mj_model.nv)
