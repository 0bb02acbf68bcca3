"""XLA flags that keep CPU runs from deadlocking, set before JAX starts.

jaxlib 0.10's CPU runtime can hang a program that holds two batched
Cholesky factorisations (MJX's Newton solver under `vmap`, e.g. a sweep of
the rejection oracle): XLA runs the two LAPACK calls at once on its intra-op
pool, and each waits for batch tasks queued behind the other on that same
pool, with every core idle. The concurrency-optimised scheduler orders the
program so that such independent calls overlap; with it off the hang did
not recur (docs/lab_notes.md, session 18). The flag only touches CPU
compiles, so GPU programs are unchanged.
"""

from __future__ import annotations

import os
from typing import MutableMapping

CPU_DEADLOCK_FLAG = 'xla_cpu_enable_concurrency_optimized_scheduler'


def avoid_cpu_deadlock(environ: MutableMapping[str, str] | None = None) -> bool:
  """Turns the CPU concurrency-optimised scheduler off in $XLA_FLAGS.

  XLA reads $XLA_FLAGS once, when JAX first starts a backend, so call this
  before any computation (importing jax is fine). A flag the user already
  set, to either value, is left alone.

  Args:
    environ: the environment to edit (default os.environ).

  Returns:
    Whether the flag was added.
  """
  environ = os.environ if environ is None else environ
  flags = environ.get('XLA_FLAGS', '')
  if CPU_DEADLOCK_FLAG in flags:
    return False
  environ['XLA_FLAGS'] = f'{flags} --{CPU_DEADLOCK_FLAG}=false'.strip()
  return True
