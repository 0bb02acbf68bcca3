"""The live progress line: rewritten in place on a TTY, plain lines in logs."""

from __future__ import annotations

import sys
from typing import TextIO


def si(x: float) -> str:
  """12345678 -> '12.3M'."""
  for unit, scale in (('G', 1e9), ('M', 1e6), ('k', 1e3)):
    if abs(x) >= scale:
      return f'{x / scale:.3g}{unit}'
  return f'{x:.3g}'


def duration(seconds: float) -> str:
  seconds = int(round(max(seconds, 0)))
  h, rest = divmod(seconds, 3600)
  m, s = divmod(rest, 60)
  return f'{h}:{m:02d}:{s:02d}' if h else f'{m}:{s:02d}'


class Progress:
  """Shows iteration/total, env steps, steps/s, the task metric and the ETA.

  Args:
    name: shown first (the preset).
    total: the last iteration of the run.
    every: without a TTY, print one line every `every` iterations (and the
      first and last); on a TTY the line is redrawn every iteration.
    out: the stream; stdout by default.
    seeds: how many seeds the program runs; with more than one, env steps
      read per seed ("750k x 2 seeds") and steps/s counts every seed's.
  """

  def __init__(self, name: str, total: int, every: int,
               out: TextIO | None = None, seeds: int = 1):
    self._name = name
    self._per_seed = f' x {seeds} seeds' if seeds > 1 else ''
    self._total = total
    self._every = max(1, every)
    self._out = out or sys.stdout
    self._tty = bool(getattr(self._out, 'isatty', lambda: False)())
    self._dirty = False

  def update(self, iteration: int, first: int, env_steps: float,
             steps_per_s: float, metric: str, value: float | None,
             eta_s: float | None) -> None:
    """Shows the state after `iteration`; `first` is this launch's first."""
    shown = '-' if value is None else f'{value:.4g}'
    eta = '?' if eta_s is None else duration(eta_s)
    line = (f'[{self._name}] it {iteration}/{self._total}  '
            f'env steps {si(env_steps)}{self._per_seed}  '
            f'{si(steps_per_s)} steps/s  '
            f'{metric} {shown}  ETA {eta}')
    if self._tty:
      self._out.write('\r' + line + '\x1b[K')
      self._dirty = True
      self._out.flush()
    elif (iteration == first or iteration == self._total
          or iteration % self._every == 0):
      self.message(line)

  def message(self, text: str) -> None:
    """Prints a line of its own, below the live line."""
    if self._dirty:
      self._out.write('\n')
      self._dirty = False
    self._out.write(text + '\n')
    self._out.flush()

  def close(self) -> None:
    if self._dirty:
      self._out.write('\n')
      self._dirty = False
    self._out.flush()
