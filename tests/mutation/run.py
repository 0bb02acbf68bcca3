"""Mutation check: applies each one-line bug of tests/mutation/mutants.py to
a copy of the repository and runs the tests that must catch it.

  python tests/mutation/run.py            # every mutant
  python tests/mutation/run.py --list     # names, methods and tests
  python tests/mutation/run.py --only ppo_min_to_max --only gae_lambda_dropped
  python tests/mutation/run.py --baseline # the listed tests pass unmutated

The working tree is never modified: the repository's files (tracked and
untracked, not ignored) are copied once into a temporary folder, and each
mutant is applied there and reverted in a `finally`. A mutant is caught
when its tests fail (pytest exit status 1). Exit status: 0 when every
mutant tried was caught (and, with --baseline, the unmutated tests pass).
It runs outside the default suite: pytest collects only test_*.py files.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent.parent
sys.path.insert(0, str(HERE))

from mutants import MUTANTS  # pylint: disable=g-import-not-at-top,wrong-import-position


def _copy_repo(dst: pathlib.Path) -> None:
  files = subprocess.run(
      ['git', 'ls-files', '--cached', '--others', '--exclude-standard', '-z'],
      cwd=REPO, check=True, capture_output=True).stdout.decode().split('\0')
  for rel in filter(None, files):
    src = REPO / rel
    if src.is_file():
      target = dst / rel
      target.parent.mkdir(parents=True, exist_ok=True)
      shutil.copy2(src, target)


def _check(mutant, root: pathlib.Path) -> str:
  """The file's text, after checking the original occurs exactly once."""
  text = (root / mutant.path).read_text()
  count = text.count(mutant.original)
  if count != 1:
    raise SystemExit(f'{mutant.name}: {mutant.original!r} occurs {count} '
                     f'times in {mutant.path}')
  return text


def _pytest(root: pathlib.Path, tests, timeout: float) -> int:
  env = dict(os.environ, PYTHONPATH=str(root))
  env.pop('PYTEST_XDIST_TESTRUNUID', None)
  cmd = [sys.executable, '-m', 'pytest', '-q', '-n', '0', '-x',
         '-p', 'no:cacheprovider', *tests]
  try:
    return subprocess.run(cmd, cwd=root, env=env, capture_output=True,
                          timeout=timeout).returncode
  except subprocess.TimeoutExpired:
    return -1


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument('--list', action='store_true',
                      help='list the mutants and exit')
  parser.add_argument('--only', action='append', default=[], metavar='NAME',
                      help='run only this mutant (repeatable)')
  parser.add_argument('--baseline', action='store_true',
                      help='first check that the listed tests pass unmutated')
  parser.add_argument('--timeout', type=float, default=600.0,
                      help='seconds per mutant run')
  args = parser.parse_args(argv)

  chosen = list(MUTANTS)
  if args.only:
    names = {m.name for m in MUTANTS}
    unknown = sorted(set(args.only) - names)
    if unknown:
      parser.error(f'unknown mutants: {", ".join(unknown)}')
    chosen = [m for m in MUTANTS if m.name in args.only]
  if args.list:
    for m in chosen:
      print(f'{m.name:42s} {m.method:22s} {m.path}')
      for t in m.tests:
        print(f'{"":42s} {t}')
    return 0

  start = time.monotonic()
  with tempfile.TemporaryDirectory(prefix='mjx_scales_mutation_') as tmp:
    root = pathlib.Path(tmp)
    _copy_repo(root)
    for m in chosen:
      _check(m, root)
    status = 0
    if args.baseline:
      tests = sorted({t for m in chosen for t in m.tests})
      code = _pytest(root, tests, args.timeout * 4)
      print(f'baseline: {len(tests)} tests, pytest exit {code}', flush=True)
      if code != 0:
        return 1
    caught, missed = 0, []
    for i, m in enumerate(chosen, 1):
      path = root / m.path
      text = _check(m, root)
      t0 = time.monotonic()
      try:
        path.write_text(text.replace(m.original, m.replacement))
        code = _pytest(root, m.tests, args.timeout)
      finally:
        path.write_text(text)
      verdict = {1: 'caught', 0: 'MISSED', -1: 'TIMEOUT'}.get(
          code, f'ERROR (pytest exit {code})')
      if code == 1:
        caught += 1
      else:
        missed.append(m.name)
      print(f'[{i}/{len(chosen)}] {m.name:42s} {verdict:8s} '
            f'{time.monotonic() - t0:5.1f} s', flush=True)
    wall = time.monotonic() - start
    print(f'caught {caught} / {len(chosen)} in {wall:.0f} s'
          + (f'; not caught: {", ".join(missed)}' if missed else ''))
    if missed:
      status = 1
  return status


if __name__ == '__main__':
  sys.exit(main())
