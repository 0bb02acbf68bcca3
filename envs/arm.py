"""7-DoF arm tasks of the reverse curriculum: Ring on Peg and Key insertion.

Thesis 3.7 and A.4; rllab-curriculum's `arm3d_disc` and `arm3d_key` envs.
Coordinates are in the arm's shoulder frame, the world frame here: the
shoulder pan axis is the world z axis through the origin, x points forward,
y left, z up. Targets (docs/reference-facts.md, reverse curriculum):

  Ring on Peg: the ring's centre at the peg bottom (0, 0.3, -0.4).
  Key insertion: heel (0, 0.3, -0.7), top (0, 0.3, -0.4), side
    (-0.15, 0.3, -0.55); the keyhole centre is (0, 0.3, -0.55).

The ring scene uses these numbers as they are. The key scene (lock and the
three targets) is shifted by `scene_shift` = (0.4, 0, 0): with the lock at
the original numbers a downward-pointing gripper holds the 30 cm key's top
only ~0.3 m from the shoulder, and pulling the key out of the lock runs the
elbow into its limit. Both tasks succeed when d(f(s), g) <= 0.03 (L2 over
the 3 or 9 flattened site coordinates); indicator reward, horizon 500.

Arm (written here, PR2 proportions). Chain r_shoulder_pan (z), 0.1 m
forward to r_shoulder_lift (y) and r_upper_arm_roll (x), a 0.4 m upper arm to
r_elbow_flex (y) and r_forearm_roll (x), a 0.321 m forearm to r_wrist_flex
(y) and r_wrist_roll (x), then 0.18 m of gripper to the tool point. Each
co-located flex/roll pair shares a body (same kinematics as nested bodies;
see `arm_xml` for why). Flex joints have PR2's ranges (lift -0.52..1.40,
elbow -2.32..0, wrist -2.09..0); the pan joint turns +-2.3 (PR2's right arm
stops at +0.71, but the tasks sit on the arm's left) and the rolls +-3.9
(PR2's upper-arm roll range is -3.9..0.8, its other rolls are continuous).
Link masses 4 (pan housing + shoulder) / 2 / 1.6 / 0.8 kg from shoulder to
gripper, 0.1 kg for the ring or the key; gravity is off.

Torque control. Actions in [-1, 1]^7 are motors of ctrlrange +-1 and gear
G_j = (6, 6, 1.5, 2, 0.4, 0.4, 0.2) N m on joints of damping G_j / W_j and
armature (0.5, 0.5, 0.1, 0.1, 0.02, 0.02, 0.01) kg m^2: full torque drives
joint j at the steady speed W_j = (0.8, 0.8, 1.2, 0.8, 2.5, 2.5, 2.5) rad/s
(the wrist turns a key 90 deg in ~0.6 s) and the time constants (armature +
link inertia) / damping are 0.1-0.25 s over the workspace. Euler integrates
joint damping implicitly. Measured in free space: Brownian N(0, I) actions
(clipped) move the tool point ~3 cm in 50 steps (up to ~6), a held full
torque ~0.25 m, at most ~1.5 m/s.

Contacts. Only the tool (ring or key) collides, and only with the task
object (no arm link collides). Every candidate contact pairs a moving sphere
or capsule with a static box, capsule or plane: those MuJoCo C and MJX
compute with the same closed forms (once MJX's segment helpers lose their
1e-6 bias, envs/mjx_import.py; MJX's box-box and capsule-box use other
algorithms than C and disagree by 1e-4..1e-2; MJX collides cylinders with
few types). Contacts are frictionless (condim 1): gravity is off, the tasks
are quasi-static and friction would add 2 solver rows per contact. MuJoCo's
default solref (0.02 s = 2 timesteps, critically damped) and solimp;
Newton solver capped at `iterations` 8 and `ls_iterations` 8 (C converges
in 2-7). Timestep 0.01 s, one sub-step per control step. Pressing at full
torque penetrates up to ~4 mm; the thinnest lock wall is 2 cm. MJX holds 24
(ring) and 140 (key) contact slots, of which ~2-15 are active at a time.

Units. The MJCF is written in centimetres (`UNIT`); the API is in metres.

Ring on Peg. A square disc, 9 cm across and 1 cm thick with a 4 cm square
hole, made of 4 boxes (mass, looks) and 8 collision capsules of radius 5 mm
along the hole's and the disc's rims (a frame); it hangs on a handle 6 cm
below and 1 cm beyond the tool point, its plane the tool's xy plane. The
peg is a vertical capsule of radius 1.5 cm standing 15 cm tall on a table
plane at z = -0.406: 5 mm clearance to the hole's flat sides. At the goal the
ring rests 1 mm above the table, centred on the peg bottom.

Key insertion. A 30 cm key along the tool axis from its top (the tool
point) to its heel (the tip), with a one-sided bit (3.7 x 2.8 x 1 cm) at
the heel and a non-colliding side arm 15 cm long at mid-length pointing the
bit's way. It collides through 14 spheres (r 6 mm) along the shaft and 6
(r 5 mm) in the bit. The lock is a 12 x 12 x 14.2 cm block of 7 boxes whose
keyway, seen from above with u = x and v = y about the key axis, is

  plate 1 (3 cm):   slot from the axis towards -u  -> insert bit along -u
  chamber 1 (3.6):  quadrant -u..+v, blocked at -v  -> turn 90 deg clockwise
  plate 2 (2 cm):   slot from the axis towards +v  -> push forward
  chamber 2 (3.6):  quadrant again, closed below   -> turn 90 deg back

with 3 mm clearance around the shaft and the bit. At the goal the bit
points -u in chamber 2, 2 mm above its floor, held in by plate 2.

Observation: qpos (7), qvel (7), the task's site positions (3 or 9), the
goal (same size) and site - goal: 23-D for the ring, 41-D for the key.

Starts (A.4). The default task starts at `goal_state_qpos()` at rest (found
by `solve_goal_qpos`, hard-coded). rho_0 is approximated by a Brownian data
set grown from the goal state (`train/tables/make_start_set.py`, stored in
envs/data/), read by `rho0_starts`.
"""

from __future__ import annotations

import dataclasses
import functools
import os

import jax
import jax.numpy as jp
import mujoco
import numpy as np
from mujoco import mjx

from envs import base, tuning

JOINTS = ('r_shoulder_pan_joint', 'r_shoulder_lift_joint',
          'r_upper_arm_roll_joint', 'r_elbow_flex_joint',
          'r_forearm_roll_joint', 'r_wrist_flex_joint', 'r_wrist_roll_joint')
SHOULDER_OFFSET, UPPER_ARM, FOREARM, GRIPPER = 0.1, 0.4, 0.321, 0.18  # m
RANGES = ((-2.3, 2.3), (-0.5236, 1.3963), (-3.9, 3.9), (-2.3213, 0.0),
          (-3.9, 3.9), (-2.0944, 0.0), (-3.9, 3.9))
# Per joint, in metre units: gear (N m), steady speed at full torque (rad/s),
# armature (kg m^2). Damping is gear / speed (N m s).
GEAR = (6.0, 6.0, 1.5, 2.0, 0.4, 0.4, 0.2)
SPEED = (0.8, 0.8, 1.2, 0.8, 2.5, 2.5, 2.5)
ARMATURE = (0.5, 0.5, 0.1, 0.1, 0.02, 0.02, 0.01)
SOLIMP = (0.9, 0.95, 0.001)  # MuJoCo's default; width in m

# The model's length unit is the centimetre: UNIT model units per metre.
# Joint angles, masses and times are unchanged; lengths, and so positions
# and sizes, are x100; inertias, torques, gears, armature and damping x1e4.
# The dynamics in joint space are those of the metre model. Why: MJX's
# closest-point helpers regularise with an absolute 1e-6 added to a squared
# segment length (mjx/_src/math.py `closest_segment_point`), which in metres
# moves a contact on a 5 cm capsule or box edge by ~1e-5 m; in centimetres
# the same 1e-6 is 1e4 times smaller next to the geometry, and MJX agrees
# with MuJoCo C. The env's API (goals, sites, starts) is in metres.
UNIT = 100.0

DATA_DIR = os.path.join(os.path.dirname(__file__), 'data')

# Task geometry (shoulder frame, m).
PEG_BOTTOM = (0.0, 0.3, -0.4)
KEY_TARGETS = ((0.0, 0.3, -0.7), (0.0, 0.3, -0.4), (-0.15, 0.3, -0.55))
KEYHOLE_CENTER = (0.0, 0.3, -0.55)


@dataclasses.dataclass(frozen=True)
class ArmConfig(base.EnvConfig):
  """Arm task settings.

  Attributes:
    goal_eps: success radius on the flattened site coordinates (m).
    start_radius: rho_0's region, and where Brownian rollouts are cut: the
      tracked point (ring centre, key heel) within this of the target (m).
    scene_shift: the task object and its targets move by this (m) from the
      original's shoulder-frame numbers.
    iterations, ls_iterations: Newton solver caps.
  """

  ctrl_dt: float = 0.01
  sim_dt: float = 0.01
  episode_length: int = 500
  goal_eps: float = 0.03
  start_radius: float = 0.4
  scene_shift: tuple[float, float, float] = (0.0, 0.0, 0.0)
  iterations: int = 8
  ls_iterations: int = 8


@dataclasses.dataclass(frozen=True)
class RingOnPegConfig(ArmConfig):
  """Attributes: peg_radius (m); clearance from peg to the hole's sides (m)."""

  peg_radius: float = 0.015
  clearance: float = 0.005


@dataclasses.dataclass(frozen=True)
class KeyInsertionConfig(ArmConfig):
  """Attributes: clearance around the key's shaft and bit in the keyway (m).

  The lock sits 0.4 m further forward than the original's numbers: there a
  gripper pointing down would hold the 30 cm key's top so close to the
  shoulder that pulling the key out of the lock runs the elbow into its limit.
  """

  clearance: float = 0.003
  scene_shift: tuple[float, float, float] = (0.4, 0.0, 0.0)


def _u(*lengths) -> str:
  """Lengths in metres as MJCF numbers in model units (cm)."""
  return ' '.join(f'{float(x) * UNIT:.8g}' for x in lengths)


def _fromto(a, b) -> str:
  return f'fromto="{_u(*a, *b)}"'


def arm_xml(tool: str) -> str:
  """The arm's body tree with `tool` (MJCF geoms/sites) at the tool point.

  The tool frame sits at the gripper's tip with x along the gripper. Each
  flex joint shares its body with the roll joint after it (PR2's pairs are
  co-located), so the tree is 4 bodies deep: MJX's kinematics, traced with
  the model as a jit argument, costs exponentially more per level of depth
  on CPU (measured: 6 levels 21 ms, 7 149 ms, 8 3.1 s per call).
  """
  vis = 'contype="0" conaffinity="0" group="1"'

  def joint(k, axis):
    return (f'<joint name="{JOINTS[k]}" class="{JOINTS[k][:-6]}" '
            f'axis="{axis}"/>')

  return f"""
    <body name="r_shoulder_pan_link">
      {joint(0, '0 0 1')}
      <geom type="capsule" {_fromto((0, 0, -0.1), (0, 0, 0.1))}
            size="{_u(0.08)}" mass="3" {vis}/>
      <body name="r_upper_arm_link" pos="{_u(SHOULDER_OFFSET, 0, 0)}">
        {joint(1, '0 1 0')}
        {joint(2, '1 0 0')}
        <geom type="sphere" size="{_u(0.07)}" mass="1" {vis}/>
        <geom type="capsule" {_fromto((0.07, 0, 0), (UPPER_ARM - 0.05, 0, 0))}
              size="{_u(0.055)}" mass="2" {vis}/>
        <body name="r_forearm_link" pos="{_u(UPPER_ARM, 0, 0)}">
          {joint(3, '0 1 0')}
          {joint(4, '1 0 0')}
          <geom type="sphere" size="{_u(0.05)}" mass="0.5" {vis}/>
          <geom type="capsule" {_fromto((0.05, 0, 0), (FOREARM - 0.04, 0, 0))}
                size="{_u(0.045)}" mass="1.1" {vis}/>
          <body name="r_gripper_link" pos="{_u(FOREARM, 0, 0)}">
            {joint(5, '0 1 0')}
            {joint(6, '1 0 0')}
            <geom type="sphere" size="{_u(0.035)}" mass="0.3" {vis}/>
            <geom type="capsule" {_fromto((0.03, 0, 0), (0.1, 0, 0))}
                  size="{_u(0.035)}" mass="0.4" {vis}/>
            <geom type="box" pos="{_u(0.14, 0.015, 0)}"
                  size="{_u(0.04, 0.006, 0.012)}" mass="0.05" {vis}/>
            <geom type="box" pos="{_u(0.14, -0.015, 0)}"
                  size="{_u(0.04, 0.006, 0.012)}" mass="0.05" {vis}/>
            <site name="tool" pos="{_u(GRIPPER, 0, 0)}" size="{_u(0.005)}"/>
            <frame pos="{_u(GRIPPER, 0, 0)}">
{tool}
            </frame>
          </body>
        </body>
      </body>
    </body>"""


def _actuators() -> str:
  return '\n'.join(
      f'    <motor name="{j[:-6]}" joint="{j}" gear="{g * UNIT ** 2:g}" '
      f'ctrllimited="true" ctrlrange="-1 1"/>' for j, g in zip(JOINTS, GEAR))


def _joint_defaults() -> str:
  k = UNIT ** 2
  return '\n'.join(
      f'    <default class="{j[:-6]}"><joint range="{lo:g} {hi:g}" '
      f'damping="{g / w * k:g}" armature="{a * k:g}"/></default>'
      for j, (lo, hi), g, w, a in zip(JOINTS, RANGES, GEAR, SPEED, ARMATURE))


def _box(name: str, low, high, attrs: str) -> str:
  low, high = np.asarray(low, float), np.asarray(high, float)
  return (f'<geom name="{name}" type="box" pos="{_u(*(low + high) / 2)}" '
          f'size="{_u(*(high - low) / 2)}" {attrs}/>')


class ArmTask(base.MjxTaskEnv):
  """What both arm tasks share: model assembly, obs, goal, starts."""

  config_class = ArmConfig
  site_names: tuple[str, ...] = ()
  tracked_site: str = ''      # brownian_ok / start_plot_xy follow this site
  start_set_name: str = ''
  # A joint configuration in the goal set, found by `solve_goal_qpos`.
  goal_qpos: tuple[float, ...] = ()

  @property
  def site_ids(self) -> np.ndarray:
    """Model ids of the task's sites (`site_names`)."""
    return self._sites

  def shifted(self, point) -> np.ndarray:
    """A point of the original scene, moved by `scene_shift`."""
    return np.asarray(point, float) + np.asarray(self.config.scene_shift)

  @property
  def start_center(self) -> np.ndarray:
    """[3] the centre of rho_0's ball."""
    raise NotImplementedError

  @property
  def goal_size(self) -> int:
    return 3 * len(self.site_names)

  @property
  def goal_eps(self) -> float:
    return self.config.goal_eps

  # -- model ------------------------------------------------------------

  def _tool_xml(self) -> str:
    raise NotImplementedError

  def _scene_xml(self) -> str:
    raise NotImplementedError

  def mjcf(self) -> str:
    cfg = self.config
    arm = arm_xml(self._tool_xml())
    return f"""
<mujoco model="{type(self).__name__}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{cfg.sim_dt}" gravity="0 0 0" integrator="Euler"
          solver="Newton" iterations="{cfg.iterations}"
          ls_iterations="{cfg.ls_iterations}"/>
  <default>
    <joint limited="true"/>
    <geom condim="1" contype="0" conaffinity="0"
          solimp="{SOLIMP[0]} {SOLIMP[1]} {_u(SOLIMP[2])}"/>
{_joint_defaults()}
  </default>
  <worldbody>
{self._scene_xml()}
{arm}
  </worldbody>
  <actuator>
{_actuators()}
  </actuator>
  <keyframe><key name="goal" qpos="{' '.join(map(repr, self.goal_qpos))}"/>
  </keyframe>
</mujoco>"""

  def _post_init(self) -> None:
    self._sites = np.array([
        mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_SITE, s)
        for s in self.site_names])
    self._tracked = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_SITE,
                                      self.tracked_site)
    self._init_qpos = jp.asarray(self.mj_model.key_qpos[0])

  # -- obs ----------------------------------------------------------------

  def _get_obs(self, data: mjx.Data, info: dict) -> jax.Array:
    """qpos, qvel, site positions, goal, sites - goal."""
    sites = self.achieved_goal(data)
    goal = info['task'].goal
    return jp.concatenate([data.qpos, data.qvel, sites, goal, sites - goal])

  def obs_with_goal(self, obs: jax.Array, goal: jax.Array) -> jax.Array:
    size = self.goal_size
    sites = obs[..., -3 * size:-2 * size]
    return jp.concatenate([obs[..., :-2 * size], goal, sites - goal], -1)

  # -- goal ---------------------------------------------------------------

  def achieved_goal(self, data: mjx.Data) -> jax.Array:
    """The task's site positions (m), flattened."""
    return data.site_xpos[self._sites].ravel() / UNIT

  def goal_point(self) -> np.ndarray:
    """The fixed goal (numpy, m): the target site positions, flattened."""
    raise NotImplementedError

  def default_goal(self) -> jax.Array:
    return jp.asarray(self.goal_point(), jp.float32)

  def goal_bounds(self):
    goal = self.goal_point()
    return goal - self.config.start_radius, goal + self.config.start_radius

  def is_feasible_goal(self, goals: jax.Array) -> jax.Array:
    """The one goal of this start-conditioned task: within eps of it."""
    return self.goal_distance(goals, self.default_goal()) <= self.goal_eps

  def sample_goals(self, key: jax.Array, num: int) -> jax.Array:
    del key
    return jp.broadcast_to(self.default_goal(), (num, self.goal_size))

  def eval_goals(self) -> np.ndarray:
    return self.goal_point()[None].astype(np.float32)

  # -- starts -------------------------------------------------------------

  def goal_state_qpos(self) -> jax.Array:
    """s_g: [7] a joint configuration in the goal set (at rest)."""
    return jp.asarray(self.goal_qpos, jp.float32)

  def sample_start(self, key: jax.Array) -> tuple[jax.Array, jax.Array]:
    del key
    return self.goal_state_qpos(), jp.zeros(self.mj_model.nv)

  def sample_task(self, key: jax.Array) -> base.Task:
    """The fixed goal from s_g at rest."""
    qpos, qvel = self.sample_start(key)
    return base.Task(goal=self.default_goal(), qpos=qpos, qvel=qvel)

  def tracked_point(self, data: mjx.Data) -> jax.Array:
    """[3] the ring centre or the key heel (m)."""
    return data.site_xpos[self._tracked] / UNIT

  def brownian_ok(self, data: mjx.Data) -> jax.Array:
    """Whether the state lies in rho_0's region (tracked point near target)."""
    offset = self.tracked_point(data) - jp.asarray(self.start_center)
    return jp.sum(jp.square(offset)) <= self.config.start_radius ** 2

  def tracked_points(self, qpos: jax.Array) -> jax.Array:
    """[B, 3] the tracked point (m) of each qpos [B, 7], by kinematics."""
    return self._tracked_points(jp.asarray(qpos, jp.float32))

  @functools.cached_property
  def _tracked_points(self):
    # Jitted: plots and start-set checks call it eagerly, op by op otherwise.
    def point(q):
      data = mjx.make_data(self.mjx_model).replace(qpos=q)
      return self.tracked_point(mjx.kinematics(self.mjx_model, data))

    return jax.jit(jax.vmap(point))

  def start_plot_xy(self, qpos: jax.Array) -> jax.Array:
    """[B, 2] x and z of the tracked point (a side view) per start [B, 7]."""
    return self.tracked_points(qpos)[:, jp.array([0, 2])]

  def engaged(self, qpos: jax.Array) -> jax.Array:
    """[B] whether the tool is in the task object (ring on peg, key in lock)."""
    raise NotImplementedError

  def contact_depth(self, qpos: np.ndarray) -> np.ndarray:
    """[K] the deepest contact's distance (m, < 0 inside; inf if none).

    MuJoCo C collision of each qpos [K, 7]; offline checks only.
    """
    m = self.mj_model
    d = mujoco.MjData(m)
    out = np.full(len(qpos), np.inf)
    for i, q in enumerate(np.asarray(qpos, float)):
      d.qpos[:] = q
      mujoco.mj_kinematics(m, d)
      mujoco.mj_collision(m, d)
      if d.ncon:
        out[i] = d.contact.dist[:d.ncon].min() / UNIT
    return out

  def rho0_starts(self, num: int | None = None) -> np.ndarray:
    """[K, 7] the stored rho_0 proxy set (A.4), in random order."""
    starts = load_start_set(self.start_set_name)
    return starts if num is None else starts[:num]


class RingOnPeg(ArmTask):
  """Place the ring on the peg: its centre within 3 cm of the peg bottom."""

  config_class = RingOnPegConfig
  site_names = ('ring_center',)
  tracked_site = 'ring_center'
  start_set_name = 'arm_ring_peg'
  goal_qpos = (0.542265, 0.49673, -2.64315, -1.408064, 0.215862, -1.099958,
               -2.798288)

  RING_HALF, RING_THICK = 0.045, 0.005  # m (half sizes; hole: hole_half)
  HANDLE = (0.01, 0.06)  # ring edge beyond / below the tool point (m)
  TABLE_GAP = 0.001       # ring above the table at the goal (m)
  PEG_HEIGHT = 0.15

  @property
  def hole_half(self) -> float:
    return self.config.peg_radius + self.config.clearance

  @property
  def peg_bottom(self) -> np.ndarray:
    return self.shifted(PEG_BOTTOM)

  @property
  def table_z(self) -> float:
    return self.peg_bottom[2] - self.RING_THICK - self.TABLE_GAP

  @property
  def start_center(self) -> np.ndarray:
    return self.peg_bottom

  def _tool_xml(self) -> str:
    r, h, t = self.RING_HALF, self.hole_half, self.RING_THICK
    ahead, below = self.HANDLE
    vis = 'contype="0" conaffinity="0" group="1" mass="0.025"'
    w = (r - h) / 2  # half-width of a side box
    boxes = [f'<geom type="box" pos="{_u(0, s * (h + w), 0)}" '
             f'size="{_u(r, w, t)}" {vis}/>' for s in (-1, 1)]
    boxes += [f'<geom type="box" pos="{_u(s * (h + w), 0, 0)}" '
              f'size="{_u(w, h, t)}" {vis}/>' for s in (-1, 1)]
    col = 'contype="1" conaffinity="0" group="3" mass="0"'
    rims = []
    for name, d in (('in', h + t), ('out', r - t)):
      for k, s in enumerate((-1, 1)):
        rims.append(f'<geom name="rim_{name}_x{k}" type="capsule" '
                    f'{_fromto((s * d, -d, 0), (s * d, d, 0))} '
                    f'size="{_u(t)}" {col}/>')
        rims.append(f'<geom name="rim_{name}_y{k}" type="capsule" '
                    f'{_fromto((-d, s * d, 0), (d, s * d, 0))} '
                    f'size="{_u(t)}" {col}/>')
    handle = (f'<geom type="box" pos="{_u(ahead / 2, 0, -below / 2)}" '
              f'size="{_u(ahead / 2 + 0.003, 0.006, below / 2)}" '
              'contype="0" conaffinity="0" group="1" mass="0.01"/>')
    body = '\n                '.join(boxes + rims)
    return f"""
              {handle}
              <frame pos="{_u(ahead + r, 0, -below)}">
                {body}
                <site name="ring_center" size="{_u(0.006)}"/>
              </frame>"""

  def _scene_xml(self) -> str:
    radius = self.config.peg_radius
    x, y, _ = self.peg_bottom
    top = self.table_z + self.PEG_HEIGHT - radius
    static = 'contype="0" conaffinity="1" group="0"'
    return f"""
    <geom name="table" type="plane" pos="{_u(x, y, self.table_z)}"
          size="{_u(0.6, 0.6, 0.05)}" rgba=".8 .8 .75 1" {static}/>
    <geom name="peg" type="capsule"
          {_fromto((x, y, self.table_z - radius), (x, y, top))}
          size="{_u(radius)}" rgba=".3 .3 .8 1" {static}/>"""

  def goal_point(self) -> np.ndarray:
    return self.peg_bottom

  def engaged(self, qpos: jax.Array) -> jax.Array:
    """[B] the peg through the hole: ring centre within the hole's half-side
    of the peg axis (a square around it) and below the peg's top."""
    points = self.tracked_points(qpos)
    bottom = jp.asarray(self.peg_bottom)
    lateral = jp.max(jp.abs(points[:, :2] - bottom[:2]), axis=1)
    return (lateral < self.hole_half) & (points[:, 2] < self.table_z
                                         + self.PEG_HEIGHT)


class KeyInsertion(ArmTask):
  """Insert the key and turn it: heel, top and side within 3 cm (L2 over 9)."""

  config_class = KeyInsertionConfig
  site_names = ('key_heel', 'key_top', 'key_side')
  tracked_site = 'key_heel'
  start_set_name = 'arm_key'
  goal_qpos = (0.06228577, 0.1804754, -2.09677093, -1.72018548, -1.85768652,
               -1.09090177, -2.81056015)

  def mjx_tuning(self) -> tuning.MjxTuning:
    """At most 32 of the 140 candidate contact rows (20 key spheres against
    7 lock boxes).

    MuJoCo C rollouts of 100 Brownian steps from 200 stored rho_0 starts
    touch at most 13 at once (1-5 usually); pressing the key into a corner
    adds a few, and 32 leaves twice the most seen. The Newton caps (8 and 8)
    and implicit damping stay: the arm's damping sets its time constants.
    """
    return tuning.MjxTuning(max_contact_points=32)

  KEY_LENGTH = 0.30
  SHAFT_R, BIT_R = 0.006, 0.005
  SHAFT_SPHERES, SHAFT_STEP = 14, 0.012  # up from the heel
  BIT_REACH = (0.012, 0.022, 0.032)  # bit sphere centres from the axis
  BIT_ROWS = (0.005, 0.023)          # bit sphere centres above the heel
  FLOOR_GAP = 0.002                  # heel above chamber 2's floor at goal
  PLATE1, CHAMBER1, PLATE2, CHAMBER2 = 0.03, 0.036, 0.02, 0.036
  LOCK_HALF, FLOOR = 0.06, 0.02

  @property
  def key_targets(self) -> np.ndarray:
    """[3, 3] heel, top and side targets (m)."""
    return self.shifted(KEY_TARGETS)

  @property
  def start_center(self) -> np.ndarray:
    return self.shifted(KEYHOLE_CENTER)

  def _tool_xml(self) -> str:
    length, rs, rb = self.KEY_LENGTH, self.SHAFT_R, self.BIT_R
    half = length / 2
    vis = 'contype="0" conaffinity="0" group="1"'
    col = 'contype="1" conaffinity="0" group="3" mass="0"'
    reach = self.BIT_REACH[-1] + rb
    height = self.BIT_ROWS[-1] - self.BIT_ROWS[0] + 2 * rb
    geoms = [
        f'<geom type="capsule" {_fromto((0, 0, 0), (length - rs, 0, 0))} '
        f'size="{_u(rs)}" mass="0.08" {vis}/>',
        f'<geom type="capsule" {_fromto((half, 0, 0), (half, half - 0.004, 0))}'
        f' size="{_u(0.004)}" mass="0.02" {vis}/>',
        f'<geom type="box" pos="{_u(length - height / 2, reach / 2, 0)}" '
        f'size="{_u(height / 2, reach / 2, rb)}" mass="0.01" {vis}/>']
    for k in range(self.SHAFT_SPHERES):
      geoms.append(f'<geom name="shaft{k}" type="sphere" '
                   f'pos="{_u(length - rs - self.SHAFT_STEP * k, 0, 0)}" '
                   f'size="{_u(rs)}" {col}/>')
    for i, up in enumerate(self.BIT_ROWS):
      for j, out in enumerate(self.BIT_REACH):
        geoms.append(f'<geom name="bit{i}{j}" type="sphere" '
                     f'pos="{_u(length - up, out, 0)}" size="{_u(rb)}" '
                     f'{col}/>')
    geoms += [
        f'<site name="key_heel" pos="{_u(length, 0, 0)}" size="{_u(0.006)}"/>',
        f'<site name="key_top" pos="0 0 0" size="{_u(0.006)}"/>',
        f'<site name="key_side" pos="{_u(half, half, 0)}" '
        f'size="{_u(0.006)}"/>']
    return '\n'.join('              ' + g for g in geoms)

  def lock_boxes(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, low, high) of the lock's boxes in the shoulder frame (m)."""
    c = self.config.clearance
    a = self.SHAFT_R + c                          # slot half-width
    b = self.BIT_REACH[-1] + self.BIT_R + c       # bit reach + clearance
    big = self.LOCK_HALF
    floor_z = self.key_targets[0, 2] - self.FLOOR_GAP  # chamber 2's floor
    z2 = floor_z + self.CHAMBER2                  # plate 2 bottom
    z1 = z2 + self.PLATE2                         # chamber 1 bottom
    top_z1 = z1 + self.CHAMBER1                   # plate 1 bottom
    top = top_z1 + self.PLATE1                    # lock top face
    cells = [  # (name, u range, v range, z range), u = x, v = y - axis y
        ('wall_left', (-big, -b), (-big, big), (floor_z, top)),
        ('wall_right', (a, big), (-big, big), (floor_z, top)),
        ('wall_front', (-b, a), (-big, -a), (floor_z, top)),
        ('wall_back', (-b, a), (b, big), (floor_z, top)),
        ('plate1', (-b, a), (a, b), (top_z1, top)),
        ('plate2', (-b, -a), (-a, b), (z2, z1)),
        ('floor', (-big, big), (-big, big), (floor_z - self.FLOOR, floor_z)),
    ]
    x0, y0, _ = self.key_targets[0]
    return [(name, np.array([x0 + u[0], y0 + v[0], z[0]]),
             np.array([x0 + u[1], y0 + v[1], z[1]]))
            for name, u, v, z in cells]

  def _scene_xml(self) -> str:
    static = 'contype="0" conaffinity="1" group="0" rgba=".7 .6 .3 1"'
    return '\n'.join('    ' + _box(f'lock_{n}', lo, hi, static)
                      for n, lo, hi in self.lock_boxes())

  def goal_point(self) -> np.ndarray:
    return np.ravel(self.key_targets)

  def engaged(self, qpos: jax.Array) -> jax.Array:
    """[B] the key in the keyhole: its heel below the lock's top face, within
    the lock's footprint."""
    boxes = {n: (lo, hi) for n, lo, hi in self.lock_boxes()}
    top = boxes['wall_left'][1][2]
    points = self.tracked_points(qpos)
    axis = jp.asarray(self.key_targets[0, :2])
    lateral = jp.max(jp.abs(points[:, :2] - axis), axis=1)
    return (points[:, 2] < top) & (lateral < self.LOCK_HALF)


# -- the goal state ----------------------------------------------------------


def key_pose_targets(axis_xy, heel_z: float, side_dir) -> np.ndarray:
  """[9] heel, top, side of a vertical key with its heel at height heel_z."""
  heel = np.array([axis_xy[0], axis_xy[1], heel_z])
  top = heel + [0.0, 0.0, KeyInsertion.KEY_LENGTH]
  side = heel + [0.0, 0.0, KeyInsertion.KEY_LENGTH / 2]
  side = side + KeyInsertion.KEY_LENGTH / 2 * np.asarray(side_dir, float)
  return np.concatenate([heel, top, side])


def insertion_path(env: ArmTask, steps: int = 12) -> np.ndarray:
  """[P, goal_size] tool targets from the goal state back out of the task.

  Ring: lifted 25 cm up the peg. Key: turned 90 deg clockwise back, pulled
  up into chamber 1, turned back to the insertion orientation, pulled out 20
  cm (the insertion, reversed).
  """
  goal = np.asarray(env.default_goal(), float)
  if isinstance(env, RingOnPeg):
    return goal + np.linspace(0, 0.25, steps)[:, None] * [0.0, 0.0, 1.0]
  axis, floor = env.key_targets[0, :2], env.key_targets[0, 2]
  chamber1 = floor + env.CHAMBER2 + env.PLATE2 + 0.004  # bit in chamber 1
  out = []
  for t in np.linspace(0, 1, steps):  # goal -> bit along +y (CW back)
    a = t * np.pi / 2
    out.append(key_pose_targets(axis, floor, (-np.cos(a), np.sin(a), 0)))
  for z in np.linspace(floor, chamber1, steps):
    out.append(key_pose_targets(axis, z, (0, 1, 0)))
  for t in np.linspace(1, 0, steps):
    a = t * np.pi / 2
    out.append(key_pose_targets(axis, chamber1, (-np.cos(a), np.sin(a), 0)))
  for z in np.linspace(chamber1, floor + 0.2, steps):
    out.append(key_pose_targets(axis, z, (-1, 0, 0)))
  return np.stack(out)


def solve_goal_qpos(env: ArmTask, seed: int = 0, restarts: int = 64):
  """Finds a joint configuration in the goal set by inverse kinematics.

  Least squares on MuJoCo C forward kinematics: the ring centre on the peg
  bottom with the ring flat, or the three key sites on theirs. Each solution
  of a random restart is continued along `insertion_path` (each waypoint's
  IK warm-started from the last); the goal kept is the one whose path stays
  farthest, in its worst joint and waypoint, from the joint limits. Offline
  use; the result is hard-coded as `goal_qpos`.

  Returns:
    (qpos [7], margin): margin is that worst distance to a limit (rad).
  """
  import scipy.optimize  # pylint: disable=g-import-not-at-top
  m = env.mj_model
  d = mujoco.MjData(m)
  ring = isinstance(env, RingOnPeg)
  ring_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, 'ring_center')
  sites = env.site_ids

  def solve(q0, targets):
    def residual(q):
      d.qpos[:] = q
      mujoco.mj_kinematics(m, d)
      res = d.site_xpos[sites].ravel() / UNIT - targets
      if ring:  # ring plane horizontal: its normal's x, y vanish
        normal = d.site_xmat[ring_site].reshape(3, 3)[:2, 2]
        res = np.concatenate([res, 0.3 * normal])
      return res
    sol = scipy.optimize.least_squares(residual, q0, bounds=(low, high),
                                       xtol=1e-12, ftol=1e-12, gtol=1e-12)
    return sol.x, np.abs(sol.fun).max()

  low, high = m.jnt_range.T
  path = insertion_path(env)
  rng = np.random.default_rng(seed)
  best, best_margin = None, -np.inf
  for _ in range(restarts):
    q, err = solve(rng.uniform(low + 0.1, high - 0.1), path[0])
    if err > 1e-7:
      continue
    goal_q, margin = q, np.min(np.minimum(q - low, high - q))
    for targets in path[1:]:
      q, err = solve(q, targets)
      margin = min(margin, np.min(np.minimum(q - low, high - q)))
      if err > 1e-5:
        margin = -np.inf
        break
    if margin > best_margin:
      best, best_margin = goal_q, margin
  return best, best_margin


# -- rho_0 data sets -----------------------------------------------------------


@functools.cache
def _load(path: str) -> np.ndarray:
  with np.load(path) as f:
    return np.asarray(f['qpos'], np.float32)


def start_set_path(name: str) -> str:
  return os.path.join(DATA_DIR, f'{name}_starts.npz')


def load_start_set(name: str) -> np.ndarray:
  """[K, 7] float32 start qpos of the stored rho_0 proxy set of task `name`.

  Written by `python -m train.tables.make_start_set NAME`; rows are in random
  order, so any prefix is a uniform subsample.
  """
  path = start_set_path(name)
  if not os.path.exists(path):
    raise FileNotFoundError(
        f'no rho_0 start set for {name!r} at {path}; make it with '
        f'`python -m train.tables.make_start_set {name} --out {path}`')
  return _load(path).copy()
