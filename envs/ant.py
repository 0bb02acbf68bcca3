"""Ant quadruped reaching CoM goals, free or in a maze (thesis 3.5, 3.7, A.3).

Model (written here, rllab-Ant proportions): a torso sphere (r 0.25) on a free
joint, four legs at 45 + 90k degrees, each a fixed stub (0.28, no collisions)
to a hip hinge about z (+-30 deg), a thigh capsule (0.28) and a knee hinge that
bends the shin capsule (0.57) down (30..70 deg); capsules r 0.08, density 5,
joint armature 1 and damping 1, 8 motors of +-150 N m. qpos 15, qvel 14. The
rest pose has knees at 1 rad, feet on the floor, torso at z 0.56.

Integration. rllab's ant.xml uses RK4 at 0.02 s. MJX supports RK4, but each
RK4 step runs collision and the constraint solver four times. We use Euler
(semi-implicit, joint damping implicit) at sim_dt 0.01 with 2 sub-steps per
0.02 s control step: half the solver work, the same control rate, and the
contact time constant 0.02 s stays at MuJoCo's 2 * timestep safety limit
instead of being softened to 0.04 s. The MJCF caps the Newton solver at 20
iterations and 20 line-search steps; `ant_tuning` (on by default) lowers
them to 4 and 6, turns eulerdamp off and takes the thighs out of
collision: under `vmap` the solver's loops run as long as the slowest env.

Contacts. Ant geoms never collide with each other. The floor (condim 3) meets
the torso, the thigh capsules (untuned model only) and a foot sphere at each
shin's tip; the walls
(frictionless condim 1, 2 s tall) meet the torso and spheres at the knees and
feet; the shin capsules themselves collide with nothing. Why: MuJoCo C and
MJX orient a capsule-on-plane contact's friction pyramid differently once the
capsule is steeper than 60 deg (a bent shin often is), and capsule-box edge
contacts differ too (C emits duplicates), so either would break agreement
with C; sphere contacts agree. The foot sphere is the shin's end cap, which is
the shin's lowest point while the torso tilts less than the knee's 30 deg
minimum bend. A leg never crosses a flat wall face (the wall spheres at both
ends of a segment would have to), but a convex wall corner can poke up to
~0.2 m into the gap between two of them. MJX checks every geom pair;
`max_contact_points` keeps the 24 (tuned: 18) deepest contacts per condim
group, which drops no touching contact (9 wall spheres touch at most 2
boxes each; the floor group has only 13, tuned 5).

Observation (41-D state per thesis A.3, then the goal terms): qpos (15),
qvel (14), torso rotation matrix (9), CoM xyz (3), goal (2), CoM-to-goal
vector (2), distance (1): 46 in all. The CoM is `data.subtree_com` of the
torso, i.e. the whole ant's centre of mass (rllab's `get_body_com`); the goal
is its xy. Episodes fail when the torso height leaves [0.3, 1.0].
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jp
import mujoco
import numpy as np
from mujoco import mjx

from envs import base, maze as maze_lib, tuning, xy_goals

_TORSO_R = 0.25
_LIMB_R = 0.08
_STUB, _THIGH, _SHIN = 0.2 * np.sqrt(2), 0.2 * np.sqrt(2), 0.4 * np.sqrt(2)
_KNEE_REST = 1.0
_REST_Z = _SHIN * np.sin(_KNEE_REST) + _LIMB_R + 0.004
# Half-extent of the rest pose's footprint along x and y (feet + capsule).
FOOTPRINT = (_STUB + _THIGH + _SHIN * np.cos(_KNEE_REST)) / np.sqrt(2) + _LIMB_R


@dataclasses.dataclass(frozen=True)
class AntConfig(xy_goals.XYGoalConfig):
  """Ant task settings (goal-space fields: `xy_goals.XYGoalConfig`; an empty
  `layout` is the free, wall-less Ant).

  Attributes:
    fixed_goal: the goal of start-conditioned tasks; if set, `sample_task`
      uses it instead of sampling goals.
    z_range: torso heights outside which the episode fails.
  """

  ctrl_dt: float = 0.02
  sim_dt: float = 0.01
  episode_length: int = 500
  goal_eps: float = 0.5
  fixed_goal: tuple[float, float] | None = None
  z_range: tuple[float, float] = (0.3, 1.0)


def _leg_xml(k: int) -> str:
  """Leg k at 45 + 90k degrees; contype bits: 1 floor, 2 walls."""
  theta = np.pi / 4 + k * np.pi / 2
  ux, uy = np.cos(theta), np.sin(theta)
  end = lambda length: f'0 0 0 {length * ux:.6f} {length * uy:.6f} 0'
  at = lambda length: f'{length * ux:.6f} {length * uy:.6f} 0'
  return f"""
      <geom name="stub{k}" type="capsule" fromto="{end(_STUB)}" contype="0"/>
      <body name="thigh{k}" pos="{at(_STUB)}">
        <joint name="hip{k}" type="hinge" axis="0 0 1" range="-0.5236 0.5236"/>
        <geom name="thigh{k}" type="capsule" fromto="{end(_THIGH)}"
              contype="1"/>
        <geom name="knee{k}" type="sphere" pos="{at(_THIGH)}" contype="2"
              mass="0"/>
        <body name="shin{k}" pos="{at(_THIGH)}">
          <joint name="knee{k}" type="hinge" axis="{-uy:.6f} {ux:.6f} 0"
                 range="0.5236 1.2217"/>
          <geom name="shin{k}" type="capsule" fromto="{end(_SHIN)}"
                contype="0"/>
          <geom name="foot{k}" type="sphere" pos="{at(_SHIN)}" contype="3"
                mass="0"/>
        </body>
      </body>"""


def ant_mjcf(name: str, sim_dt: float, gear: float, arena: str = '',
             custom: str = '') -> str:
  """The Ant's MJCF: motors of +-`gear` N m on a [-1, 1] control, and
  `arena` worldbody geoms (walls: contype 0, conaffinity bit 2, which the
  torso, knee and foot spheres meet) beside the floor."""
  legs = ''.join(_leg_xml(k) for k in range(4))
  motors = '\n'.join(
      f'    <motor joint="{j}{k}" gear="{gear:g}" ctrllimited="true" '
      f'ctrlrange="-1 1"/>' for k in range(4) for j in ('hip', 'knee'))
  rest = ' '.join(['0 0', f'{_REST_Z:.6f}', '1 0 0 0']
                  + [f'0 {_KNEE_REST}'] * 4)
  return f"""
<mujoco model="{name}">
  <compiler angle="radian"/>
  <option timestep="{sim_dt}" integrator="Euler"
          iterations="20" ls_iterations="20"/>
  {custom}
  <default>
    <joint limited="true" armature="1" damping="1"/>
    <geom condim="3" density="5" friction="1 0.5 0.5" size="{_LIMB_R}"
          contype="3" conaffinity="0" rgba=".8 .6 .4 1"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="40 40 0.1" contype="0"
          conaffinity="1" condim="3" priority="1" rgba=".9 .9 .9 1"/>
{arena}
    <body name="torso" pos="0 0 {_REST_Z:.6f}">
      <freejoint name="root"/>
      <geom name="torso" type="sphere" size="{_TORSO_R}"/>{legs}
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
  <keyframe><key name="rest" qpos="{rest}"/></keyframe>
</mujoco>"""


# Wall spheres (torso, knees, feet) that can touch walls at once, at most 2
# boxes or arena planes each.
_WALL_CONTACTS_MAX = 18


def ant_tuning(walls: bool) -> tuning.MjxTuning:
  """The Ant's MJX settings (envs/tuning.py; benchmarks/physics_tuning.py
  measures them against the untuned model).

  Newton 4 iterations and 6 line-search steps (the MJCF's 20 and 20): the
  rest pose and the gaits under random actions keep their torso heights and
  fall rates within seed noise; Brax's Ant's single iteration does not (it
  lifts our torso out of its rest pose). Eulerdamp off: joint damping 1 on
  armature 1 at dt 0.01 is 1% of a step, well inside explicit Euler's
  stability. No thigh-floor contacts: the thighs are horizontal at the
  torso's height; the foot sphere under each knee meets the floor first at
  any tilt the episode survives (z in [0.3, 1]), so their 8 capsule-plane
  contacts (32 pyramid rows) never carry load. Walls: at most
  `_WALL_CONTACTS_MAX` contact rows instead of 24 (mazes) or 36 (Gather's 4
  planes); MuJoCo C keeps all, so the MJX-against-C tests catch a cap that
  drops one.
  """
  return tuning.MjxTuning(
      iterations=4, ls_iterations=6, eulerdamp=False,
      no_contact=tuple(f'thigh{k}' for k in range(4)),
      max_contact_points=_WALL_CONTACTS_MAX if walls else None)


def torso_out_of_range(data: mjx.Data,
                       z_range: tuple[float, float]) -> jax.Array:
  """[] bool: the torso's height (qpos[2]) is outside z_range, a fall."""
  low, high = z_range
  return (data.qpos[2] < low) | (data.qpos[2] > high)


class Ant(xy_goals.XYGoalTask, base.MjxTaskEnv):
  """Goal-conditioned Ant; goal = CoM xy."""

  config_class = AntConfig

  @functools.cached_property
  def maze(self) -> maze_lib.Maze | None:
    layout = self.config.layout
    if not layout:
      return None
    # Walls 2 s tall, not rllab's 0.5 s: a jumping Ant's knee could land on a
    # 1 m wall top, whose edge MuJoCo C and MJX resolve with different contacts.
    return dataclasses.replace(maze_lib.LAYOUTS[layout](), height_scale=1.0)

  # -- model ------------------------------------------------------------

  def _contact_cap(self) -> int:
    """Contacts kept per condim group: more than can touch at once (18)."""
    return 24

  def mjx_tuning(self) -> tuning.MjxTuning:
    return ant_tuning(walls=self.maze is not None)

  def mjcf(self) -> str:
    walls, custom = '', ''
    if self.maze is not None:
      walls = self.maze.wall_geoms_xml(
          'contype="0" conaffinity="2" condim="1" priority="1" '
          'rgba=".6 .6 .7 1"')
      custom = ('<custom><numeric name="max_contact_points" '
                f'data="{self._contact_cap()}"/></custom>')
    return ant_mjcf(f"ant_{self.config.layout or 'free'}",
                    self.config.sim_dt, gear=150.0, arena=walls,
                    custom=custom)

  def _post_init(self) -> None:
    self._torso = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY,
                                    'torso')
    self._init_qpos = jp.asarray(self.mj_model.key_qpos[0])

  # -- obs / termination --------------------------------------------------

  def _com(self, data: mjx.Data) -> jax.Array:
    return data.subtree_com[self._torso]

  def _get_obs(self, data: mjx.Data, info: dict) -> jax.Array:
    """[46] qpos, qvel, torso xmat, CoM, goal, CoM->goal, distance."""
    com = self._com(data)
    goal = info['task'].goal
    to_goal = goal - com[:2]
    return jp.concatenate([
        data.qpos, data.qvel, data.xmat[self._torso].ravel(), com, goal,
        to_goal, jp.linalg.norm(to_goal)[None]])

  def obs_with_goal(self, obs: jax.Array, goal: jax.Array) -> jax.Array:
    # The CoM is obs[-8:-5]; the goal, CoM->goal and distance follow it.
    to_goal = goal - obs[..., -8:-6]
    return jp.concatenate([obs[..., :-5], goal, to_goal,
                           jp.linalg.norm(to_goal, axis=-1, keepdims=True)],
                          -1)

  def _failure(self, data: mjx.Data) -> jax.Array:
    return torso_out_of_range(data, self.config.z_range)

  # -- tasks -------------------------------------------------------------

  def sample_task(self, key: jax.Array) -> base.Task:
    """Sampled goal and rest start; a fixed-goal task keeps its goal."""
    task = super().sample_task(key)
    if self.config.fixed_goal is None:
      return task
    return task.replace(goal=self.default_goal())

  def sample_feasible_starts(self, key: jax.Array, num: int) -> jax.Array:
    """[num, 15] rest poses with CoM xy uniform where the footprint fits.

    In a maze the torso xy is drawn over the free region eroded by the rest
    footprint's half-extent (0.70 m), so no leg starts inside a wall; the free
    Ant draws it over G.
    """
    if self.maze is None:
      low, high = self.goal_bounds()
      xy = jax.random.uniform(key, (num, 2), minval=low, maxval=high)
    else:
      xy = self.maze.sample_free(key, num, radius=FOOTPRINT)
    qpos = jp.broadcast_to(self._init_qpos, (num, self.mj_model.nq))
    return qpos.at[:, :2].set(xy)

  # Reverse curriculum (ch. 3.7): rho_0 is uniform over feasible CoM xy.

  def goal_state_qpos(self) -> jax.Array:
    """s_g: the rest pose with the torso on the goal."""
    return self._init_qpos.at[:2].set(self.default_goal())

  def rho0_starts(self, num: int = 500) -> np.ndarray:
    """[num, 15] a fixed sample of rho_0, the test starts of A.4."""
    return np.asarray(self.sample_feasible_starts(jax.random.PRNGKey(0), num))

  def start_plot_xy(self, qpos: jax.Array) -> jax.Array:
    return qpos[:, :2]

  # -- goal space --------------------------------------------------------

  def achieved_goal(self, data: mjx.Data) -> jax.Array:
    return self._com(data)[:2]

  def sample_goals(self, key: jax.Array, num: int) -> jax.Array:
    """[num, 2] uniform over G (free Ant) or over the maze's free cells."""
    if self.maze is None:
      return self.sample_goal_space(key, num)
    return self.maze.sample_free(key, num)

  def eval_goals(self) -> np.ndarray:
    """Free: the 10 x 10 unit-cell centres of [-5, 5]^2; maze: 16 per cell."""
    if self.maze is not None:
      return self.maze.eval_grid(self.config.coverage_res)
    low, high = self.goal_bounds()
    axes = [np.arange(lo, hi) + 0.5 for lo, hi in zip(low, high)]
    gx, gy = np.meshgrid(*axes, indexing='ij')
    return np.stack([gx.ravel(), gy.ravel()], -1).astype(np.float32)

  def default_goal(self) -> jax.Array:
    """`fixed_goal`, else the maze's 'g' cell (U-maze: (0, 4)), else 0."""
    goal = self.config.fixed_goal
    if goal is None and self.maze is not None:
      goal = self.maze.goal_xy()
    return jp.zeros((2,)) if goal is None else jp.asarray(goal, jp.float32)
