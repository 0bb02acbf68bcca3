"""Block Hopper and Block Half-Cheetah: HiPPO's wall-hopping tasks (thesis ch. 2.7, Fig. 2.8a-b, A.2).

A planar Hopper or Half-Cheetah runs along +x over walls of random heights
standing at regular intervals; the reward is +1 for each wall cleared and
nothing else (ch. 2.7). The thesis's own Block environments were never
released, so what the thesis does not fix is chosen here and named in the
config: wall spacing, thickness and height range, the number of walls.

Robots. Gym's Hopper (3 links and a foot on a planar root: slide x, slide
z, pitch; 3 motors of gear 200) and Half-Cheetah (torso and head, two
3-link legs; 6 motors, total mass 14 kg), both written here in local
coordinates after Gym's MJCF, with Gym's control rates: the Hopper steps
0.002 s four times per 0.008 s control step, the Cheetah 0.01 s five times
per 0.05 s step. Gym integrates with RK4; we use MuJoCo's semi-implicit
Euler (joint damping implicit), as Brax's MJX ports of both robots do, at
the same timesteps. Start states carry Gym's reset noise (Hopper:
U(+-0.005) on qpos and qvel; Cheetah: U(+-0.1) on qpos, 0.1 N(0, 1) on
qvel).

Contacts. Each capsule of the robots is drawn (and weighs) as in Gym but
collides through a row of spheres inscribed in it, centres at most 1.5
radii apart along its axis (so a wall edge reaches at most 0.34 radii into
the capsule between two spheres); the spheres have no mass. MuJoCo C and
MJX orient a capsule-on-plane contact's friction pyramid differently once
the capsule is steep, and their capsule-box contacts differ at edges
(envs/ant.py); sphere-plane and sphere-box contacts agree, which keeps MJX
equal to MuJoCo C (tests/test_physics_backends.py). Every robot geom meets
the floor (condim 3) and the walls but not the robot itself. Walls are
frictionless (condim 1, priority 1), as the mazes' walls are. The Hopper
drops Gym's 1 mm contact margin: with it, MJX and MuJoCo C parted by
1.2e-2 in qpos within 100 float64 steps of the Hopper running into a wall;
without it they agree to 1e-15 there (tests/test_block_tasks.py; the
Cheetah, without a margin in Gym, to 1e-11).

Walls. Wall k (k = 0 .. `num_walls` - 1) is a box `wall_length` thick
along x, centred at x_k = `first_wall` + k `wall_spacing`, of height h_k ~
U(`wall_height_range`) drawn per episode. The heights are the episode's
`BlockTask.wall_heights` [num_walls], which `sample_task` draws on the
device from its key, so every env of a vmapped batch has its own walls.
How a height reaches the physics: in MJX the model (geom sizes and
positions) is shared by the batch, so a per-env wall cannot be a resized
or moved model geom; mocap bodies' poses (`mocap_pos`) live in the Data,
which is per env. Each wall is therefore a box of the full height H (the
range's top) on a mocap body whose z puts its top at h_k: the rest of the
box is pushed into the floor, which it never collides with (the floor and
the walls carry no contype bits; only the robot's spheres do). Only two
mocap walls exist: the previous wall (the last one the torso has passed)
and the next one sit on slots k mod 2, and after each step the slot of
the wall two behind moves to the wall after next. A wall is only re-placed once the torso is a full spacing
past it, beyond the robot's reach (`reach`, which construction checks
the spacing against and tests/test_block_tasks.py measures), so the
robot meets exactly the walls of the task with two boxes' contacts,
however many walls there are. Indices outside 0 .. num_walls - 1 (the
"previous" wall at the start, the "next" one after the last) are walls of
height 0 on the same grid, buried below the floor.

Reward and termination. The torso's x (qpos[0]) passing x_k clears wall
k: n = #{k : x_k <= x} walls are behind the torso, and a step earns the
increase of max(n) over the episode, so each wall pays +1 once however
often the robot goes back and forth (the walls are solid, so passing x_k
means going over wall k). The running max rides in the Data
(`userdata[0]`, `walls_cleared`), so that a restored state (Brax's
auto-reset) restores it too. The Hopper's episode ends when it is unhealthy
as in Gym's Hopper (torso z <= 0.7 or |pitch| >= 0.2 rad, or |qpos[2:],
qvel| reaching 100); the Cheetah, like Gym's, never ends early. The
horizon is 1000 steps (A.2).

Observation (A.2): the robot's own state, then the next wall's height,
length, x position and signed distance x_k - x from the torso, then the
same four for the previous wall (which the robot can still touch). A.2
gives the robots' own states 14 (Hopper) and 20 (Cheetah) dimensions;
Gym's observations (11 and 17) plus the CoM (rllab's `get_body_com` of the
torso, the root: `subtree_com`, 3) add up to them, and are what is
observed here: Hopper qpos[1:] 5, qvel clipped to +-10 as Gym does 6, CoM
3; Cheetah qpos[1:] 8, qvel 9, CoM 3. `agent_obs_size` is that size, what
a skill reads. Walls add 8: 22 and 28 in all.

MJX settings: none (`mjx_tuning` returns None); the models step with
MuJoCo's default solver settings.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx

from envs import base

# The spheres standing in for a capsule are at most this many radii apart.
_SPHERE_SPACING = 1.5
# The walls' half-width across the plane of motion (y).
_WALL_HALF_WIDTH = 1.0
_NUM_SLOTS = 2


@struct.dataclass
class BlockTask(base.Task):
  """A Block episode: the start state and every wall's height [num_walls]."""

  wall_heights: jax.Array


@dataclasses.dataclass(frozen=True)
class BlockConfig(base.EnvConfig):
  """Attributes:
    num_walls: walls per episode (a static shape).
    first_wall: x of wall 0's centre.
    wall_spacing: distance between consecutive walls' centres.
    wall_length: every wall's thickness along x.
    wall_height_range: (low, high) of the uniform height draw.
    reset_noise: half-width of the uniform noise on the start qpos.
    terminate_unhealthy: end the episode on Gym's unhealthy test (the
      Hopper only; the Cheetah has none).
  """

  episode_length: int = 1000
  reward: str = 'walls'
  num_walls: int = 20
  first_wall: float = 3.0
  wall_spacing: float = 3.0
  wall_length: float = 0.2
  wall_height_range: tuple[float, float] = (0.1, 0.3)
  reset_noise: float = 0.005
  terminate_unhealthy: bool = True
  # False: every wall has height 0 (buried below the floor), the wall-less
  # plane of Fig. 2.12's DIAYN pretraining ("trained without walls").
  walls: bool = True


@dataclasses.dataclass(frozen=True)
class BlockHopperConfig(BlockConfig):
  """Gym's Hopper rates: 4 x 0.002 s per control step."""

  ctrl_dt: float = 0.008
  sim_dt: float = 0.002
  # Gym's healthy torso height and pitch.
  healthy_z: float = 0.7
  healthy_angle: float = 0.2


@dataclasses.dataclass(frozen=True)
class BlockHalfCheetahConfig(BlockConfig):
  """Gym's Half-Cheetah rates: 5 x 0.01 s per control step; 100 walls at
  4 m make 400 m of track for the 50 s episode."""

  ctrl_dt: float = 0.05
  sim_dt: float = 0.01
  num_walls: int = 100
  wall_spacing: float = 4.0
  first_wall: float = 4.0
  reset_noise: float = 0.1
  qvel_noise: float = 0.1
  terminate_unhealthy: bool = False


def capsule(name: str, start, end, radius: float, attrs: str = '') -> str:
  """A capsule from `start` to `end` (body frame) that collides with
  nothing, and its massless collision spheres: both end centres and
  evenly spaced ones between, at most `_SPHERE_SPACING` radii apart."""
  start, end = np.asarray(start, float), np.asarray(end, float)
  length = np.linalg.norm(end - start)
  count = max(2, math.ceil(length / (_SPHERE_SPACING * radius)) + 1)
  fmt = lambda v: ' '.join(f'{x:.6g}' for x in v)
  text = (f'\n<geom name="{name}" type="capsule" fromto="{fmt(start)} '
          f'{fmt(end)}" size="{radius:g}" contype="0" conaffinity="0" '
          f'{attrs}/>')
  for i, t in enumerate(np.linspace(0.0, 1.0, count)):
    centre = start + t * (end - start)
    text += (f'\n<geom name="{name}_s{i}" type="sphere" pos="{fmt(centre)}" '
             f'size="{radius:g}" density="0" contype="3" conaffinity="0" '
             f'group="3" {attrs}/>')
  return text


def _axis_capsule(name: str, pos, angle: float, half: float, radius: float,
                  attrs: str = '') -> str:
  """Gym's pos + axisangle="0 1 0 angle" capsule of half-length `half`."""
  axis = np.array([math.sin(angle), 0.0, math.cos(angle)])
  pos = np.asarray(pos, float)
  return capsule(name, pos - half * axis, pos + half * axis, radius, attrs)


def _indent(text: str, spaces: int) -> str:
  return text.replace('\n', '\n' + ' ' * spaces)


class BlockTaskEnv(base.MjxTaskEnv):
  """A planar robot among walls of per-episode heights (subclasses give the
  robot's MJCF body, reset noise and health test)."""

  config_class = BlockConfig
  model_name = 'block'
  # The robot's reach along x from its torso, which walls must exceed.
  reach: float = 0.0

  def __init__(self, config=None, **overrides):
    super().__init__(config, **overrides)
    cfg = self.config
    if cfg.reward != 'walls':
      raise ValueError(f"the Block tasks' reward is 'walls', got "
                       f'{cfg.reward!r}')
    low, high = cfg.wall_height_range
    if not 0 < low <= high:
      raise ValueError(f'wall heights need 0 < low <= high, got {low, high}')
    if cfg.num_walls < 1:
      raise ValueError(f'num_walls must be >= 1, got {cfg.num_walls}')
    # A slot moves off wall k once the torso passes x_{k+1}, putting wall k
    # a spacing behind it, and onto wall k + 2, a spacing ahead.
    if cfg.wall_spacing - 0.5 * cfg.wall_length <= self.reach:
      raise ValueError(f'wall_spacing {cfg.wall_spacing} is within the '
                       f"robot's reach {self.reach} of its torso")

  # -- model -----------------------------------------------------------------

  def _robot_mjcf(self) -> tuple[str, str, str]:
    """(defaults, the torso body, actuators) of the robot."""
    raise NotImplementedError

  def mjcf(self) -> str:
    cfg = self.config
    defaults, robot, actuators = self._robot_mjcf()
    full = cfg.wall_height_range[1]
    walls = ''.join(
        f'\n    <body name="wall{s}" mocap="true" pos="0 0 {-full:g}">'
        f'\n      <geom name="wall{s}" type="box" size="'
        f'{0.5 * cfg.wall_length:g} {_WALL_HALF_WIDTH:g} {0.5 * full:g}" '
        f'density="0" contype="0" conaffinity="2" condim="1" priority="1" '
        f'rgba=".7 .5 .3 1"/>\n    </body>' for s in range(_NUM_SLOTS))
    return f"""
<mujoco model="{self.model_name}">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="{cfg.sim_dt}"/>
  <size nuserdata="1"/>
  <default>{_indent(defaults, 4)}
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.1" contype="0"
          conaffinity="1" condim="3" rgba=".8 .9 .8 1"/>{walls}{_indent(robot, 4)}
  </worldbody>
  <actuator>{_indent(actuators, 4)}
  </actuator>
</mujoco>"""

  def _post_init(self) -> None:
    self._torso = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY,
                                    'torso')
    cfg = self.config
    self._wall_x = (cfg.first_wall
                    + cfg.wall_spacing * np.arange(cfg.num_walls))

  @property
  def wall_x(self) -> np.ndarray:
    """[num_walls] the walls' centres along x."""
    return self._wall_x

  @property
  def agent_obs_size(self) -> int:
    """The robot's own observation, what a skill sees (S_agent, ch. 2.3)."""
    return self.mj_model.nq - 1 + self.mj_model.nv + 3

  def eval_goals(self) -> np.ndarray:
    return np.zeros((1, 0), np.float32)

  # -- walls -----------------------------------------------------------------

  def walls_behind(self, x: jax.Array) -> jax.Array:
    """[] int32: how many wall centres are at or behind `x`."""
    return jp.sum(jp.asarray(self._wall_x) <= x).astype(jp.int32)

  def wall_height(self, task: BlockTask, k: jax.Array) -> jax.Array:
    """Wall k's height; 0 for k outside 0 .. num_walls - 1."""
    n = self.config.num_walls
    inside = (k >= 0) & (k < n)
    return jp.where(inside, task.wall_heights[jp.clip(k, 0, n - 1)], 0.0)

  def wall_features(self, task: BlockTask, k: jax.Array,
                    x: jax.Array) -> jax.Array:
    """[4] wall k's height, length, centre x and centre x minus `x`."""
    cfg = self.config
    centre = cfg.first_wall + cfg.wall_spacing * k
    return jp.stack([self.wall_height(task, k),
                     jp.full((), cfg.wall_length), centre, centre - x])

  def wall_mocap(self, task: BlockTask, passed: jax.Array) -> jax.Array:
    """[2, 3] the mocap walls' positions with `passed` walls behind the
    torso: slot k mod 2 holds wall k for k = passed - 1, passed."""
    cfg = self.config
    full = cfg.wall_height_range[1]
    # Slot s holds the one of walls passed - 1, passed that is s mod 2.
    slot = jp.arange(_NUM_SLOTS)
    k = passed - 1 + jp.mod(slot - (passed - 1), _NUM_SLOTS)
    height = jax.vmap(lambda k: self.wall_height(task, k))(k)
    # Top at the height; a wall of height 0 is buried half its box deeper.
    z = jp.where(height > 0, height - 0.5 * full, -full)
    x = cfg.first_wall + cfg.wall_spacing * k
    return jp.stack([x, jp.zeros_like(x), z], -1)

  # -- the env contract ----------------------------------------------------

  def walls_cleared(self, data: mjx.Data) -> jax.Array:
    """[] int32: the most walls the torso has had behind it this episode.

    Kept in the Data (`userdata[0]`), beside the state it follows from, so
    that restoring a state (Brax's auto-reset copies the first one back)
    restores the count with it."""
    return data.userdata[0].astype(jp.int32)

  def _place(self, data: mjx.Data, task: BlockTask) -> mjx.Data:
    passed = self.walls_behind(data.qpos[0])
    return data.replace(
        mocap_pos=self.wall_mocap(task, passed).astype(data.mocap_pos.dtype),
        userdata=data.userdata.at[0].set(passed))

  def _reset(self, rng: jax.Array, task: BlockTask | None) -> base.State:
    state = super()._reset(rng, task)
    zero = jp.zeros((), jp.float32)
    metrics = dict(state.metrics, walls=zero, x=state.data.qpos[0].astype(
        jp.float32))
    return state.replace(metrics=metrics)

  def _step(self, state: base.State, action: jax.Array) -> base.State:
    before = self.walls_cleared(state.data)
    state = super()._step(state, action)
    data, task = state.data, state.info['task']
    passed = self.walls_behind(data.qpos[0])
    cleared = jp.maximum(before, passed)
    reward = (cleared - before).astype(jp.float32)
    data = data.replace(
        mocap_pos=self.wall_mocap(task, passed).astype(data.mocap_pos.dtype),
        userdata=data.userdata.at[0].set(cleared))
    metrics = dict(state.metrics, walls=reward,
                   x=data.qpos[0].astype(jp.float32))
    return state.replace(pipeline_state=data,
                         obs=self._get_obs(data, state.info), reward=reward,
                         metrics=metrics)

  def proprioception(self, data: mjx.Data) -> jax.Array:
    """The robot's own observation (`agent_obs_size`)."""
    return jp.concatenate([data.qpos[1:], data.qvel,
                           data.subtree_com[self._torso]])

  def _get_obs(self, data: mjx.Data, info: dict) -> jax.Array:
    x = data.qpos[0]
    passed = self.walls_behind(x)
    task = info['task']
    walls = jp.concatenate([self.wall_features(task, passed, x),
                            self.wall_features(task, passed - 1, x)])
    agent = self.proprioception(data)
    return jp.concatenate([agent, walls.astype(agent.dtype)])

  def _failure(self, data: mjx.Data) -> jax.Array:
    if not self.config.terminate_unhealthy:
      return jp.zeros((), bool)
    return ~self.is_healthy(data)

  def is_healthy(self, data: mjx.Data) -> jax.Array:
    return jp.ones((), bool)

  # -- tasks -----------------------------------------------------------------

  def sample_wall_heights(self, key: jax.Array) -> jax.Array:
    """[num_walls] heights uniform over `wall_height_range` (all 0 without
    walls)."""
    low, high = self.config.wall_height_range
    if not self.config.walls:
      return jp.zeros((self.config.num_walls,))
    return jax.random.uniform(key, (self.config.num_walls,), minval=low,
                              maxval=high)

  def sample_task(self, key: jax.Array) -> BlockTask:
    wall_key, start_key = jax.random.split(key)
    qpos, qvel = self.sample_start(start_key)
    return BlockTask(goal=jp.zeros((0,)), qpos=qpos, qvel=qvel,
                     wall_heights=self.sample_wall_heights(wall_key))

  def make_tasks(self, key: jax.Array, goals: jax.Array) -> BlockTask:
    return jax.vmap(self.sample_task)(jax.random.split(key, goals.shape[0]))

  def make_start_tasks(self, qpos: jax.Array, qvel: jax.Array | None = None,
                       goal: jax.Array | None = None,
                       key: jax.Array | None = None) -> BlockTask:
    """Start-conditioned tasks [B, nq]; the walls are drawn from `key`
    (PRNGKey(0) if None), one draw per row."""
    task = super().make_start_tasks(qpos, qvel, goal)
    key = jax.random.PRNGKey(0) if key is None else key
    heights = jax.vmap(self.sample_wall_heights)(
        jax.random.split(key, qpos.shape[0]))
    return BlockTask(goal=task.goal, qpos=task.qpos, qvel=task.qvel,
                     wall_heights=heights)


class BlockHopper(BlockTaskEnv):
  """Gym's Hopper among walls (Fig. 2.8a)."""

  config_class = BlockHopperConfig
  model_name = 'block_hopper'
  # Bounds how far along x a collision sphere gets from the torso's origin:
  # the leg lying flat, 1.41 m (tests/test_block_tasks.py).
  reach = 1.5

  def _robot_mjcf(self):
    defaults = """
<joint armature="1" damping="1" limited="true"/>
<geom condim="1" friction="0.9 0.005 0.0001" solimp=".8 .8 .01"
      solref=".02 1" rgba=".8 .6 .4 1"/>
<motor ctrllimited="true" ctrlrange="-1 1"/>"""
    robot = f"""
<body name="torso" pos="0 0 1.25">
  <joint name="rootx" type="slide" axis="1 0 0" limited="false" armature="0" damping="0"/>
  <joint name="rootz" type="slide" axis="0 0 1" ref="1.25" limited="false" armature="0" damping="0"/>
  <joint name="rooty" type="hinge" axis="0 1 0" limited="false" armature="0" damping="0"/>{_indent(capsule('torso_geom', (0, 0, 0.2), (0, 0, -0.2), 0.05), 2)}
  <body name="thigh" pos="0 0 -0.2">
    <joint name="thigh_joint" axis="0 -1 0" range="-2.61799 0"/>{_indent(capsule('thigh_geom', (0, 0, 0), (0, 0, -0.45), 0.05), 4)}
    <body name="leg" pos="0 0 -0.45">
      <joint name="leg_joint" axis="0 -1 0" range="-2.61799 0"/>{_indent(capsule('leg_geom', (0, 0, 0), (0, 0, -0.5), 0.04), 6)}
      <body name="foot" pos="0 0 -0.5">
        <joint name="foot_joint" axis="0 -1 0" range="-0.785398 0.785398"/>{_indent(capsule('foot_geom', (-0.13, 0, 0), (0.26, 0, 0), 0.06, 'friction="2 0.005 0.0001"'), 8)}
      </body>
    </body>
  </body>
</body>"""
    actuators = ''.join(
        f'\n<motor joint="{j}" gear="200"/>'
        for j in ('thigh_joint', 'leg_joint', 'foot_joint'))
    return defaults, robot, actuators

  def sample_start(self, key: jax.Array):
    """Gym's: the reference pose and rest, U(+-noise) on both."""
    noise = self.config.reset_noise
    qpos_key, qvel_key = jax.random.split(key)
    qpos = self._init_qpos + jax.random.uniform(
        qpos_key, (self.mj_model.nq,), minval=-noise, maxval=noise)
    qvel = jax.random.uniform(qvel_key, (self.mj_model.nv,), minval=-noise,
                              maxval=noise)
    return qpos, qvel

  def proprioception(self, data: mjx.Data) -> jax.Array:
    # Gym's Hopper clips the velocities it observes to +-10.
    return jp.concatenate([data.qpos[1:], jp.clip(data.qvel, -10.0, 10.0),
                           data.subtree_com[self._torso]])

  def is_healthy(self, data: mjx.Data) -> jax.Array:
    """Gym's Hopper: |qpos[2:], qvel| < 100, torso z > 0.7, |pitch| < 0.2."""
    state = jp.concatenate([data.qpos[1:], data.qvel])
    cfg = self.config
    return (jp.all(jp.isfinite(state)) & jp.all(jp.abs(state[1:]) < 100.0)
            & (data.qpos[1] > cfg.healthy_z)
            & (jp.abs(data.qpos[2]) < cfg.healthy_angle))


# Gym's Half-Cheetah legs: (body, parent-relative pos, joint range,
# stiffness, damping, capsule pos, axis angle, half-length, gear).
_CHEETAH_LEG = {
    'b': (('bthigh', (-0.5, 0, 0), (-0.52, 1.05), 240, 6, (0.1, 0, -0.13),
           -3.8, 0.145, 120),
          ('bshin', (0.16, 0, -0.25), (-0.785, 0.785), 180, 4.5,
           (-0.14, 0, -0.07), -2.03, 0.15, 90),
          ('bfoot', (-0.28, 0, -0.14), (-0.4, 0.785), 120, 3,
           (0.03, 0, -0.097), -0.27, 0.094, 60)),
    'f': (('fthigh', (0.5, 0, 0), (-1.0, 0.7), 180, 4.5, (-0.07, 0, -0.12),
           0.52, 0.133, 120),
          ('fshin', (-0.14, 0, -0.24), (-1.2, 0.87), 120, 3,
           (0.065, 0, -0.09), -0.6, 0.106, 60),
          ('ffoot', (0.13, 0, -0.18), (-0.5, 0.5), 60, 1.5,
           (0.045, 0, -0.07), -0.6, 0.07, 30)),
}
_CHEETAH_R = 0.046
# (half-length) of the torso, head and leg capsules.
_CHEETAH_HALVES = (0.5, 0.15) + tuple(c[7] for leg in _CHEETAH_LEG.values()
                                      for c in leg)


def _cheetah_density() -> float:
  """The capsules' density that makes the Cheetah weigh Gym's 14 kg (its
  MJCF's `settotalmass`, which scales every body's mass alike)."""
  r = _CHEETAH_R
  volume = sum(math.pi * r * r * 2 * h + 4 / 3 * math.pi * r ** 3
               for h in _CHEETAH_HALVES)
  return 14.0 / volume


class BlockHalfCheetah(BlockTaskEnv):
  """Gym's Half-Cheetah among walls (Fig. 2.8b)."""

  config_class = BlockHalfCheetahConfig
  model_name = 'block_half_cheetah'
  # Bounds how far along x a collision sphere gets from the torso's origin
  # (1.22 m over random poses and pitches, tests/test_block_tasks.py).
  reach = 1.3

  def _robot_mjcf(self):
    defaults = f"""
<joint armature=".1" damping=".01" limited="true" solimplimit="0 .8 .03"
       solreflimit=".02 1" stiffness="8"/>
<geom condim="3" friction=".4 .1 .1" solimp="0.0 0.8 0.01" solref="0.02 1"
      density="{_cheetah_density():.10g}" rgba=".8 .6 .4 1"/>
<motor ctrllimited="true" ctrlrange="-1 1"/>"""
    legs, motors = '', ''
    for chain in _CHEETAH_LEG.values():
      inner = ''
      for (name, pos, rng, stiff, damp, cpos, angle, half,
           gear) in reversed(chain):
        inner = f"""
<body name="{name}" pos="{' '.join(f'{v:g}' for v in pos)}">
  <joint name="{name}" axis="0 1 0" range="{rng[0]:g} {rng[1]:g}" stiffness="{stiff:g}" damping="{damp:g}"/>{_indent(_axis_capsule(name, cpos, angle, half, _CHEETAH_R), 2)}{_indent(inner, 2)}
</body>"""
      legs += inner
      motors += ''.join(f'\n<motor joint="{c[0]}" gear="{c[-1]}"/>'
                        for c in chain)
    robot = f"""
<body name="torso" pos="0 0 0.7">
  <joint name="rootx" type="slide" axis="1 0 0" limited="false" armature="0" damping="0" stiffness="0"/>
  <joint name="rootz" type="slide" axis="0 0 1" limited="false" armature="0" damping="0" stiffness="0"/>
  <joint name="rooty" type="hinge" axis="0 1 0" limited="false" armature="0" damping="0" stiffness="0"/>{_indent(capsule('torso', (-0.5, 0, 0), (0.5, 0, 0), _CHEETAH_R), 2)}{_indent(_axis_capsule('head', (0.6, 0, 0.1), 0.87, 0.15, _CHEETAH_R), 2)}{_indent(legs, 2)}
</body>"""
    return defaults, robot, motors

  def sample_start(self, key: jax.Array):
    """Gym's: U(+-noise) on qpos, `qvel_noise` N(0, 1) on qvel."""
    noise = self.config.reset_noise
    qpos_key, qvel_key = jax.random.split(key)
    qpos = self._init_qpos + jax.random.uniform(
        qpos_key, (self.mj_model.nq,), minval=-noise, maxval=noise)
    qvel = self.config.qvel_noise * jax.random.normal(qvel_key,
                                                      (self.mj_model.nv,))
    return qpos, qvel
