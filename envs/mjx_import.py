"""Imports MJX without its notice about the optional Warp backend.

`import mujoco.mjx` tries NVIDIA Warp (MJX's `impl='warp'` backend) and,
where Warp is not installed, prints "Failed to import warp: ..." and
"Failed to import mujoco_warp: ..." on stdout. These envs use MJX's JAX
backend only, so both lines are expected and carry nothing; they are
dropped here, and anything else the import prints goes through. Importing
this module first (envs/__init__.py does) makes every later
`from mujoco import mjx` silent.

It also puts unbiased closest points of two segments in the place of MJX's
(`exact_segment_points`, below): MJX's own are off by a relative 1e-6,
enough for the ring's capsule contacts to part from MuJoCo C's.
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


# MJX's closest points of two segments (capsule-capsule contacts, and the
# capsule-box and convex edge cases) divide the line-line parameter by
# `1 - cos^2 + 1e-6`: a relative error of 1e-6 in where the closest point
# lies along a segment at any angle, which no choice of length unit removes.
# On the ring's rim capsules against the peg that moved contact points and
# normals by ~1e-7 of the ring's size and the arm's joint speeds by 1.5e-6
# over 100 float64 steps against MuJoCo C; with exact parameters the two
# agree to 1e-13. The exact parameter is used wherever the segments are not
# parallel (1 - cos^2 > 1e-12) and not of zero length; there MJX's own
# guards stay.
_REGULARISED = 'denom + 1e-6'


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
  # MJX does (whose point-to-segment helper adds 1e-6 to |b - a|^2, in
  # squared model units: unbiased here too).
  def to_segment(a, b, pt):
    ab = b - a
    length2 = jp.dot(ab, ab)
    t = jp.dot(pt - a, ab) / jp.where(length2 > 0, length2, 1e-6)
    closest = a + jp.clip(t, 0.0, 1.0) * ab
    return closest, (pt - closest).dot(pt - closest)

  new_a, d1 = to_segment(a0, a1, best_b)
  new_b, d2 = to_segment(b0, b1, best_a)
  return (jp.where(d1 < d2, new_a, best_a), jp.where(d1 < d2, best_b, new_b))


def exact_segment_points() -> bool:
  """Puts `_exact_segment_points` in MJX's place where MJX still has the
  bias; True if it is in place."""
  import inspect  # pylint: disable=g-import-not-at-top
  import jax.numpy  # noqa: F401  pylint: disable=g-import-not-at-top,unused-import
  from mujoco.mjx._src import math  # pylint: disable=g-import-not-at-top
  global MJX_SEGMENT_POINTS
  current = math.closest_segment_to_segment_points
  if current is _exact_segment_points:
    return True
  if _REGULARISED not in inspect.getsource(current):
    return False  # a release that computes it otherwise: left as it is
  MJX_SEGMENT_POINTS = current
  math.closest_segment_to_segment_points = _exact_segment_points
  return True


# MJX's own function, where it was replaced (tests compare the two).
MJX_SEGMENT_POINTS = None


exact_segment_points()
