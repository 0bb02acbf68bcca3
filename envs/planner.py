"""A shortest-path planner for the maze point tasks: goalGAIL's demonstrator.

The thesis's four-rooms demonstrations come from "a planner expert"
(20 of them, docs/reference-facts.md). This one plans on the maze's grid: a
table of
the next cell on a shortest 4-neighbour path between any two free cells
(built once with numpy), then, on the device, a step towards that cell's
centre, or straight to the goal from its own cell or a neighbouring one. Two
4-neighbour cells form a rectangle of free space, so every straight segment
it commands stays inside free cells.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jp
import numpy as np

from envs import maze as maze_lib


@functools.lru_cache(maxsize=8)
def next_cell_table(maze: maze_lib.Maze) -> np.ndarray:
  """[H * W, H * W] int32: the cell after c on a shortest path to g.

  c itself where c == g, or where g cannot be reached from c (or either is
  a wall).
  """
  h, w = maze.walls.shape
  table = np.tile(np.arange(h * w, dtype=np.int32)[:, None], (1, h * w))
  for gi, gj in zip(*np.nonzero(~maze.walls)):
    dist = maze.path_lengths(maze.cell_center(gi, gj))
    goal = gi * w + gj
    for ci, cj in zip(*np.nonzero(np.isfinite(dist))):
      best = dist[ci, cj]
      for a, b in ((ci + 1, cj), (ci - 1, cj), (ci, cj + 1), (ci, cj - 1)):
        if 0 <= a < h and 0 <= b < w and dist[a, b] < best:
          best = dist[a, b]
          table[ci * w + cj, goal] = a * w + b
  return table


class MazePlanner:
  """Actions of a point that follows shortest grid paths to its goal.

  `action(xy, goal)` is the displacement command of `PointFourRooms` (its
  step moves the target by max_step * action), in [-1, 1].
  """

  def __init__(self, maze: maze_lib.Maze, max_step: float):
    self.maze = maze
    self.max_step = max_step
    h, w = maze.walls.shape
    self._width = w
    self._next = jp.asarray(next_cell_table(maze))
    i, j = np.meshgrid(np.arange(h), np.arange(w), indexing='ij')
    self._centers = jp.asarray(maze.cell_center(i.ravel(), j.ravel()),
                               jp.float32)

  def cell(self, xy: jax.Array) -> jax.Array:
    """[...] int32 flat index of the cell holding xy."""
    i_r, j_r = self.maze.robot_cell
    h, w = self.maze.walls.shape
    i = jp.clip(jp.round(xy[..., 1] / self.maze.scale).astype(jp.int32)
                + i_r, 0, h - 1)
    j = jp.clip(jp.round(xy[..., 0] / self.maze.scale).astype(jp.int32)
                + j_r, 0, w - 1)
    return i * w + j

  def waypoint(self, xy: jax.Array, goal: jax.Array) -> jax.Array:
    here, there = self.cell(xy), self.cell(goal)
    step = self._next[here, there]
    # The goal's own cell or a neighbour of it: the goal itself.
    near = (here == there) | (step == there)
    return jp.where(near[..., None], goal, self._centers[step])

  def action(self, xy: jax.Array, goal: jax.Array) -> jax.Array:
    return jp.clip((self.waypoint(xy, goal) - xy) / self.max_step, -1.0, 1.0)


  def act_on_obs(self, obs: jax.Array) -> jax.Array:
    """The action from a maze point's observation [..., 6] (xy, velocity,
    goal)."""
    return self.action(obs[..., :2], obs[..., -2:])


def planner_for(env) -> MazePlanner:
  """The planner of a position-controlled maze point (`PointFourRooms`)."""
  max_step = getattr(env.config, 'max_step', None)
  if max_step is None or not hasattr(env, 'maze'):
    raise ValueError(f'{type(env).__name__} has no maze planner: it needs a '
                     'maze and displacement actions (point_four_rooms)')
  return MazePlanner(env.maze, max_step)
