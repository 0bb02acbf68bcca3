"""SIGTERM and SIGINT as a stop request that no moment can lose.

A handler that raises KeyboardInterrupt loses the signal whenever it fires
inside code that swallows exceptions: a garbage-collection callback (JAX
registers some) reports the exception as unraisable and goes on. So the
handler first records the request, and the launcher checks the record at
every safe point: before and after each compile, and at the top of every
outer iteration.

Until the run folder is first written (`defer`), the handler also raises,
so that a long trace stops at once where it can (but never inside a gc
callback, which would only print the exception); from then on it only
records, and the loop stops at the next iteration boundary with the last
iteration checkpointed, never in the middle of a write.

Entry points install the handlers before their heavy imports (importing
JAX runs gc callbacks too); a later `install` keeps what was recorded.
"""

from __future__ import annotations

import gc
import signal
from typing import Any

_SIGNALS = (signal.SIGTERM, signal.SIGINT)
_requested: list[int] = []
_raise = [False]
_previous: dict[int, Any] = {}


def _in_gc_callback(frame) -> bool:
  codes = {getattr(cb, '__code__', None) for cb in gc.callbacks}
  while frame is not None:
    if frame.f_code in codes:
      return True
    frame = frame.f_back
  return False


def _handler(signum, frame):
  _requested.append(signum)
  if _raise[0] and not _in_gc_callback(frame):
    raise KeyboardInterrupt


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
  _raise[0] = True
  return True


def restore() -> None:
  """Puts back the handlers `install` replaced."""
  for sig, previous in list(_previous.items()):
    try:
      signal.signal(sig, previous)
    except ValueError:
      return
    del _previous[sig]
  _raise[0] = False


def requested() -> bool:
  """Whether a stop was asked for since `install`."""
  return bool(_requested)


def check() -> None:
  """Raises KeyboardInterrupt if a stop was asked for (a safe point)."""
  if _requested:
    raise KeyboardInterrupt


def defer() -> None:
  """From now on a signal only records the request (see the module doc);
  raises KeyboardInterrupt first if one is already recorded."""
  _raise[0] = False
  check()
