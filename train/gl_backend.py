"""Which OpenGL MuJoCo's renderer uses headless: EGL, else OSMesa.

MuJoCo reads MUJOCO_GL once, when it is first imported, so the choice is
made before that: `choose()` keeps a MUJOCO_GL the user set, and otherwise
picks EGL (Mesa's libegl-mesa0 on a CPU machine, the NVIDIA driver's EGL on
a GPU one) where libEGL is installed, else OSMesa (libosmesa6) where it is.
`unavailable()` then says why no renderer can be made, if none can.
"""

from __future__ import annotations

import ctypes.util
import os
import sys

# A backend's libraries: libEGL (glvnd's dispatcher) works only with a
# vendor behind it, Mesa's or NVIDIA's.
_LIBRARIES = {'egl': (('EGL',), ('EGL_mesa', 'EGL_nvidia')),
              'osmesa': (('OSMesa',), ('OSMesa',))}


def choose() -> str | None:
  """Sets MUJOCO_GL, unless set already or MuJoCo is imported; returns it."""
  if 'MUJOCO_GL' in os.environ or 'mujoco' in sys.modules:
    return os.environ.get('MUJOCO_GL')
  for backend, (needed, vendors) in _LIBRARIES.items():
    if (all(map(ctypes.util.find_library, needed))
        and any(map(ctypes.util.find_library, vendors))):
      os.environ['MUJOCO_GL'] = backend
      return backend
  # Neither is installed: EGL is what `unavailable` then reports missing.
  os.environ['MUJOCO_GL'] = 'egl'
  return 'egl'


_REASON: list[str | None] = []


def unavailable() -> str | None:
  """None if a MuJoCo renderer can be made here, else why not (one line)."""
  if _REASON:
    return _REASON[0]
  choose()
  import mujoco  # pylint: disable=import-outside-toplevel
  backend = os.environ.get('MUJOCO_GL', '(unset)')
  try:
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><geom size="1"/></worldbody></mujoco>')
    renderer = mujoco.Renderer(model, 16, 16)
    renderer.close()
    reason = None
  except Exception as e:  # pylint: disable=broad-except
    reason = (f'no OpenGL for MuJoCo (MUJOCO_GL={backend}): '
              f'{type(e).__name__}: {" ".join(str(e).split())[:200]}; on '
              'Debian install libegl-mesa0 (EGL) or libosmesa6 (then '
              'MUJOCO_GL=osmesa), on a GPU machine the NVIDIA driver\'s EGL')
  _REASON.append(reason)
  return reason
