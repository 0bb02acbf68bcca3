"""Pointmass Block Pusher (thesis ch. 4.5, Fig. 4.2b).

A point mass pushes a block to (x, y) and then stops at (a, b): the goal is
4-D, (x, y, a, b), the block's xy then the point's; the action is 2-D as in
four rooms. Success needs both within `goal_eps` = 0.3 (the original code's
tolerance, on each pair), over goals uniform in [-1, 1]^4 with a horizon of
100 steps, as goalGAIL's block task had.

The point is four rooms' (`point_maze.PointFourRooms`): position actuators
kp 150 on slide joints of damping 15, mass 0.375 (critically damped), each
0.2 s step moving the target by at most 0.2 m per axis, its targets kept
0.1 m inside the walls. The block is a square of half-side 0.3 (the
original's brick) on two slide joints, so it translates and never turns
(and MJX's sphere-box contact at the block's vertical edges, whose normal
is ~1e-7 off C's in z, moves nothing); gravity is off and its joint
damping (10 N s/m, mass 0.5 kg) is the floor's drag: pushed at the point's
top speed of 1 m/s it takes 10 N of the actuator's 30 N, and let go it
coasts ~5 cm. Contacts are frictionless (condim 1), as the mazes' are: the
point pushes along the face normal. Four walls bound a 4 x 4 m arena, room
for the point to get behind a block pushed to a corner of the goal square;
the block meets them as its joints' limits. Every episode starts with the
block at the origin and the point at (0, -1).

A goal whose point target lies in the block's footprint (grown by the
point's radius) cannot be reached: `sample_goals` and `eval_goals` draw
only feasible ones.

The expert (`BlockPusherExpert`) is scripted: it pushes the block along x,
then along y, each time first going round the block to the face opposite the
push, then goes round the block to (a, b). Each choice depends only on the
observation, so it is a pure function of (obs) -> action.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jp
import numpy as np
from mujoco import mjx

from envs import base
from envs import tuning as tuning_lib

POINT_RADIUS = 0.1
BLOCK_HALF = 0.3
ARENA_HALF = 2.0  # inner faces of the walls
GOAL_HALF = 1.0
POINT_START = (0.0, -1.0)
BLOCK_START = (0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class BlockPusherConfig(base.EnvConfig):
  """Block-pusher settings.

  Attributes:
    goal_eps: success radius of each of the block's and the point's xy.
    kp, damping, max_step: the point's servo, as in four rooms.
    block_mass, block_damping: the block's inertia and floor drag.
    num_eval_goals: fixed feasible goals of the coverage metric.
  """

  ctrl_dt: float = 0.2
  sim_dt: float = 0.02
  episode_length: int = 100
  goal_eps: float = 0.3
  kp: float = 150.0
  damping: float = 15.0
  max_step: float = 0.2
  block_mass: float = 0.5
  block_damping: float = 10.0
  num_eval_goals: int = 256


def feasible(goals: jax.Array) -> jax.Array:
  """[...] whether the point's target (a, b) lies off the block at (x, y)
  and both lie in the goal square."""
  inside = jp.all(jp.abs(goals) <= GOAL_HALF, axis=-1)
  apart = jp.max(jp.abs(goals[..., 2:] - goals[..., :2]), axis=-1)
  return inside & (apart >= BLOCK_HALF + POINT_RADIUS)


class BlockPusher(base.MjxTaskEnv):
  """The point pushes the block to (x, y) and stops at (a, b)."""

  config_class = BlockPusherConfig
  goal_size = 4

  @property
  def goal_eps(self) -> float:
    return self.config.goal_eps

  def mjx_tuning(self) -> tuning_lib.MjxTuning:
    # MuJoCo C's solver needs at most 2 Newton iterations here.
    return tuning_lib.MjxTuning(iterations=4, ls_iterations=6)

  def mjcf(self) -> str:
    cfg = self.config
    mass = cfg.damping ** 2 / (4 * cfg.kp)  # critical damping
    fmax = cfg.kp * cfg.max_step
    h = BLOCK_HALF
    # The walls along x run into the ones along y, so the arena's inner
    # corners show no wall edge (MJX's sphere-box edge contact is off C's
    # by ~1e-7 in its normal).
    w, t = ARENA_HALF, 0.1
    walls = '\n'.join(
        f'    <geom name="wall{k}" type="box" pos="{x:g} {y:g} {h:g}" '
        f'size="{sx:g} {sy:g} {h:g}" contype="0" conaffinity="1" condim="1" '
        f'rgba=".6 .6 .7 1"/>'
        for k, (x, y, sx, sy) in enumerate((
            (w + t, 0, t, w + 2 * t), (-w - t, 0, t, w + 2 * t),
            (0, w + t, w + t, t), (0, -w - t, w + t, t))))
    def slides(prefix, d, limit=''):
      return ''.join(
          f'<joint name="{prefix}{a}" type="slide" axis="{axis}" '
          f'damping="{d:g}"{limit}/>'
          for a, axis in (('x', '1 0 0'), ('y', '0 1 0')))

    # The walls stop the block through its joints' limits (a box-box
    # contact would be the one pair MJX and MuJoCo C compute differently).
    reach = ARENA_HALF - h
    # The point's targets stop where it would touch a wall: a servo held
    # into a wall (two at a corner) is not a state a task needs.
    reach_p = ARENA_HALF - POINT_RADIUS
    block_limit = f' limited="true" range="{-reach:g} {reach:g}"'
    return f"""
<mujoco model="block_pusher">
  <option timestep="{cfg.sim_dt}" gravity="0 0 0" integrator="Euler"
          iterations="10" ls_iterations="10"/>
  <worldbody>
    <geom name="floor" type="plane" size="{w + 2 * t:g} {w + 2 * t:g} .1"
          contype="0" conaffinity="0" rgba=".9 .9 .9 1"/>
{walls}
    <body name="point" pos="0 0 {h:g}">{slides('', cfg.damping)}
      <geom name="point" type="sphere" size="{POINT_RADIUS}" mass="{mass:g}"
            contype="1" conaffinity="2" condim="1" rgba=".2 .4 .9 1"/>
    </body>
    <body name="block" pos="0 0 {h:g}">{slides(
        'block_', cfg.block_damping, block_limit)}
      <geom name="block" type="box" size="{h:g} {h:g} {h:g}"
            mass="{cfg.block_mass:g}" contype="2" conaffinity="1" condim="1"
            rgba=".8 .5 .2 1"/>
    </body>
  </worldbody>
  <actuator>
    <position joint="x" kp="{cfg.kp:g}" ctrlrange="{-reach_p:g} {reach_p:g}"
              forcerange="{-fmax:g} {fmax:g}"/>
    <position joint="y" kp="{cfg.kp:g}" ctrlrange="{-reach_p:g} {reach_p:g}"
              forcerange="{-fmax:g} {fmax:g}"/>
  </actuator>
</mujoco>"""

  def _ctrl_from_action(self, action: jax.Array,
                        data: mjx.Data) -> jax.Array:
    """Targets the point's xy + max_step * clip(action, -1, 1)."""
    return self._position_targets(action, data, self.config.max_step)

  def _get_obs(self, data: mjx.Data, info: dict) -> jax.Array:
    """[12] point xy, block xy, point velocity, block velocity, goal."""
    return jp.concatenate([data.qpos, data.qvel, info['task'].goal])

  def sample_start(self, key):
    del key
    return (jp.asarray(POINT_START + BLOCK_START),
            jp.zeros(self.mj_model.nv))

  # -- goal space -----------------------------------------------------------

  def goal_bounds(self):
    return -GOAL_HALF * np.ones(4), GOAL_HALF * np.ones(4)

  def achieved_goal(self, data: mjx.Data) -> jax.Array:
    """(block x, block y, point x, point y)."""
    return jp.concatenate([data.qpos[2:4], data.qpos[:2]])

  def goal_reached(self, achieved: jax.Array, goal: jax.Array) -> jax.Array:
    """1.0 where the block and the point are each within eps of theirs."""
    block = jp.linalg.norm(achieved[..., :2] - goal[..., :2], axis=-1)
    point = jp.linalg.norm(achieved[..., 2:] - goal[..., 2:], axis=-1)
    return ((block <= self.goal_eps) & (point <= self.goal_eps)).astype(
        jp.float32)

  def is_success(self, data: mjx.Data, task: base.Task) -> jax.Array:
    return self.goal_reached(self.achieved_goal(data), task.goal) > 0

  def is_feasible_goal(self, goals: jax.Array) -> jax.Array:
    return feasible(goals)

  def sample_goals(self, key: jax.Array, num: int) -> jax.Array:
    """[num, 4] uniform over the feasible goals in [-1, 1]^4."""
    return base.rejection_sample(
        key, num, lambda k, n: jax.random.uniform(
            k, (n, 4), minval=-GOAL_HALF, maxval=GOAL_HALF), feasible)

  def eval_goals(self) -> np.ndarray:
    """[num_eval_goals, 4] fixed uniform feasible draws."""
    # Concrete even when called while tracing (then as constants).
    with jax.ensure_compile_time_eval():
      return np.asarray(self.sample_goals(jax.random.PRNGKey(0),
                                          self.config.num_eval_goals))

  def default_goal(self) -> jax.Array:
    return jp.asarray(BLOCK_START + POINT_START, jp.float32)


# -- the scripted expert ------------------------------------------------------


def _segment_hits_square(p, q, centre, half):
  """Whether the segment p -> q passes through the open square of `half`
  around `centre` (slab test)."""
  d = q - p
  lo, hi = centre - half - p, centre + half - p
  small = jp.abs(d) < 1e-9
  safe = jp.where(small, 1.0, d)
  t1, t2 = lo / safe, hi / safe
  enter = jp.where(small, jp.where((lo < 0) & (hi > 0), -jp.inf, jp.inf),
                   jp.minimum(t1, t2))
  leave = jp.where(small, jp.where((lo < 0) & (hi > 0), jp.inf, -jp.inf),
                   jp.maximum(t1, t2))
  t_in, t_out = jp.max(enter), jp.min(leave)
  return jp.maximum(t_in, 0.0) < jp.minimum(t_out, 1.0)


class BlockPusherExpert:
  """Scripted pushing: `action(point, block, goal)` in [-1, 1]^2."""

  # Where the point keeps clear of the block (centre to centre, per axis):
  # the contact distance plus a margin, and the corners it goes round by.
  CLEAR = BLOCK_HALF + POINT_RADIUS + 0.05
  CORNER = BLOCK_HALF + POINT_RADIUS + 0.15
  PUSH_TOL = 0.08  # block error per axis it leaves alone

  def __init__(self, max_step: float):
    self.max_step = max_step

  def waypoint(self, p, q, block):
    """The next point on a path from p to q that goes round the block."""
    off = p - block
    inside = jp.max(jp.abs(off)) < self.CLEAR
    # Inside the clearance (after a push): straight out of the nearest face.
    axis = jp.argmax(jp.abs(off))
    out = block + off.at[axis].set(jp.sign(off[axis] + 1e-9) * self.CORNER)
    signs = jp.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], jp.float32)
    corners = block + self.CORNER * signs
    def hit(a, b):
      return _segment_hits_square(a, b, block, self.CLEAR)

    reach = jax.vmap(lambda c: hit(p, c))(corners)
    onward = jax.vmap(lambda c: hit(c, q))(corners)
    cost = (jp.linalg.norm(corners - p, axis=-1)
            + jp.linalg.norm(corners - q, axis=-1)
            + jp.where(onward, 4 * self.CORNER, 0.0)
            + jp.where(reach, jp.inf, 0.0)
            # At a corner with q still hidden: not that corner again.
            + jp.where(onward & (jp.linalg.norm(corners - p, axis=-1) < 0.05),
                       jp.inf, 0.0))
    via = corners[jp.argmin(cost)]
    return jp.where(inside, out, jp.where(hit(p, q), via, q))

  def target(self, point, block, goal):
    """Where the point heads next."""
    err = goal[:2] - block
    push_x = jp.abs(err[0]) > self.PUSH_TOL
    pushing = push_x | (jp.abs(err[1]) > self.PUSH_TOL)
    axis = jp.where(push_x, 0, 1)
    unit = jp.where(push_x, jp.array([1.0, 0.0]), jp.array([0.0, 1.0]))
    lateral = 1.0 - unit
    direction = jp.sign(err[axis])
    u = unit * direction
    off = point - block
    along, across = jp.dot(off, u), jp.dot(off, lateral)
    behind = block - u * self.CLEAR
    in_place = (along < -(BLOCK_HALF + POINT_RADIUS - 0.05)) & (
        jp.abs(across) < 0.1)
    # Push: on along the axis by what remains, back onto the block's
    # centre line.
    push = point + u * jp.minimum(jp.abs(err[axis]), self.max_step) - (
        lateral * across)
    go_behind = self.waypoint(point, behind, block)
    park = self.waypoint(point, goal[2:], block)
    return jp.where(pushing, jp.where(in_place, push, go_behind), park)

  def action(self, point, block, goal):
    t = self.target(point, block, goal)
    return jp.clip((t - point) / self.max_step, -1.0, 1.0)

  def act_on_obs(self, obs: jax.Array) -> jax.Array:
    """The action from observations [..., 12] (point xy, block xy,
    velocities, goal)."""
    flat = obs.reshape(-1, obs.shape[-1])
    act = jax.vmap(lambda o: self.action(o[:2], o[2:4], o[-4:]))(flat)
    return act.reshape(obs.shape[:-1] + (2,))
