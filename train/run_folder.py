"""The run folder's layout, the checks made before touching it, and its lock.

  DIR/config.json      what was run: preset, config, seeds, launches
  DIR/metrics.jsonl    one line per outer iteration and seed
  DIR/timing.jsonl     one line per launch: init_s, compile_s, steady rate
  DIR/tb/              TensorBoard events (tb/seed_<s>/ for sweeps)
  DIR/checkpoints/     Orbax checkpoints of the full train state
  DIR/plots/           PNGs
  DIR/.initialising    only while a new run's first launch writes the folder

A new run creates `.initialising` before its first write and deletes it
once checkpoint 0 is on disk, so a kill at any moment leaves either a folder
`--resume` continues or one a new run may take (`check_new` accepts a folder
holding nothing but the marked leftovers, and `begin_new` clears them).
"""

from __future__ import annotations

import contextlib
import datetime
import importlib.metadata
import json
import os
import pathlib
import platform
import shutil
import subprocess
import sys
import tempfile
from typing import Any, Iterator

from train.errors import UsageError

CONFIG = 'config.json'
METRICS = 'metrics.jsonl'
TIMING = 'timing.jsonl'
TB = 'tb'
CHECKPOINTS = 'checkpoints'
PLOTS = 'plots'
INITIALISING = '.initialising'
# What a launch may have written before its first checkpoint.
_LEFTOVERS = (CONFIG, CONFIG + '.tmp', METRICS, TIMING, TB, CHECKPOINTS, PLOTS,
              INITIALISING)
# Longest file name and path most file systems take.
_NAME_MAX = 255
_PATH_MAX = 4000

_VERSIONED = ('jax', 'jaxlib', 'mujoco', 'mujoco-mjx', 'brax', 'flax', 'optax',
              'orbax-checkpoint', 'numpy', 'tensorboardX', 'mjx_scales')


def check_new(run_dir: pathlib.Path) -> None:
  """Refuses a folder a new run must not write into. Writes nothing.

  Raises:
    UsageError: `run_dir` is a file, or a folder that is not empty.
  """
  check_path(run_dir)
  if run_dir.exists() and not run_dir.is_dir():
    raise UsageError(f'--run-dir {run_dir} exists and is not a folder')
  if (run_dir.is_dir() and any(run_dir.iterdir())
      and not _uninitialised(run_dir)):
    raise UsageError(f'run folder {run_dir} already exists and is not empty; '
                     f'pass --resume {run_dir} to continue it, or choose a new '
                     '--run-dir')


def check_path(run_dir: pathlib.Path, flag: str = '--run-dir') -> None:
  """Refuses a path a run folder cannot be made at. Leaves no trace.

  Raises:
    UsageError: the path is too long, lies under a file, or its nearest
      existing folder does not let us create folders in it.
  """
  text = os.fspath(run_dir)
  if not text:
    raise UsageError(f'{flag} is empty')
  absolute = pathlib.Path(os.path.abspath(text))
  if len(os.fsencode(absolute)) > _PATH_MAX:
    raise UsageError(f'{flag} is {len(os.fsencode(absolute))} bytes long, '
                     f'more than the {_PATH_MAX} file systems take')
  for part in absolute.parts:
    if len(os.fsencode(part)) > _NAME_MAX:
      raise UsageError(f'{flag} has a name of {len(os.fsencode(part))} bytes '
                       f'({part[:20]}...), more than the {_NAME_MAX} file '
                       'systems take')
  existing = absolute
  while not existing.exists():
    existing = existing.parent
  if not existing.is_dir():
    raise UsageError(f'{flag} {run_dir} lies under {existing}, which is a '
                     'file')
  if existing == absolute:
    if not os.access(existing, os.W_OK | os.X_OK):
      raise UsageError(f'{flag} {run_dir} is not writable')
    return
  # Try it: access() says yes to root on read-only or virtual file systems
  # (/proc, /sys); a folder made and removed leaves nothing behind.
  try:
    os.rmdir(tempfile.mkdtemp(prefix='.mjx_scales_probe_', dir=existing))
  except OSError as e:
    raise UsageError(f'{flag} {run_dir} cannot be created: {existing} does '
                     f'not take new folders ({e.strerror or e})') from None


def _uninitialised(run_dir: pathlib.Path) -> bool:
  """The folder holds only what a first launch killed before its first
  checkpoint left, marker included."""
  names = {p.name for p in run_dir.iterdir()}
  return INITIALISING in names and names <= set(_LEFTOVERS)


def begin_new(run_dir: pathlib.Path) -> None:
  """Marks the (locked, `check_new`ed) folder as being initialised, then
  clears what an earlier, killed first launch left in it."""
  marker = run_dir / INITIALISING
  with open(marker, 'w') as f:
    f.write('a first launch is writing this folder; once it is gone the '
            'folder holds checkpoint 0\n')
    f.flush()
    os.fsync(f.fileno())
  _fsync_dir(run_dir)
  for name in _LEFTOVERS:
    path = run_dir / name
    if name == INITIALISING or not os.path.lexists(path):
      continue
    if path.is_dir() and not path.is_symlink():
      shutil.rmtree(path)
    else:
      path.unlink()


def end_new(run_dir: pathlib.Path) -> None:
  """The folder holds config.json and checkpoint 0: it is a run folder."""
  (run_dir / INITIALISING).unlink()
  _fsync_dir(run_dir)


def _fsync_dir(path: pathlib.Path) -> None:
  try:
    fd = os.open(path, os.O_RDONLY)
  except OSError:
    return
  try:
    os.fsync(fd)
  except OSError:
    pass
  finally:
    os.close(fd)


def read_config(run_dir: pathlib.Path, verb: str = 'resume'
                ) -> dict[str, Any]:
  """config.json of an existing run. Writes nothing.

  Args:
    run_dir: the run folder.
    verb: what the caller wants to do with it, for the error message.

  Raises:
    UsageError: no such folder, or no readable config.json in it.
  """
  if not run_dir.is_dir():
    raise UsageError(f'cannot {verb} {run_dir}: no such folder')
  if (run_dir / INITIALISING).exists():
    raise UsageError(f'cannot {verb} {run_dir}: its first launch stopped '
                     'before checkpoint 0; start it afresh with --run-dir '
                     f'{run_dir} (it takes the folder)')
  path = run_dir / CONFIG
  if not path.is_file():
    raise UsageError(f'cannot {verb} {run_dir}: it has no {CONFIG}, so it is '
                     'not a run folder')
  try:
    record = json.loads(path.read_text())
    if not isinstance(record, dict) or 'preset' not in record:
      raise ValueError('not a run record')
  except (OSError, ValueError) as e:
    raise UsageError(f'cannot {verb} {run_dir}: {CONFIG} is unreadable '
                     f'({_one_line(e)})') from None
  problem = record_problem(record)
  if problem:
    raise UsageError(f'cannot {verb} {run_dir}: {CONFIG} is invalid: '
                     f'{problem}')
  return record


# config.json's launcher fields: (name, minimum); each, if present, an int.
_RECORD_INTS = (('seed', None), ('seeds', 1), ('iterations', 1),
                ('checkpoint_every', 0), ('plot_every', 0),
                ('keep_checkpoints', 1), ('env_steps_per_iteration', 0))


def record_problem(record: dict[str, Any]) -> str | None:
  """What is wrong with config.json's fields the launcher reads (a hand
  edit), or None. The config itself is checked by the preset's types."""
  if not isinstance(record.get('preset'), str):
    return f'"preset" must be a name, got {record.get("preset")!r}'
  if not isinstance(record.get('config', {}), dict):
    return f'"config" must be an object, got {record.get("config")!r}'
  for name, minimum in _RECORD_INTS:
    if name not in record:
      continue
    value = record[name]
    if not isinstance(value, int) or isinstance(value, bool):
      return f'"{name}" must be an integer, got {value!r}'
    if minimum is not None and value < minimum:
      return f'"{name}" must be at least {minimum}, got {value}'
  if not isinstance(record.get('launches', []), list):
    return f'"launches" must be a list, got {record.get("launches")!r}'
  return None


def write_json_atomic(path: pathlib.Path, data: Any) -> None:
  """Writes JSON so that a kill leaves either the old file or the new one."""
  tmp = path.with_name(path.name + '.tmp')
  with open(tmp, 'w') as f:
    json.dump(data, f, indent=2, sort_keys=False)
    f.write('\n')
    f.flush()
    os.fsync(f.fileno())
  os.replace(tmp, path)


def append_jsonl(path: pathlib.Path, data: Any) -> None:
  with open(path, 'a') as f:
    f.write(json.dumps(data) + '\n')


@contextlib.contextmanager
def locked(run_dir: pathlib.Path) -> Iterator[None]:
  """Holds an exclusive lock on the folder; a second launcher is refused.

  The lock is a flock on the folder itself, so taking it writes nothing,
  and the kernel drops it when its process dies: a SIGKILLed run never
  leaves a stale lock behind.

  Raises:
    UsageError: another process holds the folder.
  """
  try:
    import fcntl  # pylint: disable=g-import-not-at-top
  except ImportError:  # not POSIX: go without
    yield
    return
  fd = os.open(run_dir, os.O_RDONLY)
  try:
    try:
      fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
      raise UsageError(f'run folder {run_dir} is in use by another launcher '
                       'process') from None
    yield
  finally:
    os.close(fd)


def versions() -> dict[str, str]:
  out = {'python': platform.python_version()}
  for name in _VERSIONED:
    try:
      out[name] = importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
      pass
  return out


def git_info() -> dict[str, Any]:
  """The source tree's commit and whether it has uncommitted changes."""
  root = pathlib.Path(__file__).resolve().parent.parent

  def git(*args: str) -> str | None:
    try:
      done = subprocess.run(['git', '-C', str(root), *args], check=True,
                            capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
      return None
    return done.stdout.strip()

  status = git('status', '--porcelain', '--untracked-files=no')
  return {'commit': git('rev-parse', 'HEAD'),
          'dirty': None if status is None else bool(status)}


def device_info() -> dict[str, Any]:
  import jax  # pylint: disable=g-import-not-at-top
  devices = jax.devices()
  try:
    cpus = len(os.sched_getaffinity(0))
  except AttributeError:  # not Linux
    cpus = os.cpu_count()
  return {'platform': devices[0].platform, 'name': devices[0].device_kind,
          'count': len(devices), 'host_cpus': cpus}


def launch_record(argv: list[str] | None) -> dict[str, Any]:
  """Who ran what, where: one entry of config.json's `launches`."""
  return {
      'started': datetime.datetime.now(datetime.timezone.utc).isoformat(
          timespec='seconds'),
      'argv': list(sys.argv if argv is None else argv),
      'host': platform.node(),
      'device': device_info(),
      'git': git_info(),
      'versions': versions(),
  }


def _one_line(e: BaseException) -> str:
  return ' '.join(str(e).split()) or type(e).__name__
