"""SIGTERM and SIGINT as a stop request that no moment can lose.

A handler that raises KeyboardInterrupt loses the signal whenever it fires
inside code that swallows exceptions: a garbage-collection callback (JAX
keeps one, jax._src.lib._xla_gc_callback) reports the exception as
unraisable and goes on. Raised inside JAX's C++ callbacks (a trace, an
import of jaxlib), it also left processes that crashed (SIGSEGV) at exit.
So the handler only records the request, and the launcher checks the
record at every safe point: after loading the presets and building the
experiment, after each trace and compile, and at the top of every outer
iteration. Before the run folder is first written a request stops the
launch with nothing written; after, the loop stops at the next iteration
boundary with the last iteration checkpointed, never in the middle of a
write. (Python runs handlers between bytecodes only, so a request made
during an XLA compile is seen when the compile returns.)

Entry points install the handlers before their heavy imports; a later
`install` keeps what was recorded.
"""

from __future__ import annotations

import signal
from typing import Any

_SIGNALS = (signal.SIGTERM, signal.SIGINT)
_requested: list[int] = []
_previous: dict[int, Any] = {}


def _handler(signum, frame):
  del frame
  _requested.append(signum)


def install() -> bool:
  """Sets the handlers (the first thing a launcher does); False where
  signals cannot be set (not the main thread). Requests recorded by
  handlers still installed are kept."""
  if not _previous:
    _requested.clear()
  try:
    for sig in _SIGNALS:
      previous = signal.signal(sig, _handler)
      _previous.setdefault(sig, previous)
  except ValueError:
    return False
  return True


def restore() -> None:
  """Puts back the handlers `install` replaced."""
  for sig, previous in list(_previous.items()):
    try:
      signal.signal(sig, previous)
    except ValueError:
      return
    del _previous[sig]


def requested() -> bool:
  """Whether a stop was asked for since `install`."""
  return bool(_requested)


def check() -> None:
  """Raises KeyboardInterrupt if a stop was asked for (a safe point)."""
  if _requested:
    raise KeyboardInterrupt
