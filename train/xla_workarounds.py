"""XLA flags for CPU runs, set in $XLA_FLAGS before JAX starts a backend.

Each only touches CPU compiles (GPU programs are unchanged):

- `avoid_cpu_deadlock` (the launcher, the benchmarks and the tests):
  jaxlib 0.10's CPU runtime can hang a program that holds two batched
  Cholesky factorisations (MJX's Newton solver under `vmap`, e.g. a sweep
  of the rejection oracle): XLA runs the two LAPACK calls at once on its
  intra-op pool, and each waits for batch tasks queued behind the other on
  that same pool, with every core idle. The concurrency-optimised scheduler
  orders the program so that such independent calls overlap; with it off
  the hang did not recur (docs/experiment_log.md, 2026-12-17).
- `compile_fast_on_cpu` (the tests, which compile far more than they run):
  XLA's CPU fusion emitters spend most of an MJX program's compile time
  when XLA's slow passes are off; without them those programs compiled
  2-4x faster, but optimised programs ran up to 24 % slower
  (docs/experiment_log.md, 2026-12-17), so the launcher keeps them.
"""

from __future__ import annotations

import os
from typing import MutableMapping

CPU_DEADLOCK_FLAG = 'xla_cpu_enable_concurrency_optimized_scheduler'
CPU_FUSION_EMITTERS_FLAG = 'xla_cpu_use_fusion_emitters'


def _turn_off(flag: str, environ: MutableMapping[str, str] | None) -> bool:
  environ = os.environ if environ is None else environ
  flags = environ.get('XLA_FLAGS', '')
  if flag in flags:
    return False
  environ['XLA_FLAGS'] = f'{flags} --{flag}=false'.strip()
  return True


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
  return _turn_off(CPU_DEADLOCK_FLAG, environ)


def compile_fast_on_cpu(environ: MutableMapping[str, str] | None = None) -> bool:
  """Turns XLA's CPU fusion emitters off in $XLA_FLAGS, for a process that
  compiles far more than it runs; as `avoid_cpu_deadlock`, before any
  computation, keeping a value the user set."""
  return _turn_off(CPU_FUSION_EMITTERS_FLAG, environ)

