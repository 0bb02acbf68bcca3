"""Maze layouts, their wall geoms and free-space helpers (point and Ant mazes).

A layout is a grid `structure[i][j]`: 1 a wall cell, 0 free, 'r' the robot's
start cell, 'g' a goal cell (both free). With scaling `s`, cell (i, j) is
centred at x = j*s - x_r, y = i*s - y_r, where (x_r, y_r) = (j_r*s, i_r*s) is
the robot's cell, so the robot starts at the origin. Rows grow with y and
columns with x; walls are boxes of half-size s/2 in x and y and height
`height_scale * s`.

Layouts:
  * `u_maze` (rllab maze id 0, s = 2): the benchmark U-turn.
  * `g_maze` (id 11, "SPIRAL", s = 2): the reverse-curriculum point-mass maze,
    its 'g' cell at (4, 4).
  * `four_rooms` (goalGAIL id 16, s = 1): four 11 x 11 rooms split by 1-cell
    walls, a 1-cell door in the middle of each wall, robot in cell [20][20].
  * `multi_path` (ours, s = 2; thesis Fig. 3.1d): a 5 x 5-cell free area split
    by two 3-cell wall bars, so two loops share the middle corridor and every
    free cell lies on a cycle (at least two routes to any other cell). The
    curriculum from the centre has to branch left and right around each bar.

      y ^   # # # # # # #      row 6
        |   # . . . . . #      row 5
        |   # . # # # . #      row 4
        |   # . . r . . #      row 3   r = (0, 0)
        |   # . # # # . #      row 2
        |   # . . . . . #      row 1
        |   # # # # # # #      row 0
        +------------------> x (columns 0..6, x = 2j - 6)

All feasibility tests treat the agent as an axis-aligned square of half-size
`radius` (exact for the walls' axis-aligned boxes; conservative for a disk).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jp
import numpy as np

R, G = 'r', 'g'

U_MAZE = (
    (1, 1, 1, 1, 1),
    (1, R, 0, 0, 1),
    (1, 1, 1, 0, 1),
    (1, G, 0, 0, 1),
    (1, 1, 1, 1, 1),
)

G_MAZE = (
    (1, 1, 1, 1, 1, 1, 1),
    (1, 0, 0, 0, 0, 0, 1),
    (1, 0, 1, 1, 1, 0, 1),
    (1, 0, 1, R, 0, 0, 1),
    (1, 0, 1, 1, 1, 1, 1),
    (1, 0, 0, 0, 0, G, 1),
    (1, 1, 1, 1, 1, 1, 1),
)

MULTI_PATH = (
    (1, 1, 1, 1, 1, 1, 1),
    (1, 0, 0, 0, 0, 0, 1),
    (1, 0, 1, 1, 1, 0, 1),
    (1, 0, 0, R, 0, 0, 1),
    (1, 0, 1, 1, 1, 0, 1),
    (1, 0, 0, 0, 0, 0, 1),
    (1, 1, 1, 1, 1, 1, 1),
)


def _four_rooms_grid() -> tuple[tuple, ...]:
  """25 x 25: border, a wall row and column at 12, doors at 6 and 18."""
  n, mid = 25, 12
  grid = [[0] * n for _ in range(n)]
  for k in range(n):
    for a, b in ((0, k), (n - 1, k), (k, 0), (k, n - 1), (mid, k), (k, mid)):
      grid[a][b] = 1
  for door in (6, 18):
    grid[mid][door] = 0
    grid[door][mid] = 0
  grid[20][20] = R
  grid[5][5] = G
  return tuple(tuple(row) for row in grid)


FOUR_ROOMS = _four_rooms_grid()


@dataclasses.dataclass(frozen=True)
class Maze:
  """A grid maze in world coordinates.

  Attributes:
    structure: the layout grid (rows along y, columns along x).
    scale: s, the side of one cell in metres.
    height_scale: wall height as a multiple of s (rllab: 0.5).
  """

  structure: tuple[tuple, ...]
  scale: float
  height_scale: float = 0.5

  # -- grid facts (numpy, built once) -------------------------------------

  @functools.cached_property
  def walls(self) -> np.ndarray:
    """[H, W] bool, True on wall cells."""
    return np.array([[c == 1 for c in row] for row in self.structure])

  @functools.cached_property
  def robot_cell(self) -> tuple[int, int]:
    return _find(self.structure, R)

  @property
  def height(self) -> float:
    return self.height_scale * self.scale

  def cell_center(self, i, j) -> np.ndarray:
    """[..., 2] world xy of cell (i, j)."""
    i_r, j_r = self.robot_cell
    return np.stack([(np.asarray(j) - j_r) * self.scale,
                     (np.asarray(i) - i_r) * self.scale], -1).astype(float)

  def goal_xy(self) -> np.ndarray | None:
    """[2] centre of the layout's 'g' cell; None if it has none."""
    try:
      return self.cell_center(*_find(self.structure, G))
    except ValueError:
      return None

  @functools.cached_property
  def free_cells(self) -> np.ndarray:
    """[F, 2] centres of the free cells, row-major."""
    i, j = np.nonzero(~self.walls)
    return self.cell_center(i, j)

  def path_lengths(self, xy) -> np.ndarray:
    """[H, W] metres from the free cell holding `xy` to each free cell's
    centre, moving between 4-neighbours (inf on walls and cut-off cells).

    Cell-to-cell paths bound what an episode must travel, e.g. whether every
    start can reach the goal within the horizon.
    """
    i_r, j_r = self.robot_cell
    start = (int(round(xy[1] / self.scale)) + i_r,
             int(round(xy[0] / self.scale)) + j_r)
    dist = np.full(self.walls.shape, np.inf)
    dist[start] = 0.0
    frontier = [start]
    while frontier:
      nxt = []
      for i, j in frontier:
        for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
          if (0 <= a < dist.shape[0] and 0 <= b < dist.shape[1]
              and not self.walls[a, b] and dist[a, b] == np.inf):
            dist[a, b] = dist[i, j] + self.scale
            nxt.append((a, b))
      frontier = nxt
    return dist

  def bounds(self) -> tuple[np.ndarray, np.ndarray]:
    """Low and high xy corners of the whole grid, border walls included."""
    h, w = self.walls.shape
    low = self.cell_center(0, 0) - self.scale / 2
    high = self.cell_center(h - 1, w - 1) + self.scale / 2
    return low, high

  # -- wall geoms -----------------------------------------------------------

  @functools.cached_property
  def wall_boxes(self) -> np.ndarray:
    """[K, 4] (cx, cy, hx, hy): wall cells merged into disjoint rectangles.

    Fewer boxes mean fewer collision pairs in MJX, which checks every pair.
    """
    h, w = self.walls.shape
    todo = self.walls.copy()
    boxes = []
    for i in range(h):
      for j in range(w):
        if not todo[i, j]:
          continue
        j_end = j
        while j_end + 1 < w and todo[i, j_end + 1]:
          j_end += 1
        i_end = i
        while i_end + 1 < h and todo[i_end + 1, j:j_end + 1].all():
          i_end += 1
        todo[i:i_end + 1, j:j_end + 1] = False
        lo = self.cell_center(i, j) - self.scale / 2
        hi = self.cell_center(i_end, j_end) + self.scale / 2
        boxes.append(np.concatenate([(lo + hi) / 2, (hi - lo) / 2]))
    return np.array(boxes)

  def wall_geoms_xml(self, attrs: str = '') -> str:
    """MJCF <geom> lines (worldbody children) for the merged wall boxes."""
    half_z = self.height / 2
    return '\n'.join(
        f'    <geom name="wall{k}" type="box" pos="{cx:g} {cy:g} {half_z:g}" '
        f'size="{hx:g} {hy:g} {half_z:g}" {attrs}/>'
        for k, (cx, cy, hx, hy) in enumerate(self.wall_boxes))

  # -- free space -----------------------------------------------------------

  def is_free(self, xy: jax.Array, radius: float = 0.0) -> jax.Array:
    """Whether the square of half-size `radius` around each point is wall-free.

    Args:
      xy: [..., 2] world positions.
      radius: agent half-extent; must be below s/2 so that the square spans at
        most 2 x 2 cells, all of which contain one of its corners.

    Returns:
      [...] bool.
    """
    if not 0.0 <= radius < self.scale / 2:
      raise ValueError(f'radius {radius} must be in [0, {self.scale / 2})')
    offsets = jp.array([[-1, -1], [-1, 1], [1, -1], [1, 1]]) * radius
    corners = xy[..., None, :] + offsets  # [..., 4, 2]
    return jp.all(self._cell_free(corners), axis=-1)

  def _cell_free(self, xy: jax.Array) -> jax.Array:
    h, w = self.walls.shape
    i_r, j_r = self.robot_cell
    j = jp.floor(xy[..., 0] / self.scale + 0.5).astype(jp.int32) + j_r
    i = jp.floor(xy[..., 1] / self.scale + 0.5).astype(jp.int32) + i_r
    inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
    free = ~jp.asarray(self.walls)[jp.clip(i, 0, h - 1), jp.clip(j, 0, w - 1)]
    return inside & free

  def free_rects(self, radius: float = 0.0) -> np.ndarray:
    """[N, 4] (x_lo, y_lo, x_hi, y_hi): an exact partition of the free region.

    Each free cell is cut into 3 x 3 pieces by lines `radius` inside its sides;
    a side strip is feasible iff the neighbour across that side is free, a
    corner piece iff the three neighbours at that corner are. Zero-area pieces
    are dropped.
    """
    s, r = self.scale, radius
    wall = np.pad(self.walls, 1, constant_values=True)
    bands = {-1: (-s / 2, -s / 2 + r), 0: (-s / 2 + r, s / 2 - r),
             1: (s / 2 - r, s / 2)}
    rects = []
    for i, j in zip(*np.nonzero(~self.walls)):
      cx, cy = self.cell_center(i, j)
      for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
          need = {(di, 0), (0, dj), (di, dj)} - {(0, 0)}
          if any(wall[i + 1 + a, j + 1 + b] for a, b in need):
            continue
          (x0, x1), (y0, y1) = bands[dj], bands[di]
          if x1 - x0 > 1e-9 and y1 - y0 > 1e-9:
            rects.append((cx + x0, cy + y0, cx + x1, cy + y1))
    return np.array(rects)

  def sample_free(self, key: jax.Array, num: int,
                  radius: float = 0.0) -> jax.Array:
    """[num, 2] points uniform over the free region eroded by `radius`."""
    rects = jp.asarray(self.free_rects(radius), jp.float32)
    area = (rects[:, 2] - rects[:, 0]) * (rects[:, 3] - rects[:, 1])
    pick_key, pos_key = jax.random.split(key)
    idx = jax.random.choice(pick_key, rects.shape[0], (num,),
                            p=area / area.sum())
    u = jax.random.uniform(pos_key, (num, 2))
    lo, hi = rects[idx, :2], rects[idx, 2:]
    return lo + u * (hi - lo)

  def eval_grid(self, res: int = 2) -> np.ndarray:
    """[F * 4^res, 2] coverage goals: a 2^res x 2^res grid in each free cell.

    Points sit at the centres of the sub-cells (spacing s / 2^res).
    """
    n = 2 ** res
    offs = ((np.arange(n) + 0.5) / n - 0.5) * self.scale
    ox, oy = np.meshgrid(offs, offs, indexing='ij')
    grid = np.stack([ox.ravel(), oy.ravel()], -1)
    return (self.free_cells[:, None, :] + grid[None]).reshape(-1, 2).astype(
        np.float32)


def _find(structure: tuple[tuple, ...], mark: str) -> tuple[int, int]:
  for i, row in enumerate(structure):
    for j, c in enumerate(row):
      if c == mark:
        return i, j
  raise ValueError(f'layout has no {mark!r} cell')


def u_maze() -> Maze:
  return Maze(U_MAZE, scale=2.0)


def g_maze() -> Maze:
  return Maze(G_MAZE, scale=2.0)


def multi_path() -> Maze:
  return Maze(MULTI_PATH, scale=2.0)


def four_rooms() -> Maze:
  return Maze(FOUR_ROOMS, scale=1.0)


LAYOUTS = {'u_maze': u_maze, 'g_maze': g_maze, 'multi_path': multi_path,
           'four_rooms': four_rooms}


# rllab's ids 8-10 (SNN4HRL's Mazes 1-3, inferred): the U-maze flipped
# north-south (r and g swapped), east-west (the corridor on the left) and both.
U_MAZE_REFLECTED = (
    (1, 1, 1, 1, 1),
    (1, G, 0, 0, 1),
    (1, 1, 1, 0, 1),
    (1, R, 0, 0, 1),
    (1, 1, 1, 1, 1),
)

U_MAZE_MIRRORED = (
    (1, 1, 1, 1, 1),
    (1, 0, 0, R, 1),
    (1, 0, 1, 1, 1),
    (1, 0, 0, G, 1),
    (1, 1, 1, 1, 1),
)

U_MAZE_MIRRORED_REFLECTED = (
    (1, 1, 1, 1, 1),
    (1, 0, 0, G, 1),
    (1, 0, 1, 1, 1),
    (1, 0, 0, R, 1),
    (1, 1, 1, 1, 1),
)


def u_maze_reflected() -> Maze:
  """rllab id 8: the goal south of the start."""
  return Maze(U_MAZE_REFLECTED, scale=2.0)


def u_maze_mirrored() -> Maze:
  """rllab id 9: the corridor west of the start."""
  return Maze(U_MAZE_MIRRORED, scale=2.0)


def u_maze_mirrored_reflected() -> Maze:
  """rllab id 10: id 9 with r and g swapped."""
  return Maze(U_MAZE_MIRRORED_REFLECTED, scale=2.0)


LAYOUTS['u_maze_reflected'] = u_maze_reflected
LAYOUTS['u_maze_mirrored'] = u_maze_mirrored
LAYOUTS['u_maze_mirrored_reflected'] = u_maze_mirrored_reflected
