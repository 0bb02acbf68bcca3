"""Fetch Pick & Place and Fetch Stack Two (thesis ch. 4.5, Fig. 4.2c-d).

The thesis's Fetch tasks are Nair et al.'s: a gripper picks a block and puts
it at a point in space (the target may be in the air), or stacks two blocks
at a place on the table. Control is 4-D: a change in the end-effector's
(x, y, z) and the gripper opening. The goal is the block's position (3-D) or
both blocks' positions (6-D).

Why a gripper of our own rather than a package's Fetch assets: the robot
arm of those assets is only a carrier for the end-effector (their control is
a Cartesian mocap target; the arm follows), yet MJX would step its 7 links,
their meshes and contacts in every env of a batch; and they would add a
dependency. Here the end-effector is the whole robot, so MJX steps little
more than the blocks' contacts.

Model (metres, kg, seconds; the table top is the plane z = 0, the world
origin under the gripper's start):
  - Gripper: a body on three slide joints (x, y, z) held by position
    servos (kp 2000 N/m, joint damping 95 N s/m, critical for its 1.1 kg
    with fingers) under gravity compensation, so it holds still under zero
    action and sags 2.5 mm holding a block. An action moves the servos'
    targets by 0.05 m per unit (Gym Fetch's scale) from where they were
    (as Gym Fetch's mocap target moves), kept in the workspace |x|, |y| <=
    0.3, 0.02 <= z <= 0.55. The gain is low enough for a grasp to hold
    through a full step: a 0.05 m jump of the target accelerates gripper
    and block (1.6 kg) by at most ~60 m/s^2, which takes ~35 N of
    friction with the block's weight (with kp 5000, 15 N fingers and no
    finger equality, blocks slipped out: the expert succeeded on 45 of 64
    goals in MuJoCo C).
  - Two fingers on slide joints along y (0 to 0.05 m each from the centre
    line), each a 3 x 1 x 3 cm box driven by a position servo of kp 2000
    with its force capped at 40 N: closed on a block they squeeze it with
    40 N each, 80 N of friction at most. An equality keeps the fingers
    symmetric, so a sideways load on a held block is borne by the gripper,
    not by the (saturated) finger servos. The action's 4th entry maps
    [-1, 1] onto a finger target of 0 (closed) to 0.05 (open).
  - Blocks: 5 cm cubes of 0.5 kg on free joints, resting at z = 0.025.
  - Contacts: fingers with blocks (friction 1, condim 4: torsional friction
    keeps a grasped block from swinging about the grasp axis), blocks with
    the table and with each other (friction 1, condim 3); stiff (solref 2
    timesteps, solimp 0.95-0.99: a squeezed finger sinks <0.1 mm into a
    block, where MuJoCo's default let it sink 12 mm). Fingers never touch
    the table (the workspace keeps them above it) or each other.
  - Timestep 0.002 s, 20 sub-steps per 0.04 s control step (Gym Fetch's
    n_substeps 20).

Goals (Gym Fetch's ranges, as the thesis's Fetch variant used): the gripper
starts at (0, 0, 0.15) with the fingers open; each block starts uniform in
the 0.3 x 0.3 m square around the gripper's xy, at least 0.1 m from it (and,
for two blocks, 0.1 m from each other and from the stack's place). Pick &
Place targets are uniform in the same square at the block's resting height,
raised by U(0, 0.45) m with probability 1/2 (in the air); success within
0.05 m, horizon 100. Stack Two's goal is a place (x, y) in that square:
block 0 resting there and block 1 on top, (x, y, 0.025, x, y, 0.075); success
when each block is within 0.05 m of its target, horizon 150.

The expert (`FetchExpert`) is scripted and depends only on the observation:
it goes above the block, descends, closes the fingers, carries the block to
its target (over it, then down); for stacking it does so for block 0, and
once block 0 sits at its target, for block 1.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jp
import numpy as np
from mujoco import mjx

from envs import base
from envs import tuning as tuning_lib

HALF = 0.025  # block half-side
GRIP_START = (0.0, 0.0, 0.15)
FINGER_OPEN = 0.05
WORKSPACE_LOW = (-0.3, -0.3, 0.02)
WORKSPACE_HIGH = (0.3, 0.3, 0.55)
OBJ_RANGE = 0.15
TARGET_RANGE = 0.15
AIR_HEIGHT = 0.45
# Observation layout: gripper xyz, its velocity, the fingers' positions and
# velocities; then per block its position, position relative to the gripper,
# quaternion, linear and angular velocity; then the goal.
GRIP_OBS = 10
BLOCK_OBS = 16


@dataclasses.dataclass(frozen=True)
class FetchConfig(base.EnvConfig):
  """Fetch-task settings.

  Attributes:
    num_blocks: 1 (Pick & Place) or 2 (Stack Two).
    goal_eps: success distance of each block (Gym Fetch's 0.05).
    target_in_air: Pick & Place targets rise off the table half the time.
    max_step: end-effector displacement per unit action (m).
    block_mass: each block's mass (kg).
    finger_force: the fingers' squeeze cap (N).
    friction: sliding friction of the fingers and blocks.
    num_eval_goals: fixed goals of the coverage metric.
  """

  ctrl_dt: float = 0.04
  sim_dt: float = 0.002
  episode_length: int = 100
  num_blocks: int = 1
  goal_eps: float = 0.05
  target_in_air: bool = True
  max_step: float = 0.05
  block_mass: float = 0.5
  finger_force: float = 40.0
  friction: float = 1.0
  num_eval_goals: int = 256


class FetchTask(base.MjxTaskEnv):
  """A gripper and `num_blocks` blocks on a table; goal: block positions."""

  config_class = FetchConfig

  @property
  def goal_size(self) -> int:
    return 3 * self.config.num_blocks

  @property
  def goal_eps(self) -> float:
    return self.config.goal_eps

  @property
  def action_size(self) -> int:
    return 4  # the two finger servos share one command

  # -- model ------------------------------------------------------------

  def mjcf(self) -> str:
    cfg = self.config
    fr = f'{cfg.friction:g} 0.005 0.0001'
    colours = ('.85 .25 .2 1', '.2 .45 .85 1')
    blocks = '\n'.join(
        f'    <body name="block{k}" pos="0 0 {HALF}"><freejoint '
        f'name="block{k}"/><geom name="block{k}" type="box" size="{HALF} '
        f'{HALF} {HALF}" mass="{cfg.block_mass:g}" friction="{fr}" '
        f'condim="3" contype="1" conaffinity="3" rgba="{colours[k]}"/>'
        f'</body>' for k in range(cfg.num_blocks))
    finger = lambda side, sign: (  # noqa: E731
        f'<body name="finger_{side}"><joint name="finger_{side}" '
        f'type="slide" axis="0 {sign} 0" range="0 {FINGER_OPEN}" '
        f'damping="10"/><geom name="finger_{side}" type="box" '
        f'pos="0 {sign * 0.005:g} 0.005" size="0.015 0.005 0.015" mass="0.05" '
        f'friction="{fr}" condim="4" contype="4" conaffinity="1" '
        f'rgba=".3 .3 .3 1"/></body>')
    slides = ''.join(
        f'<joint name="grip_{a}" type="slide" axis="{axis}" damping="95"/>'
        for a, axis in (('x', '1 0 0'), ('y', '0 1 0'), ('z', '0 0 1')))
    lo, hi = WORKSPACE_LOW, WORKSPACE_HIGH
    servos = '\n'.join(
        f'    <position name="grip_{a}" joint="grip_{a}" kp="2000" '
        f'ctrlrange="{lo[k]:g} {hi[k]:g}"/>' for k, a in enumerate('xyz'))
    f = cfg.finger_force
    fingers = '\n'.join(
        f'    <position name="finger_{s}" joint="finger_{s}" kp="2000" '
        f'ctrlrange="0 {FINGER_OPEN}" forcerange="{-f:g} {f:g}"/>'
        for s in ('l', 'r'))
    return f"""
<mujoco model="fetch_{cfg.num_blocks}">
  <option timestep="{cfg.sim_dt}" iterations="20" ls_iterations="10"/>
  <default>
    <geom solref="{2 * cfg.sim_dt:g} 1" solimp="0.95 0.99 0.001"/>
  </default>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <geom name="table" type="plane" size="0.5 0.5 0.05" friction="{fr}"
          contype="2" conaffinity="0" rgba=".7 .6 .45 1"/>
    <body name="gripper" gravcomp="1">{slides}
      <geom name="palm" type="box" pos="0 0 0.03" size="0.015 0.06 0.01"
            mass="1" contype="0" conaffinity="0" rgba=".3 .3 .3 1"/>
      {finger('l', 1)}
      {finger('r', -1)}
    </body>
{blocks}
  </worldbody>
  <actuator>
{servos}
{fingers}
  </actuator>
  <equality>
    <joint joint1="finger_l" joint2="finger_r"/>
  </equality>
</mujoco>"""

  def mjx_tuning(self) -> tuning_lib.MjxTuning:
    # MuJoCo C's Newton solver took at most 7 (one block) and 9 (two)
    # iterations over 8 expert episodes, 3-4 at the 99th percentile. Every
    # contact can touch at once (a grasp on the table), so no contact cap;
    # joint damping is explicit-stable (damping dt / mass <= 0.4).
    return tuning_lib.MjxTuning(iterations=8, ls_iterations=6,
                                eulerdamp=False)

  def _post_init(self) -> None:
    self._grip_low = jp.asarray(WORKSPACE_LOW)
    self._grip_high = jp.asarray(WORKSPACE_HIGH)

  # -- control ----------------------------------------------------------

  def _ctrl_from_action(self, action: jax.Array,
                        data: mjx.Data) -> jax.Array:
    """The gripper's targets move by max_step * action[:3] from where they
    were (a mocap-like Cartesian command); the fingers' target is
    action[3] mapped onto [closed, open]."""
    action = jp.clip(action, -1.0, 1.0)
    grip = jp.clip(data.ctrl[:3] + self.config.max_step * action[:3],
                   self._grip_low, self._grip_high)
    width = 0.5 * FINGER_OPEN * (action[3] + 1.0)
    return jp.concatenate([grip, jp.stack([width, width])]).astype(
        data.ctrl.dtype)

  def _place(self, data: mjx.Data, task: base.Task) -> mjx.Data:
    """The servos start at the start state (they hold it)."""
    del task
    return data.replace(ctrl=data.qpos[:5].astype(data.ctrl.dtype))

  # -- obs ---------------------------------------------------------------

  def block_pos(self, data: mjx.Data) -> jax.Array:
    """[num_blocks, 3]."""
    n = self.config.num_blocks
    return data.qpos[5:].reshape(n, 7)[:, :3]

  def _get_obs(self, data: mjx.Data, info: dict) -> jax.Array:
    n = self.config.num_blocks
    grip = data.qpos[:3]
    q = data.qpos[5:].reshape(n, 7)
    v = data.qvel[5:].reshape(n, 6)
    blocks = jp.concatenate([q[:, :3], q[:, :3] - grip, q[:, 3:], v], -1)
    return jp.concatenate([grip, data.qvel[:3], data.qpos[3:5],
                           data.qvel[3:5], blocks.ravel(),
                           info['task'].goal])

  # -- starts ------------------------------------------------------------

  def _start_qpos(self, xy: jax.Array) -> jax.Array:
    """qpos of the gripper at its start, open, and blocks at xy [n, 2]."""
    n = self.config.num_blocks
    blocks = jp.concatenate([xy, jp.full((n, 1), HALF), jp.ones((n, 1)),
                             jp.zeros((n, 3))], -1)
    return jp.concatenate([jp.asarray(GRIP_START),
                           jp.full((2,), FINGER_OPEN), blocks.ravel()])

  def _sample_block_xy(self, key: jax.Array, avoid: jax.Array) -> jax.Array:
    """[n, 2] block xy, 0.1 m from the gripper, each other and `avoid`."""
    n = self.config.num_blocks

    def propose(k, num):
      return jax.random.uniform(k, (num, n, 2), minval=-OBJ_RANGE,
                                maxval=OBJ_RANGE) + jp.asarray(GRIP_START[:2])

    def accept(xy):  # [num, n, 2]
      far = lambda a, b: jp.linalg.norm(a - b, axis=-1) >= 0.1  # noqa: E731
      ok = jp.all(far(xy, jp.asarray(GRIP_START[:2])) & far(xy, avoid), -1)
      if n == 2:
        ok &= far(xy[:, 0], xy[:, 1])
      return ok

    return base.rejection_sample(key, 1, propose, accept, oversample=32)[0]

  def _avoid(self, goal: jax.Array) -> jax.Array:
    """The xy the blocks must start clear of: Stack Two's place."""
    if self.config.num_blocks == 1:
      return jp.full((2,), 10.0)
    return goal[:2]

  def sample_start(self, key: jax.Array):
    qpos = self._start_qpos(self._sample_block_xy(key, jp.full((2,), 10.0)))
    return qpos, jp.zeros(self.mj_model.nv)

  def make_tasks(self, key: jax.Array, goals: jax.Array) -> base.Task:
    keys = jax.random.split(key, goals.shape[0])
    qpos = jax.vmap(lambda k, g: self._start_qpos(
        self._sample_block_xy(k, self._avoid(g))))(keys, goals)
    return base.Task(goal=goals, qpos=qpos,
                     qvel=jp.zeros((goals.shape[0], self.mj_model.nv)))

  def sample_task(self, key: jax.Array) -> base.Task:
    goal_key, start_key = jax.random.split(key)
    goal = self.sample_goals(goal_key, 1)
    return jax.tree.map(lambda x: x[0], self.make_tasks(start_key, goal))

  # -- goal space ----------------------------------------------------------

  def achieved_goal(self, data: mjx.Data) -> jax.Array:
    return self.block_pos(data).ravel()

  def goal_bounds(self):
    c = np.asarray(GRIP_START[:2])
    top = HALF + (AIR_HEIGHT if self.config.num_blocks == 1 else 2 * HALF)
    low = np.concatenate([c - TARGET_RANGE, [HALF]])
    high = np.concatenate([c + TARGET_RANGE, [top]])
    n = self.config.num_blocks
    # float32 corners: the goals' own rounding of 0.025 + 0.05 is not above
    # them.
    return (np.tile(low, n).astype(np.float32),
            np.tile(high, n).astype(np.float32))

  def goal_reached(self, achieved: jax.Array, goal: jax.Array) -> jax.Array:
    """1.0 where every block is within eps of its target."""
    shape = achieved.shape[:-1] + (self.config.num_blocks, 3)
    gaps = jp.linalg.norm(achieved.reshape(shape) - goal.reshape(shape),
                          axis=-1)
    return jp.all(gaps <= self.goal_eps, axis=-1).astype(jp.float32)

  def is_success(self, data: mjx.Data, task: base.Task) -> jax.Array:
    return self.goal_reached(self.achieved_goal(data), task.goal) > 0

  def is_feasible_goal(self, goals: jax.Array) -> jax.Array:
    low, high = self.goal_bounds()
    inside = jp.all((goals >= low - 1e-6) & (goals <= high + 1e-6), axis=-1)
    if self.config.num_blocks == 1:
      return inside
    # Stacked: block 1 right on top of block 0.
    on_top = jp.linalg.norm(goals[..., 3:] - goals[..., :3] - jp.asarray(
        [0.0, 0.0, 2 * HALF]), axis=-1) < 1e-6
    return inside & on_top

  def sample_goals(self, key: jax.Array, num: int) -> jax.Array:
    xy_key, air_key, height_key = jax.random.split(key, 3)
    xy = jax.random.uniform(xy_key, (num, 2), minval=-TARGET_RANGE,
                            maxval=TARGET_RANGE) + jp.asarray(GRIP_START[:2])
    if self.config.num_blocks == 2:
      low = jp.concatenate([xy, jp.full((num, 1), HALF)], -1)
      return jp.concatenate([low, low + jp.asarray([0.0, 0.0, 2 * HALF])], -1)
    z = jp.full((num, 1), HALF)
    if self.config.target_in_air:
      up = jax.random.uniform(air_key, (num, 1)) < 0.5
      z = z + jp.where(up, jax.random.uniform(height_key, (num, 1),
                                              maxval=AIR_HEIGHT), 0.0)
    return jp.concatenate([xy, z], -1)

  def eval_goals(self) -> np.ndarray:
    """[num_eval_goals, goal_size] fixed draws of the goal distribution."""
    # Concrete even when called while tracing (then as constants).
    with jax.ensure_compile_time_eval():
      return np.asarray(self.sample_goals(jax.random.PRNGKey(0),
                                          self.config.num_eval_goals))

  def default_goal(self) -> jax.Array:
    return jp.asarray(self.eval_goals()[0])


class FetchPickPlace(FetchTask):
  """One block to a target on the table or in the air."""


@dataclasses.dataclass(frozen=True)
class FetchStackConfig(FetchConfig):
  num_blocks: int = 2
  episode_length: int = 150


class FetchStackTwo(FetchTask):
  """Two blocks stacked at a place on the table."""

  config_class = FetchStackConfig


# -- the scripted expert ------------------------------------------------------


class FetchExpert:
  """Scripted pick-and-place; `act_on_obs(obs)` -> [..., 4] actions.

  Each step it looks at the block it is working on (block 0 until it sits
  within `PLACED` of its target, then block 1) and acts by phase:
  not above it: rise to HOVER over the block's height, then go over it,
  fingers open; above it: descend to it; at it, fingers apart: close;
  fingers closed on it: carry it over its target, then down onto it.
  """

  HOVER = 0.06  # height over the block it travels at
  ALIGNED = 0.008  # xy error it descends within
  AT = 0.008  # height error it closes the fingers within
  PLACED = 0.02  # a block this near its target is left there
  GAIN = 1.0  # the fraction of the remaining error commanded per step

  def __init__(self, num_blocks: int, max_step: float):
    self.num_blocks = num_blocks
    self.max_step = max_step

  def _pick_place(self, grip, width, still, block, target):
    """(displacement of the gripper, finger command) for one block."""
    rel = block - grip
    xy_err = jp.linalg.norm(rel[:2])
    # Closed on it: fingers at rest, the block between them (a turned
    # block holds them a little wider than its side).
    held = (xy_err < 0.03) & (jp.abs(rel[2]) < 0.03) & (width < 0.075) & still
    # Approach: rise first when low and away, then over the block, down.
    hover = block[2] + self.HOVER
    low = grip[2] < block[2] + 0.75 * self.HOVER
    rise = grip.at[2].set(hover)
    over = block.at[2].set(hover)
    approach = jp.where(
        xy_err > self.ALIGNED,
        jp.where(low & (xy_err > 0.02), rise, over),
        block)
    at_block = (xy_err <= self.ALIGNED) & (jp.abs(rel[2]) <= self.AT)
    # Carry: the block over its target, then down onto it.
    t_err = jp.linalg.norm((target - block)[:2])
    lifted = target.at[2].set(jp.maximum(target[2], block[2]) + 0.03)
    aim = jp.where(t_err > 0.01, lifted, target)
    # Off the table before moving sideways (table friction would drag it).
    aim = jp.where((t_err > 0.01) & (block[2] < HALF + 0.02),
                   block.at[2].add(0.05), aim)
    carry = grip + (aim - block)
    goal = jp.where(held, carry, jp.where(at_block, grip, approach))
    close = held | at_block
    return goal - grip, jp.where(close, -1.0, 1.0)

  def action(self, obs: jax.Array) -> jax.Array:
    grip = obs[:3]
    width = obs[6] + obs[7]
    still = jp.all(jp.abs(obs[8:10]) < 0.02)
    n = self.num_blocks
    blocks = obs[GRIP_OBS:GRIP_OBS + n * BLOCK_OBS].reshape(n, BLOCK_OBS)[:, :3]
    targets = obs[-3 * n:].reshape(n, 3)
    placed = jp.linalg.norm(blocks - targets, axis=-1) < self.PLACED
    # The first block not yet placed (the last one once all are).
    k = jp.where(jp.all(placed), n - 1, jp.argmin(placed))
    move, fingers = self._pick_place(grip, width, still, blocks[k], targets[k])
    step = jp.clip(self.GAIN * move / self.max_step, -1.0, 1.0)
    return jp.concatenate([step, fingers[None]])

  def act_on_obs(self, obs: jax.Array) -> jax.Array:
    flat = obs.reshape(-1, obs.shape[-1])
    return jax.vmap(self.action)(flat).reshape(obs.shape[:-1] + (4,))
