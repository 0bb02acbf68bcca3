"""SNN4HRL's mazes for the Swimmer and Snake (thesis ch. 2.5, Fig. 2.4a-c, A.1).

The robot of envs/swimmer.py starts at rest at the origin, the centre of the
layout's 'r' cell, and must bring its centre of mass (CoM, `Swimmer.com`)
into the 'g' cell (envs/maze.py's grids and coordinates). Maze 0 is the
U-maze (rllab id 0, `u_maze`: the goal 2 s north of the start, the corridor
east), Maze 1 its north-south reflection (id 8), Mazes 2 and 3 the
east-west mirror image (id 9) and its reflection (id 10); the ids 8-10
are inferred (docs/reference-facts.md).

Scaling. The Snake's Maze 0 ran with `maze_size_scaling` s = 7 (A.1 and
the run script). The Swimmer's scaling is not in the facts we have; rllab's
default s = 2 would not even hold the 3.2 m straight swimmer in its 2 m
start cell, let alone let it turn in a corridor, so `maze_scaling` defaults
to 4 (the rest pose clears the walls by 0.4 m). The constructor rejects a
scaling whose rest pose overlaps a wall.

Reward: +1 when the CoM is inside the goal cell's square (`is_success`),
which also ends the episode; nothing else (sparse, `coef_inner_rew` 0)
unless `com_reward` adds the pretraining task's CoM-speed reward at that
weight (SNN4HRL's flat baseline, Fig. 2.7a-c).
Episodes last 10,000 low-level steps for the Swimmer (A.1's maximum path
length), 35,000 = 10,000 * 7 / 2 for the Snake (the run script scales the
path with s).

Observation: the robot's egocentric one (qpos[2:] + qvel, the first
`agent_obs_size` entries, what a pretrained skill reads), then `n_bins` (20)
wall readings, then 20 goal readings. The bins split `sensor_span` (pi; 2 pi
for the Snake's Maze 0) around the heading (qpos[2]). Wall bin k casts one
ray from the CoM along its centre angle, heading - span/2 + (k + 1/2) *
span/n, and reads 1 - d / `sensor_range` (10 m) for the distance d to the
first wall box it meets, 0 if none within range (a slab test against every
merged wall box, in closed form; no MuJoCo ray casts). The goal, a point,
lights the bin of its bearing from the CoM (relative to the heading, as
Gather's objects) with 1 - d / range when within range and span; the walls
do not occlude it.

Goals. The task is goal-conditioned over the CoM xy (`goal_size` 2), but
every episode of the task distribution (`sample_task`) has the fixed goal
at the 'g' cell's centre. Success for any goal is the CoM in the goal's
grid cell (`goal_reached`), not a radius; `goal_eps`, for the curricula
that read one, is half a cell. `obs_with_goal` cannot exist: the goal
readings depend on the CoM, which the egocentric observation leaves out.

Walls. The merged wall boxes of `Maze.wall_boxes`, centred on the robot's
plane, frictionless (condim 1, priority 1 over the links' condim 3) as
Gather's planes, so only contact normals matter. The link capsules do not
touch them: at a convex wall corner MJX's capsule-box collider can take the
face's normal where MuJoCo C takes the edge's (a link's end cap just past
the vertical edge: MJX (0, 1, 0), C (-0.013, 1.000, 0)), 4e-4 apart in qpos
after 100 steps. Instead, mass-less spheres of the link radius every 0.25 m
along each link (13 for the Swimmer, 21 for the Snake; like the Ant's wall
spheres, envs/ant.py) collide with the walls, and MJX and C agree to 3e-13
over 300 steps from 48 random starts beside the walls. A flat face meets
the spheres where it would meet the capsule (their convex hull); a
90-degree corner can poke 8.4 cm into the 10 cm radius between two spheres.
The Newton solver is capped at 10 iterations and 10 line-search steps
(MuJoCo's defaults 100 and 50): it converges in a few, but MJX's line
search is a fixed-length scan that a vmapped batch runs in full, so the
caps make the step ~1.4x faster on CPU; MuJoCo C's trajectories beside the
walls come out bit-identical with either caps. The Swimmer's MJX settings
(`Swimmer.mjx_tuning`, on by default) lower them to 4 and 6 and keep at
most 2 wall contacts per sphere (`max_contact_points`). A vmapped step still costs
about 3x the wall-less Swimmer's on CPU (1.6x Gather's; the Snake's 2x).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re

import jax
import jax.numpy as jp
import mujoco
import numpy as np
from mujoco import mjx

from envs import base, maze as maze_lib, swimmer, tuning

# Wall-contact spheres: sphere gaps along a link (4: every 0.25 m).
_SPHERE_GAPS = 4
# Newton solver caps (MuJoCo's defaults: 100 and 50).
_ITERATIONS = 10
_LS_ITERATIONS = 10


@dataclasses.dataclass(frozen=True)
class SwimmerMazeConfig(swimmer.SwimmerConfig):
  """Attributes:
    layout: a `maze.LAYOUTS` key with 'r' and 'g' cells.
    maze_scaling: s, the side of a maze cell (m).
    n_bins: bins per rangefinder (one for walls, one for the goal).
    sensor_range: walls and goals farther than this from the CoM read 0 (m).
    sensor_span: angle the bins cover, centred on the heading.
  """

  layout: str = 'u_maze'
  maze_scaling: float = 4.0
  episode_length: int = 10_000
  reward: str = 'indicator'  # +1 in the goal cell, which ends the episode.
  n_bins: int = 20
  sensor_range: float = 10.0
  sensor_span: float = math.pi
  # Weight of the pretraining task's CoM-speed reward added to the goal's:
  # SNN4HRL's flat baseline on the mazes (ch. 2.5, Fig. 2.7a-c). 0: sparse.
  com_reward: float = 0.0


class SwimmerMaze(swimmer.Swimmer):
  """The Swimmer (or, with `num_links=5`, the Snake) reaching a maze's goal."""

  config_class = SwimmerMazeConfig
  goal_size = 2

  def _check_reward(self) -> None:
    if self.config.reward != 'indicator':
      raise ValueError(f"the maze's reward is 'indicator', got "
                       f'{self.config.reward!r}')

  @functools.cached_property
  def maze(self) -> maze_lib.Maze:
    layout = maze_lib.LAYOUTS[self.config.layout]()
    return dataclasses.replace(layout, scale=self.config.maze_scaling)

  # -- model --------------------------------------------------------------

  def mjx_tuning(self) -> tuning.MjxTuning:
    # A wall sphere (r 0.1) in corridors >= 4 m wide touches at most the 2
    # boxes of a corner.
    spheres = self.config.num_links * _SPHERE_GAPS + 1
    return dataclasses.replace(super().mjx_tuning(),
                               max_contact_points=2 * spheres)

  def mjcf(self) -> str:
    half_z = self.maze.scale / 2  # any height: the robot stays in z = 0
    walls = ''.join(
        f'\n    <geom name="wall{k}" type="box" pos="{cx:g} {cy:g} 0" '
        f'size="{hx:g} {hy:g} {half_z:g}" contype="0" conaffinity="1" '
        f'condim="1" priority="1" rgba=".6 .6 .7 1"/>'
        for k, (cx, cy, hx, hy) in enumerate(self.maze.wall_boxes))
    xml, found = re.subn(
        r'( *)(<geom name="link(\d+)" type="capsule" fromto="([^"]+)")/>',
        self._with_wall_spheres, self._arena_mjcf(walls))
    if found != self.config.num_links:
      raise ValueError(f'found {found} link geoms in the swimmer MJCF, '
                       f'expected {self.config.num_links}')
    if xml.count('<option ') != 1:
      raise ValueError('expected one <option> in the swimmer MJCF')
    return xml.replace('<option ', f'<option iterations="{_ITERATIONS}" '
                       f'ls_iterations="{_LS_ITERATIONS}" ')

  @staticmethod
  def _with_wall_spheres(match: re.Match) -> str:
    """A link's capsule, out of contact, and its wall spheres after it."""
    indent, capsule, k, ends = match.groups()
    k, ends = int(k), np.array(ends.split(), float).reshape(2, 3)
    # A hinged link's head is its parent's tail, which has a sphere.
    t = np.linspace(0.0, 1.0, _SPHERE_GAPS + 1)[1 if k else 0:]
    points = ends[0] + t[:, None] * (ends[1] - ends[0])
    spheres = ''.join(
        f'\n{indent}<geom name="link{k}_wall{m}" type="sphere" '
        f'pos="{x:g} {y:g} {z:g}" mass="0"/>'
        for m, (x, y, z) in enumerate(points))
    return f'{indent}{capsule} contype="0"/>{spheres}'

  def _post_init(self) -> None:
    super()._post_init()
    cfg, maze = self.config, self.maze
    if cfg.n_bins < 1 or cfg.sensor_range <= 0:
      raise ValueError('n_bins must be >= 1 and sensor_range > 0')
    if maze.goal_xy() is None:
      raise ValueError(f'layout {cfg.layout!r} has no goal cell')
    data = mujoco.MjData(self.mj_model)
    mujoco.mj_forward(self.mj_model, data)
    if data.ncon:
      raise ValueError(f'the rest pose touches a wall at maze_scaling '
                       f'{cfg.maze_scaling:g}: the start cell is too small')
    boxes = maze.wall_boxes
    self._box_lo = (boxes[:, :2] - boxes[:, 2:]).astype(np.float32)
    self._box_hi = (boxes[:, :2] + boxes[:, 2:]).astype(np.float32)

  # -- sensors ------------------------------------------------------------

  def bin_angles(self, heading: jax.Array) -> jax.Array:
    """[n_bins] world angles of the bins' centre rays."""
    cfg = self.config
    k = jp.arange(cfg.n_bins) + 0.5
    return heading - 0.5 * cfg.sensor_span + k * (cfg.sensor_span / cfg.n_bins)

  def wall_distances(self, com: jax.Array, heading: jax.Array) -> jax.Array:
    """[n_bins] distance from `com` [2] to the first wall box along each
    bin's ray (0 from inside a box, inf if the ray meets none)."""
    angle = self.bin_angles(heading)
    ray = jp.stack([jp.cos(angle), jp.sin(angle)], -1)  # [n, 2]
    # Slab test: the ray is inside box b's x (y) slab for t between the two
    # crossings of its sides. A ray parallel to a slab gets a tiny slope, so
    # its crossings are huge and of the same sign unless it lies inside.
    ray = jp.where(jp.abs(ray) < 1e-9, 1e-9, ray)
    t_lo = (self._box_lo - com) / ray[:, None]  # [n, boxes, 2]
    t_hi = (self._box_hi - com) / ray[:, None]
    enter = jp.max(jp.minimum(t_lo, t_hi), -1)  # [n, boxes]
    leave = jp.min(jp.maximum(t_lo, t_hi), -1)
    enter = jp.maximum(enter, 0.0)
    return jp.min(jp.where(leave >= enter, enter, jp.inf), -1)

  def sensor_readings(self, com: jax.Array, heading: jax.Array,
                      goal: jax.Array) -> jax.Array:
    """[2 * n_bins] wall readings, then goal readings.

    Args:
      com: [2] the robot's CoM.
      heading: [] its heading angle (rad).
      goal: [2] the goal point.
    """
    cfg = self.config
    near = lambda d: jp.where(d <= cfg.sensor_range,
                              1.0 - d / cfg.sensor_range, 0.0)
    walls = near(self.wall_distances(com, heading))
    goals = swimmer.bearing_readings(com, heading, goal[None], cfg.n_bins,
                                     cfg.sensor_span, cfg.sensor_range)[0]
    return jp.concatenate([walls, goals])

  # -- the env contract -----------------------------------------------------

  def _get_obs(self, data: mjx.Data, info: dict) -> jax.Array:
    agent = super()._get_obs(data, info)
    readings = self.sensor_readings(self.com(data), self.heading(data),
                                    info['task'].goal)
    return jp.concatenate([agent, readings.astype(agent.dtype)])

  def _step(self, state: base.State, action: jax.Array) -> base.State:
    # The Swimmer's step rewards CoM speed; the maze rewards success, plus
    # that proxy reward at weight `com_reward`.
    state = super()._step(state, action)
    return state.replace(reward=state.info['success']
                         + self.config.com_reward * state.reward)

  def sample_task(self, key: jax.Array) -> base.Task:
    """The rest start (Swimmer's `reset_noise` aside) and the fixed goal."""
    qpos, qvel = self.sample_start(key)
    return base.Task(goal=self.default_goal(), qpos=qpos, qvel=qvel)

  # -- goal space ---------------------------------------------------------

  @property
  def goal_eps(self) -> float:
    return 0.5 * self.maze.scale

  def goal_bounds(self) -> tuple[np.ndarray, np.ndarray]:
    """The square around the whole grid, border walls included."""
    low, high = self.maze.bounds()
    centre, half = 0.5 * (low + high), 0.5 * np.max(high - low)
    return centre - half, centre + half

  def achieved_goal(self, data: mjx.Data) -> jax.Array:
    return self.com(data)

  def _cell(self, xy: jax.Array) -> jax.Array:
    """[..., 2] grid offsets (columns, rows) of xy's cell from the start's."""
    return jp.floor(xy / self.maze.scale + 0.5).astype(jp.int32)

  def goal_reached(self, achieved: jax.Array, goal: jax.Array) -> jax.Array:
    """[...] 1.0 where `achieved` lies in the grid cell of `goal`."""
    same = jp.all(self._cell(achieved) == self._cell(goal), axis=-1)
    return same.astype(jp.float32)

  def is_success(self, data: mjx.Data, task: base.Task) -> jax.Array:
    """The CoM inside the goal's cell."""
    return self.goal_reached(self.achieved_goal(data), task.goal) > 0

  def obs_with_goal(self, obs: jax.Array, goal: jax.Array) -> jax.Array:
    raise NotImplementedError(
        'the maze observation cannot be relabelled with another goal: its '
        'goal readings depend on the CoM, which the egocentric observation '
        'leaves out')

  def is_feasible_goal(self, goals: jax.Array) -> jax.Array:
    low, high = self.goal_bounds()
    inside = jp.all((goals >= low) & (goals <= high), axis=-1)
    return inside & self.maze.is_free(goals)

  def sample_goals(self, key: jax.Array, num: int) -> jax.Array:
    """[num, 2] uniform over the free cells."""
    return self.maze.sample_free(key, num)

  def eval_goals(self) -> np.ndarray:
    """[1, 2] the goal cell's centre."""
    return self.maze.goal_xy()[None].astype(np.float32)

  def default_goal(self) -> jax.Array:
    """The 'g' cell's centre, e.g. (0, 2 s) in Maze 0."""
    return jp.asarray(self.maze.goal_xy(), jp.float32)
