"""Peg insertion under coarse perception: GUAPO's task (thesis ch. 4.6-4.7).

The thesis's real robot inserts a peg into a hole in a box whose pose a
camera-based estimator (DOPE) gives to about 2.5-3.5 cm. Here a square peg is
held by a Cartesian controller (the arm's free-space model, which the
thesis takes as known): an action in [-1, 1]^3 moves the position target by
up to `max_step` per 50 ms step (20 Hz, as in Table 4.1), and a stiff
position servo with bounded force tracks it, so contact forces stay bounded.
Gravity is compensated by that controller. The box, 20 x 20 x 10 cm with a
square through-hole, is a mocap body placed at each task's goal, so one
compiled model serves every hole position.

The goal is the centre of the hole's opening (3-d). The reward is the
indicator of Sg: the peg's tip at least `insert_depth` below the opening,
inside the hole (Algorithm 8's r_t = 1[s_t in Sg]). Episodes run their
whole length, as Algorithm 8's loop does, so the reward accrues while the
peg stays in: an episode that ended at Sg would be worth less to SAC than
its entropy bonus for carrying on.

Observations, concatenated in `OBS_LAYOUT` order:
- 'tip' (3): the tip's position, from the robot's kinematics (certain);
- 'velocity' (3): the tip's velocity (the thesis's "robot velocity");
- 'depth' (n x n): a wrist-mounted depth sensor, rays cast straight down
  from a grid around the peg, each reading the surface's height below the
  tip (the thesis's wrist camera, Fig. 4.8b: local, goal-free);
- 'estimate' (3): the perception system's estimate of the goal, drawn at
  reset as the true goal plus N(0, perception_std^2) in x and y (DOPE; the
  box stands on the table, so its height is known).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jp
import numpy as np
from mujoco import mjx

from envs import base

HOLE_HALF = 0.0125  # a 2.5 cm square hole
PEG_HALF = 0.011  # 1.5 mm clearance a side
PEG_HALF_LENGTH = 0.04
BOX_HALF = (0.1, 0.1, 0.05)
BOX_TOP = 2 * BOX_HALF[2]
# Hole centres: anywhere the box fits on the table's work area.
GOAL_HALF_RANGE = 0.15
# Table 4.1: every method starts about 75 cm from the goal.
START_TIP = (-0.45, 0.0, 0.7)
_WORKSPACE = ((-0.6, 0.6), (-0.6, 0.6), (0.0, 0.9))


@dataclasses.dataclass(frozen=True)
class PegInsertionConfig(base.EnvConfig):
  ctrl_dt: float = 0.05  # 20 Hz (Table 4.1: "a step is 50 ms").
  sim_dt: float = 0.005
  episode_length: int = 1000  # Fig. 4.9: episodes 1000 steps long.
  max_step: float = 0.01  # m of target motion per step (0.2 m/s)
  servo_gain: float = 1000.0  # N/m; with max_step, at most 10 N of push
  insert_depth: float = 0.03
  # DOPE's error (ch. 4.7: "around 2.5 to 3.5 cm of noise and error").
  perception_std: float = 0.03
  depth_grid: int = 7  # rays per side
  depth_span: float = 0.06  # m from the peg axis to the outermost rays
  depth_range: float = 0.3  # m below the tip; farther reads as this
  camera_height: float = 0.06  # m above the tip the rays start


OBS_PARTS = ('tip', 'velocity', 'depth', 'estimate')


class PegInsertion(base.MjxTaskEnv):
  """A Cartesian peg, a box with a hole at the goal, a noisy goal estimate."""

  config_class = PegInsertionConfig
  goal_size = 3

  def __init__(self, config=None, **overrides):
    super().__init__(config, **overrides)
    c = self.config
    if not (c.max_step > 0 and c.servo_gain > 0 and c.insert_depth > 0
            and c.perception_std >= 0 and c.depth_grid >= 1
            and c.depth_range > 0 and c.camera_height > 0):
      raise ValueError(f'invalid peg insertion config: {c}')

  @property
  def goal_eps(self) -> float:
    # Not the success test (that is Sg, below); the distance at which the
    # tip is as deep as success asks, straight under the opening.
    return self.config.insert_depth

  def mjcf(self) -> str:
    c = self.config
    bx, by, bz = BOX_HALF
    h = HOLE_HALF
    side_x = (bx - h) / 2
    walls = [  # (centre, half sizes) around the hole, box frame at the base
        ((h + side_x, 0, bz), (side_x, by, bz)),
        ((-h - side_x, 0, bz), (side_x, by, bz)),
        ((0, h + (by - h) / 2, bz), (h, (by - h) / 2, bz)),
        ((0, -h - (by - h) / 2, bz), (h, (by - h) / 2, bz)),
    ]
    wall_xml = '\n'.join(
        f'      <geom name="wall{i}" type="box" pos="{p[0]:.6g} {p[1]:.6g} '
        f'{p[2]:.6g}" size="{s[0]:.6g} {s[1]:.6g} {s[2]:.6g}" '
        f'rgba="0.6 0.5 0.3 1"/>' for i, (p, s) in enumerate(walls))
    joints = '\n'.join(
        f'      <joint name="{axis}" type="slide" axis="{vec}" '
        f'range="{lo} {hi}" damping="40"/>'
        for axis, vec, (lo, hi) in zip('xyz', ('1 0 0', '0 1 0', '0 0 1'),
                                       _WORKSPACE))
    actuators = '\n'.join(
        f'    <position joint="{axis}" kp="{c.servo_gain:g}" '
        f'ctrlrange="{lo} {hi}" forcerange="-30 30"/>'
        for axis, (lo, hi) in zip('xyz', _WORKSPACE))
    sx, sy, sz = START_TIP
    return f"""
<mujoco model="peg_insertion">
  <option timestep="{c.sim_dt}" gravity="0 0 0" iterations="8"
          ls_iterations="8"/>
  <default>
    <geom friction="0.3 0.005 0.0001" solref="0.005 1"/>
  </default>
  <asset>
    <!-- mjx.ray indexes the material table, so it must not be empty. -->
    <material name="table" rgba="0.8 0.8 0.8 1"/>
  </asset>
  <worldbody>
    <geom name="table" type="plane" size="1 1 0.01" material="table"/>
    <body name="box" mocap="true">
{wall_xml}
    </body>
    <body name="peg">
{joints}
      <geom name="tip" type="sphere" pos="0 0 {PEG_HALF}"
            size="{PEG_HALF}" mass="0.05" rgba="0.2 0.4 0.8 1"/>
      <geom name="peg" type="box" pos="0 0 {PEG_HALF + PEG_HALF_LENGTH}"
            size="{PEG_HALF} {PEG_HALF} {PEG_HALF_LENGTH}" mass="0.5"
            rgba="0.2 0.4 0.8 1"/>
    </body>
  </worldbody>
  <actuator>
{actuators}
  </actuator>
  <keyframe>
    <key name="start" qpos="{sx} {sy} {sz}"/>
  </keyframe>
</mujoco>
"""

  def _post_init(self) -> None:
    c = self.config
    self._init_qpos = jp.asarray(START_TIP)
    self._peg_body = self.mj_model.body('peg').id
    offsets = np.linspace(-c.depth_span, c.depth_span, c.depth_grid)
    grid = np.stack(np.meshgrid(offsets, offsets, indexing='ij'), -1)
    self._ray_offsets = jp.asarray(np.concatenate(
        [grid.reshape(-1, 2), np.full((c.depth_grid ** 2, 1),
                                      c.camera_height)], -1))
    sizes = {'tip': 3, 'velocity': 3, 'depth': c.depth_grid ** 2,
             'estimate': 3}
    start, self.obs_slices = 0, {}
    for part in OBS_PARTS:
      self.obs_slices[part] = slice(start, start + sizes[part])
      start += sizes[part]

  # -- tasks ----------------------------------------------------------------

  def goal_bounds(self):
    # float32, as the goals are: the box top is both bounds.
    low = np.array([-GOAL_HALF_RANGE, -GOAL_HALF_RANGE, BOX_TOP], np.float32)
    high = np.array([GOAL_HALF_RANGE, GOAL_HALF_RANGE, BOX_TOP], np.float32)
    return low, high

  def is_feasible_goal(self, goals: jax.Array) -> jax.Array:
    low, high = self.goal_bounds()
    return jp.all((goals >= low - 1e-6) & (goals <= high + 1e-6), -1)

  def sample_goals(self, key: jax.Array, num: int) -> jax.Array:
    return self.sample_goal_space(key, num)

  def eval_goals(self) -> np.ndarray:
    offsets = np.linspace(-GOAL_HALF_RANGE, GOAL_HALF_RANGE, 3)
    xy = np.stack(np.meshgrid(offsets, offsets, indexing='ij'), -1)
    xy = xy.reshape(-1, 2)
    return np.concatenate([xy, np.full((len(xy), 1), BOX_TOP)], -1)

  def default_goal(self) -> jax.Array:
    return jp.asarray([0.0, 0.0, BOX_TOP])

  # -- the env contract -----------------------------------------------------

  def _place(self, data: mjx.Data, task: base.Task) -> mjx.Data:
    box_base = task.goal - jp.asarray([0.0, 0.0, BOX_TOP])
    return data.replace(mocap_pos=box_base[None].astype(data.mocap_pos.dtype))

  def _reset(self, rng: jax.Array, task: base.Task | None) -> base.State:
    rng, noise_key = jax.random.split(rng)
    state = super()._reset(rng, task)
    goal = state.info['task'].goal
    noise = self.config.perception_std * jax.random.normal(noise_key, (2,))
    estimate = goal.at[:2].add(noise)
    info = dict(state.info, estimate=estimate)
    return state.replace(obs=self._get_obs(state.data, info), info=info)

  def _ctrl_from_action(self, action: jax.Array,
                        data: mjx.Data) -> jax.Array:
    # Targets relative to the tip, so the servo's push on contact is at
    # most servo_gain * max_step.
    return self._position_targets(action, data, self.config.max_step)

  def _step(self, state: base.State, action: jax.Array) -> base.State:
    state = super()._step(state, action)
    return state.replace(done=jp.zeros_like(state.done))

  def achieved_goal(self, data: mjx.Data) -> jax.Array:
    return data.qpos[:3]

  def in_goal_set(self, tip: jax.Array, goal: jax.Array) -> jax.Array:
    """Sg: the tip inside the hole, insert_depth below the opening."""
    inside = jp.all(jp.abs(tip[..., :2] - goal[..., :2]) < HOLE_HALF, -1)
    return inside & (tip[..., 2] <= goal[..., 2] - self.config.insert_depth)

  def is_success(self, data: mjx.Data, task: base.Task) -> jax.Array:
    return self.in_goal_set(self.achieved_goal(data), task.goal)

  def goal_reached(self, achieved: jax.Array, goal: jax.Array) -> jax.Array:
    return self.in_goal_set(achieved, goal).astype(jp.float32)

  def depth_image(self, data: mjx.Data) -> jax.Array:
    """[n * n] surface heights below the tip, clipped to depth_range."""
    c = self.config
    origins = data.qpos[:3] + self._ray_offsets
    down = jp.asarray([0.0, 0.0, -1.0])
    dist, _ = jax.vmap(lambda p: mjx.ray(
        self.mjx_model, data, p, down, bodyexclude=self._peg_body))(origins)
    depth = jp.where(dist < 0, c.depth_range + c.camera_height, dist)
    return jp.minimum(depth - c.camera_height, c.depth_range)

  def _get_obs(self, data: mjx.Data, info: dict) -> jax.Array:
    estimate = info.get('estimate', jp.zeros(3, data.qpos.dtype))
    return jp.concatenate([data.qpos[:3], data.qvel[:3],
                           self.depth_image(data), estimate])

  # -- the model-based controllers (the arm's free-space model + the box's
  # CAD: what pi_MB knows) ------------------------------------------------

  def servo_action(self, tip: jax.Array, target: jax.Array) -> jax.Array:
    """The action that moves the tip straight towards `target`."""
    return jp.clip((target - tip) / self.config.max_step, -1.0, 1.0)

  def approach_action(self, tip: jax.Array, estimate: jax.Array,
                      height: float) -> jax.Array:
    """GUAPO's pi_MB: to `height` above the estimated opening."""
    estimate = jp.asarray(estimate)
    return self.servo_action(tip, estimate.at[..., 2].add(height))

  def insertion_action(self, tip: jax.Array, estimate: jax.Array,
                       align_tol: float = 0.005, height: float = 0.03,
                       push: float = 0.05) -> jax.Array:
    """The scripted insertion of Table 4.1's MB baselines: hover `height`
    above the estimated opening until within align_tol of its axis, then
    push down towards `push` below it."""
    tip = jp.asarray(tip)
    estimate = jp.broadcast_to(jp.asarray(estimate), tip.shape)
    aligned = jp.max(jp.abs(estimate[..., :2] - tip[..., :2]), -1,
                     keepdims=True) <= align_tol
    dz = jp.where(aligned, -push, height)
    return self.servo_action(tip, estimate.at[..., 2].add(dz[..., 0]))

  def locate_goal(self, tip: jax.Array, estimate: jax.Array) -> jax.Array:
    """The opening, once the tip is in Sg: on the tip's axis, at the box
    top that the estimate (the CAD model) already knows."""
    return jp.asarray(tip).at[..., 2].set(estimate[..., 2])

  def obs_part(self, obs: jax.Array, part: str) -> jax.Array:
    """One named part of observations [..., O] (see OBS_PARTS)."""
    return obs[..., self.obs_slices[part]]
