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

XLA aborts on a flag it does not know, so each is set only on the jaxlib
versions it was checked on (`HANG_SEEN_ON`, `FUSION_FLAG_CHECKED_ON`), and
the deadlock flag only where JAX will compile for the CPU. On any other
jaxlib both are left out: check for the hang there (tests/
test_xla_workarounds.py has the program that showed it) before adding a
version.
"""

from __future__ import annotations

import importlib.metadata
import os
from typing import MutableMapping

CPU_DEADLOCK_FLAG = 'xla_cpu_enable_concurrency_optimized_scheduler'
CPU_FUSION_EMITTERS_FLAG = 'xla_cpu_use_fusion_emitters'
# The jaxlib versions the batched-Cholesky hang was seen (and the flag
# checked) on.
HANG_SEEN_ON = ('0.10.2',)
FUSION_FLAG_CHECKED_ON = ('0.10.2',)
# Packages with which JAX picks an accelerator when JAX_PLATFORMS is unset.
_ACCELERATOR_PLUGINS = ('jax-cuda12-plugin', 'jax-cuda13-plugin',
                        'jax-rocm60-plugin', 'jax-rocm7-plugin', 'libtpu')


def jaxlib_version() -> str | None:
  try:
    return importlib.metadata.version('jaxlib')
  except importlib.metadata.PackageNotFoundError:
    return None


def compiles_for_cpu(environ: MutableMapping[str, str] | None = None) -> bool:
  """Whether JAX's default backend will be the CPU: JAX_PLATFORMS names it
  first, or is unset with no accelerator plugin installed."""
  environ = os.environ if environ is None else environ
  platforms = environ.get('JAX_PLATFORMS', '').strip()
  if platforms:
    return platforms.split(',')[0].strip() == 'cpu'
  for name in _ACCELERATOR_PLUGINS:
    try:
      importlib.metadata.version(name)
      return False
    except importlib.metadata.PackageNotFoundError:
      pass
  return True


def _turn_off(flag: str, environ: MutableMapping[str, str] | None) -> bool:
  environ = os.environ if environ is None else environ
  flags = environ.get('XLA_FLAGS', '')
  if flag in flags:
    return False
  environ['XLA_FLAGS'] = f'{flags} --{flag}=false'.strip()
  return True


def avoid_cpu_deadlock(environ: MutableMapping[str, str] | None = None,
                       version: str | None = None) -> bool:
  """Turns the CPU concurrency-optimised scheduler off in $XLA_FLAGS, on a
  jaxlib of `HANG_SEEN_ON` compiling for the CPU.

  XLA reads $XLA_FLAGS once, when JAX first starts a backend, so call this
  before any computation (importing jax is fine). A flag the user already
  set, to either value, is left alone.

  Args:
    environ: the environment to read and edit (default os.environ).
    version: the jaxlib version (default: the installed one).

  Returns:
    Whether the flag was added.
  """
  version = jaxlib_version() if version is None else version
  if version not in HANG_SEEN_ON or not compiles_for_cpu(environ):
    return False
  return _turn_off(CPU_DEADLOCK_FLAG, environ)


def compile_fast_on_cpu(environ: MutableMapping[str, str] | None = None,
                        version: str | None = None) -> bool:
  """Turns XLA's CPU fusion emitters off in $XLA_FLAGS, for a process that
  compiles far more than it runs, on a jaxlib of `FUSION_FLAG_CHECKED_ON`;
  as `avoid_cpu_deadlock`, before any computation, keeping a value the user
  set."""
  version = jaxlib_version() if version is None else version
  if version not in FUSION_FLAG_CHECKED_ON:
    return False
  return _turn_off(CPU_FUSION_EMITTERS_FLAG, environ)

