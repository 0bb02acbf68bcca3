"""The run folder's layout, the checks made before touching it, and its lock.

  DIR/config.json      what was run: preset, config, seeds, launches
  DIR/metrics.jsonl    one line per outer iteration and seed
  DIR/timing.jsonl     one line per launch: init_s, compile_s, steady rate
  DIR/tb/              TensorBoard events (tb/seed_<s>/ for sweeps)
  DIR/checkpoints/     Orbax checkpoints of the full train state
  DIR/plots/           PNGs
"""

from __future__ import annotations

import contextlib
import datetime
import importlib.metadata
import json
import os
import pathlib
import platform
import subprocess
import sys
from typing import Any, Iterator

from train.errors import UsageError

CONFIG = 'config.json'
METRICS = 'metrics.jsonl'
TIMING = 'timing.jsonl'
TB = 'tb'
CHECKPOINTS = 'checkpoints'
PLOTS = 'plots'

_VERSIONED = ('jax', 'jaxlib', 'mujoco', 'mujoco-mjx', 'brax', 'flax', 'optax',
              'orbax-checkpoint', 'numpy', 'tensorboardX', 'mjx_scales')


def check_new(run_dir: pathlib.Path) -> None:
  """Refuses a folder a new run must not write into. Writes nothing.

  Raises:
    UsageError: `run_dir` is a file, or a folder that is not empty.
  """
  if run_dir.exists() and not run_dir.is_dir():
    raise UsageError(f'--run-dir {run_dir} exists and is not a folder')
  if run_dir.is_dir() and any(run_dir.iterdir()):
    raise UsageError(f'run folder {run_dir} already exists and is not empty; '
                     f'pass --resume {run_dir} to continue it, or choose a new '
                     '--run-dir')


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
  return record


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
  return {'platform': devices[0].platform, 'name': devices[0].device_kind,
          'count': len(devices)}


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
