"""Rewrites the golden records of tests/test_golden.py.

  python -m tests.golden.update                  # configs, then every preset's first iteration
  python -m tests.golden.update --configs        # configs.json only (seconds)
  python -m tests.golden.update --only point_ppo --only uniform_gmaze
  python -m tests.golden.update --missing        # first iterations not yet recorded

Regenerate only when a change is meant to alter results (and say so in its
commit), or to record them on another host kind from an unchanged tree:
the records exist to show that a refactor alters nothing.

Each preset's first iteration runs in a fresh process, one at a time, under
the XLA settings of tests/conftest.py, and is written as soon as it is
done, so a long regeneration can be stopped and continued with --missing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from tests.golden import harness


def _child(name: str) -> None:
  # As tests/conftest.py, before JAX starts a backend.
  from train import gl_backend, xla_workarounds  # pylint: disable=import-outside-toplevel
  gl_backend.choose()
  xla_workarounds.avoid_cpu_deadlock()
  xla_workarounds.compile_fast_on_cpu()
  print(json.dumps(harness.first_iteration(name)))


def _configs() -> None:
  harness.write(harness.CONFIGS, {name: harness.resolved_config(name)
                                  for name in harness.preset_names()})
  print(f'wrote {harness.CONFIGS}')


def _first_iterations(names: list[str], timeout: float, cache: str) -> int:
  env = dict(os.environ, MJX_SCALES_JAX_CACHE=cache)
  failed = 0
  for name in names:
    start = time.monotonic()
    try:
      proc = subprocess.run(
          [sys.executable, '-m', 'tests.golden.update', '--child', name],
          capture_output=True, text=True, timeout=timeout, env=env,
          check=False)
    except subprocess.TimeoutExpired:
      print(f'{name}: timed out after {timeout:.0f} s', flush=True)
      failed += 1
      continue
    seconds = time.monotonic() - start
    if proc.returncode != 0:
      tail = proc.stderr.strip().splitlines()[-1:] or ['']
      print(f'{name}: failed ({tail[0]})', flush=True)
      failed += 1
      continue
    record = json.loads(proc.stdout.strip().splitlines()[-1])
    record['seconds'] = round(seconds, 1)
    golden = harness.read(harness.FIRST_ITERATION)
    golden['host'] = harness.host()
    golden.setdefault('presets', {})[name] = record
    harness.write(harness.FIRST_ITERATION, golden)
    print(f'{name}: {seconds:.0f} s', flush=True)
  return failed


def main(argv: list[str] | None = None) -> int:
  parser = argparse.ArgumentParser(prog='python -m tests.golden.update')
  parser.add_argument('--only', action='append', default=[],
                      help='first iteration of this preset only (repeatable)')
  parser.add_argument('--configs', action='store_true',
                      help='configs.json only')
  parser.add_argument('--missing', action='store_true',
                      help='first iterations not yet recorded')
  parser.add_argument('--timeout', type=float, default=900,
                      help='seconds per preset (default 900)')
  parser.add_argument('--child', help=argparse.SUPPRESS)
  args = parser.parse_args(argv)
  if args.child:
    _child(args.child)
    return 0
  names = harness.preset_names()
  unknown = sorted(set(args.only) - set(names))
  if unknown:
    parser.error(f'unknown preset(s): {", ".join(unknown)}')
  if not args.only:
    _configs()
    if args.configs:
      return 0
  golden = harness.read(harness.FIRST_ITERATION)
  todo = args.only or names
  if args.missing:
    todo = [n for n in todo if n not in golden.get('presets', {})]
  if golden.get('presets') and golden.get('host') != harness.host():
    if set(todo) != set(names):
      parser.error(f'the records were made on {golden.get("host")}, this '
                   f'host is {harness.host()}: one file holds one host\'s '
                   'records, so regenerate every preset here (no --only, '
                   'no --missing)')
    harness.write(harness.FIRST_ITERATION, {})
  with tempfile.TemporaryDirectory(prefix='golden_jax_cache_') as cache:
    failed = _first_iterations(todo, args.timeout, cache)
  return 1 if failed else 0


if __name__ == '__main__':
  sys.exit(main())
