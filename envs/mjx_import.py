"""Imports MJX without its notice about the optional Warp backend.

`import mujoco.mjx` tries NVIDIA Warp (MJX's `impl='warp'` backend) and,
where Warp is not installed, prints "Failed to import warp: ..." and
"Failed to import mujoco_warp: ..." on stdout. These envs use MJX's JAX
backend only, so both lines are expected and carry nothing; they are
dropped here, and anything else the import prints goes through. Importing
this module first (envs/__init__.py does) makes every later
`from mujoco import mjx` silent.

`unbiased_segment_points()` (below) is a context for checking MJX against
MuJoCo C: within it, MJX's closest points on segments lose their 1e-6
regulariser, which otherwise parts the ring's capsule contacts from C's by
1e-6. Outside it MJX runs as released: nothing here changes its numerics.
"""

from __future__ import annotations

import contextlib
import io
import sys

_WARP_NOTICES = ('Failed to import warp:', 'Failed to import mujoco_warp:')


def import_mjx():
  """mujoco.mjx, imported with the Warp notices filtered out of stdout."""
  if 'mujoco.mjx' not in sys.modules:
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
      import mujoco.mjx  # pylint: disable=g-import-not-at-top,unused-import
    for line in printed.getvalue().splitlines(True):
      if not line.startswith(_WARP_NOTICES):
        sys.stdout.write(line)
  return sys.modules['mujoco.mjx']


import_mjx()



# MJX's closest points on segments divide by a biased square: the line-line
# parameter of two segments (capsule-capsule contacts, capsule-box and
# convex edges) by `1 - cos^2 + 1e-6`, a relative error of 1e-6 at any
# angle; a point's parameter on a segment (sphere-capsule, a sphere beyond a
# box face's edge) by `|b - a|^2 + 1e-6`, 1e-6 of a 1-unit edge. On the
# ring's rim capsules against the peg this moved contact points and normals
# by ~1e-7 of the ring's size and the arm's joint speeds by 1.5e-6 over 100
# float64 steps against MuJoCo C (the key's spheres by a lock box's edge by
# 3e-6); unbiased, the two agree to 1e-13. MJX's guards stay only where
# they are needed: parallel segments (1 - cos^2 <= 1e-12) and zero length.


def _exact_segment_point(a, b, pt):
  """MJX's `closest_segment_point` without the 1e-6 bias."""
  jp = sys.modules['jax.numpy']
  ab = b - a
  length2 = jp.dot(ab, ab)
  t = jp.dot(pt - a, ab) / jp.where(length2 > 0, length2, 1e-6)
  return a + jp.clip(t, 0.0, 1.0) * ab


def _exact_segment_points(a0, a1, b0, b1):
  """MJX's `closest_segment_to_segment_points` without the 1e-6 bias."""
  from mujoco.mjx._src import math  # pylint: disable=g-import-not-at-top
  jp = sys.modules['jax.numpy']
  dir_a, len_a = math.normalize_with_norm(a1 - a0)
  dir_b, len_b = math.normalize_with_norm(b1 - b0)
  half_a, half_b = len_a * 0.5, len_b * 0.5
  mid_a, mid_b = a0 + dir_a * half_a, b0 + dir_b * half_b
  trans = mid_a - mid_b
  cos = dir_a.dot(dir_b)
  along_a, along_b = dir_a.dot(trans), dir_b.dot(trans)
  denom = 1 - cos * cos
  denom = jp.where(denom > 1e-12, denom, denom + 1e-6)
  t_a = (-along_a + cos * along_b) / denom
  t_b = along_b + t_a * cos
  best_a = mid_a + dir_a * jp.clip(t_a, -half_a, half_a)
  best_b = mid_b + dir_b * jp.clip(t_b, -half_b, half_b)
  # Both clipped to end points: the better of the two one-sided fixes, as
  # MJX does.
  new_a, d1 = math.closest_segment_point_and_dist(a0, a1, best_b)
  new_b, d2 = math.closest_segment_point_and_dist(b0, b1, best_a)
  return (jp.where(d1 < d2, new_a, best_a), jp.where(d1 < d2, best_b, new_b))


_EXACT = {'closest_segment_point': _exact_segment_point,
          'closest_segment_to_segment_points': _exact_segment_points}
# MJX's own functions while the unbiased ones stand in (tests compare them).
MJX_SEGMENT_FUNCTIONS: dict = {}


@contextlib.contextmanager
def unbiased_segment_points():
  """Within: MJX's colliders (which look the helpers up in
  `mujoco.mjx._src.math` as they trace) use the unbiased closest points.

  Only programs traced inside see them. Yields True if both stand in; a
  release of MJX that computes them otherwise is left as it is (False).
  """
  import inspect  # pylint: disable=g-import-not-at-top
  import jax.numpy  # noqa: F401  pylint: disable=g-import-not-at-top,unused-import
  from mujoco.mjx._src import math  # pylint: disable=g-import-not-at-top
  replaced = {}
  for name, exact in _EXACT.items():
    current = getattr(math, name)
    if '+ 1e-6)' in inspect.getsource(current):
      replaced[name] = current
  try:
    for name, current in replaced.items():
      MJX_SEGMENT_FUNCTIONS[name] = current
      setattr(math, name, _EXACT[name])
    yield len(replaced) == len(_EXACT)
  finally:
    for name, current in replaced.items():
      setattr(math, name, current)
      MJX_SEGMENT_FUNCTIONS.pop(name, None)
