"""2-D point mass in a maze (thesis 3.5 multi-path, 3.7 G-maze, 4 four rooms).

The point is a sphere of radius 0.1 on two slide joints, gravity off, that
collides with the maze's wall boxes (frictionless, condim 1). Goal = xy.

Velocity control (`PointMaze`). The thesis gives the point's action as its
velocity vector; point2.xml has two slide motors of range +-2. We make the
action a velocity target of at most `max_speed` = 2 m/s per axis with a motor
of gear D on a joint of damping D (unit mass): the steady velocity is exactly
the command, and because MuJoCo's Euler integrates joint damping implicitly the
loop is stable for any D, unlike a `velocity` actuator of gain kv whose force
is explicit (needs kv dt / m < 2). With D = 100 and two 0.01 s sub-steps per
0.02 s control step the velocity closes 75% of the gap each control step. The
largest push on a wall is D * max_speed = 200 N, which the default soft
contact holds within a few millimetres.

Acceleration control (`control='acceleration'`, the G-maze of ch. 3.7): A.3
gives the maze's point accelerations of up to 5 m/s^2 per axis, as the
original point2.xml's +-2 N motors on its 0.42 kg sphere do (no damping, no
velocity bound). The action scales a motor of range +-`max_accel` on an
undamped unit mass: a double integrator, which must brake before the
corridor's turns.

Position control (`PointFourRooms`, goalGAIL's point_pos.xml): each step
targets xy + clip(a, +-20)/100 (our a in [-1, 1] scaled by 0.2) with position
actuators kp 150 on joints of damping 15. We pick the mass that makes that
loop critically damped, m = 15^2 / (4 * 150) = 0.375, sim_dt 0.02 s (the
original 0.1 s would give omega * dt = 2, the stability edge) and 10 sub-steps,
so a 0.2 s step covers ~95% of its commanded displacement. Actuator force
is limited to kp * 0.2 = 30 N, which a normal step never exceeds at its start,
so random absolute targets cannot fling the point through a wall.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jp
import numpy as np
from mujoco import mjx

from envs import base, maze as maze_lib, xy_goals

POINT_RADIUS = 0.1


@dataclasses.dataclass(frozen=True)
class PointMazeConfig(xy_goals.XYGoalConfig):
  """Point-maze settings (goal-space fields: `xy_goals.XYGoalConfig`).

  Attributes:
    max_speed: largest velocity command per axis (m/s).
    damping: D, joint damping and motor gear (N s/m).
    control: 'velocity' (a velocity command, the fields above) or
      'acceleration' (a force of at most `max_accel` on a unit mass).
    max_accel: largest acceleration per axis (m/s^2), acceleration control.
  """

  layout: str = 'u_maze'
  ctrl_dt: float = 0.02
  sim_dt: float = 0.01
  episode_length: int = 500
  goal_eps: float = 0.3
  goal_center: tuple[float, float] = (2.0, 2.0)
  max_speed: float = 2.0
  damping: float = 100.0
  control: str = 'velocity'
  max_accel: float = 5.0


class PointMaze(xy_goals.XYGoalTask, base.MjxTaskEnv):
  """Goal-conditioned velocity-controlled point in a maze."""

  config_class = PointMazeConfig

  @functools.cached_property
  def maze(self) -> maze_lib.Maze:
    return maze_lib.LAYOUTS[self.config.layout]()

  # -- model ------------------------------------------------------------

  def _point_xml(self) -> tuple[str, str]:
    """(body, actuators) MJCF of the point; subclasses change the control."""
    if self.config.control not in ('velocity', 'acceleration'):
      raise ValueError(f"control must be 'velocity' or 'acceleration', got "
                       f'{self.config.control!r}')
    if self.config.control == 'acceleration':
      # Undamped unit mass, gear 1: the control is the acceleration.
      d, v = 0.0, self.config.max_accel
      gear = 1.0
    else:
      d, v = self.config.damping, self.config.max_speed
      gear = d
    joints = ''.join(
        f'<joint name="{a}" type="slide" axis="{axis}" damping="{d:g}"/>'
        for a, axis in (('x', '1 0 0'), ('y', '0 1 0')))
    body = (f'<body name="point" pos="0 0 {self.maze.height / 2:g}">{joints}'
            f'<geom name="point" type="sphere" size="{POINT_RADIUS}" mass="1" '
            f'contype="1" conaffinity="0" condim="1"/></body>')
    motors = '\n'.join(
        f'    <motor joint="{a}" gear="{gear:g}" ctrllimited="true" '
        f'ctrlrange="{-v:g} {v:g}"/>' for a in 'xy')
    return body, motors

  def mjcf(self) -> str:
    body, actuators = self._point_xml()
    walls = self.maze.wall_geoms_xml(
        'contype="0" conaffinity="1" condim="1" rgba=".6 .6 .7 1"')
    return f"""
<mujoco model="point_{self.config.layout}">
  <option timestep="{self.config.sim_dt}" gravity="0 0 0" integrator="Euler"
          iterations="10" ls_iterations="10"/>
  <worldbody>
{walls}
    {body}
  </worldbody>
  <actuator>
{actuators}
  </actuator>
</mujoco>"""

  # -- obs ------------------------------------------------------------------

  def _get_obs(self, data: mjx.Data, info: dict) -> jax.Array:
    """[6] xy, velocity, goal."""
    return jp.concatenate([data.qpos, data.qvel, info['task'].goal])

  # -- starts ---------------------------------------------------------------

  def sample_feasible_starts(self, key: jax.Array, num: int) -> jax.Array:
    """[num, 2] start qpos uniform over the positions the sphere fits in."""
    return self.maze.sample_free(key, num, radius=POINT_RADIUS)

  # Reverse curriculum (ch. 3.7): rho_0 is uniform over the feasible xy.

  def goal_state_qpos(self) -> jax.Array:
    """s_g: the point resting on the goal."""
    return self.default_goal()

  def rho0_starts(self, num: int = 500) -> np.ndarray:
    """[num, 2] a fixed sample of rho_0, the test starts of A.4."""
    return np.asarray(self.sample_feasible_starts(jax.random.PRNGKey(0), num))

  def start_plot_xy(self, qpos: jax.Array) -> jax.Array:
    return qpos[:, :2]

  # -- goal space -----------------------------------------------------------

  def achieved_goal(self, data: mjx.Data) -> jax.Array:
    return data.qpos[:2]

  def sample_goals(self, key: jax.Array, num: int) -> jax.Array:
    """[num, 2] uniform over the free cells (all lie inside G)."""
    return self.maze.sample_free(key, num)

  def eval_goals(self) -> np.ndarray:
    """[F * 16, 2] a 4 x 4 grid in every free cell (res = 2)."""
    return self.maze.eval_grid(self.config.coverage_res)

  def default_goal(self) -> jax.Array:
    """The layout's 'g' cell centre, e.g. (4, 4) in the G-maze."""
    goal = self.maze.goal_xy()
    return jp.zeros((2,)) if goal is None else jp.asarray(goal, jp.float32)


@dataclasses.dataclass(frozen=True)
class PointFourRoomsConfig(PointMazeConfig):
  """goalGAIL four rooms: position-controlled point.

  Attributes:
    kp: position-actuator gain (N/m).
    max_step: largest commanded displacement per step and axis (m).
  """

  layout: str = 'four_rooms'
  ctrl_dt: float = 0.2
  sim_dt: float = 0.02
  episode_length: int = 300
  goal_eps: float = 1.0
  goal_center: tuple[float, float] = (-8.0, -8.0)
  goal_half: float = 11.5
  damping: float = 15.0
  kp: float = 150.0
  max_step: float = 0.2


class PointFourRooms(PointMaze):
  """Point whose action is a bounded displacement of its position target."""

  config_class = PointFourRoomsConfig

  def _point_xml(self) -> tuple[str, str]:
    cfg = self.config
    mass = cfg.damping ** 2 / (4 * cfg.kp)  # critical damping
    joints = ''.join(
        f'<joint name="{a}" type="slide" axis="{axis}" '
        f'damping="{cfg.damping:g}"/>'
        for a, axis in (('x', '1 0 0'), ('y', '0 1 0')))
    body = (f'<body name="point" pos="0 0 {self.maze.height / 2:g}">{joints}'
            f'<geom name="point" type="sphere" size="{POINT_RADIUS}" '
            f'mass="{mass:g}" contype="1" conaffinity="0" condim="1"/></body>')
    low, high = self.maze.bounds()
    fmax = cfg.kp * cfg.max_step
    actuators = '\n'.join(
        f'    <position joint="{a}" kp="{cfg.kp:g}" ctrlrange="{low[k]:g} '
        f'{high[k]:g}" forcerange="{-fmax:g} {fmax:g}"/>'
        for k, a in enumerate('xy'))
    return body, actuators

  def _ctrl_from_action(self, action: jax.Array,
                        data: mjx.Data) -> jax.Array:
    """Targets xy + max_step * clip(action, -1, 1), held for the whole
    step."""
    return self._position_targets(action, data, self.config.max_step)
