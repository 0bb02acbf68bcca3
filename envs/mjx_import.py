"""Imports MJX without its notice about the optional Warp backend.

`import mujoco.mjx` tries NVIDIA Warp (MJX's `impl='warp'` backend) and,
where Warp is not installed, prints "Failed to import warp: ..." and
"Failed to import mujoco_warp: ..." on stdout. These envs use MJX's JAX
backend only, so both lines are expected and carry nothing; they are
dropped here, and anything else the import prints goes through. Importing
this module first (envs/__init__.py does) makes every later
`from mujoco import mjx` silent.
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
