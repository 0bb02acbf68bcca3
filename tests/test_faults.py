"""Fault injection on the launcher, with the toy preset (tests/launcher_toy.py).

Kills, signals, damaged checkpoints, NaN and bad inputs. Each sweep counts
what it tried and what held and prints the count (`pytest -s` shows it):
kills survived / tried, resumes bit-identical / tried, signals honoured /
tried, damaged checkpoints refused or harmless / tried, bad inputs refused
/ tried. A few representative cases run by default; the x20 sweeps are
marked slow.
"""

from __future__ import annotations

import contextlib
import gc
import io
import json
import os
import pathlib
import random
import re
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO), str(REPO / 'tests')]

# pylint: disable=g-import-not-at-top,wrong-import-position
import launcher_toy
from train import checkpoints
from train import cli
from train import metrics_log
from train import runner
# pylint: enable=g-import-not-at-top,wrong-import-position

# Compared with subprocess runs, which compile with XLA's optimisations on.
pytestmark = pytest.mark.optimized

ITERS = 12
COMMON = ('--iterations', str(ITERS), '--checkpoint-every', '4',
          '--plot-every', '0')
# The subprocess runs: long enough (60 x 30 ms) that a random moment often
# falls inside training, and `quick` so that the CLI never imports envs.
SUB_ITERS = 60
SUB_ARGS = ('quick', '--iterations', str(SUB_ITERS), '--checkpoint-every',
            '5', '--plot-every', '0')
SLEEP_S = '0.03'


def launch(*argv: str) -> tuple[int, str, str]:
  out, err = io.StringIO(), io.StringIO()
  with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
    code = cli.main(list(argv), registry=launcher_toy)
  return code, out.getvalue(), err.getvalue()


def records(run_dir: pathlib.Path) -> list[dict]:
  path = run_dir / 'metrics.jsonl'
  if not path.exists():
    return []
  return [json.loads(l) for l in path.read_text().splitlines()]


def no_wall(recs: list[dict]) -> list[dict]:
  return [{k: v for k, v in r.items() if k not in metrics_log.WALL_CLOCK_FIELDS}
          for r in recs]


def snapshot(path: pathlib.Path) -> dict[str, bytes]:
  return {str(p.relative_to(path)): p.read_bytes() if p.is_file() else b'/'
          for p in sorted(path.rglob('*'))} if path.exists() else {}


def one_line(code: int, err: str, exit_code: int = 2) -> None:
  assert code == exit_code, err
  lines = err.strip().splitlines()
  assert len(lines) == 1 and lines[0].startswith('error: '), err
  assert 'Traceback' not in err and ' object at 0x' not in err, err


def report(what: str, held: int, tried: int) -> None:
  line = f'faults: {what} {held}/{tried}'
  print(line)
  out = os.environ.get('MJX_SCALES_FAULTS_REPORT')
  if out:
    with open(out, 'a') as f:
      f.write(line + '\n')


@pytest.fixture(scope='module')
def base_run(tmp_path_factory) -> pathlib.Path:
  """A finished 12-iteration toy run; do not modify."""
  run_dir = tmp_path_factory.mktemp('base') / 'run'
  code, _, err = launch('toy', '--run-dir', str(run_dir), *COMMON)
  assert code == 0, err
  return run_dir


@pytest.fixture(scope='module')
def longer_run(tmp_path_factory) -> pathlib.Path:
  """The same run straight to 16 iterations: what any resume must match."""
  run_dir = tmp_path_factory.mktemp('longer') / 'run'
  code, _, err = launch('toy', '--run-dir', str(run_dir), '--iterations', '16',
                        '--checkpoint-every', '4', '--plot-every', '0')
  assert code == 0, err
  return run_dir


# --- NaN and Inf ------------------------------------------------------------


def test_nan_stops_with_exit_3_and_keeps_the_last_finite_checkpoint(tmp_path):
  run_dir = tmp_path / 'nan'
  code, _, err = launch('quick', '--run-dir', str(run_dir), '--nan_at', '7',
                        *COMMON)
  one_line(code, err, exit_code=3)
  assert err.strip() == ('error: non-finite parameters (params/b) at '
                         'iteration 7, seed 0; the last finite checkpoint is 6')
  assert [r['iteration'] for r in records(run_dir)] == list(range(1, 7))
  steps = sorted(int(p.name) for p in (run_dir / 'checkpoints').iterdir())
  assert steps == [0, 4, 6]
  # Read back without the launcher's checks: every leaf is finite.
  import jax  # pylint: disable=g-import-not-at-top
  import orbax.checkpoint as ocp  # pylint: disable=g-import-not-at-top
  state = ocp.StandardCheckpointer().restore(
      (run_dir / 'checkpoints' / '6' / 'default').absolute())
  leaves = jax.tree.leaves(state)
  assert leaves and all(np.isfinite(np.asarray(x)).all() for x in leaves)
  # A sweep names every seed that failed.
  code, _, err = launch('quick', '--run-dir', str(tmp_path / 'sweep'),
                        '--nan_at', '3', '--seeds', '2', *COMMON)
  one_line(code, err, exit_code=3)
  assert 'at iteration 3, seeds 0, 1 of 2; the last finite checkpoint is 2' in err


def test_evaluate_refuses_a_checkpoint_with_nan(base_run, tmp_path):
  import jax  # pylint: disable=g-import-not-at-top
  import orbax.checkpoint as ocp  # pylint: disable=g-import-not-at-top
  from train import evaluate  # pylint: disable=g-import-not-at-top
  run_dir = tmp_path / 'run'
  shutil.copytree(base_run, run_dir)
  exp = launcher_toy.build_experiment(launcher_toy.ToyConfig())
  state = jax.jit(exp.init)(jax.random.PRNGKey(0))
  state['params']['w'] = state['params']['w'].at[1].set(np.nan)
  # As an older launcher, without the NaN guard, would have saved it.
  leaves = checkpoints.host_leaves(state)
  manager = ocp.CheckpointManager((run_dir / 'checkpoints').absolute(),
                                  item_handlers=ocp.StandardCheckpointHandler())
  manager.save(20, args=ocp.args.StandardSave(state), custom_metadata={
      'checksums': checkpoints.checksums(leaves), 'stamp': {}})
  manager.wait_until_finished()
  manager.close()
  with pytest.raises(Exception, match=r'cannot evaluate: checkpoint .*20 '
                     r'holds NaN or Inf in params/w; the previous checkpoint '
                     r'is 12'):
    evaluate.load_run_state(run_dir, None, registry=launcher_toy)


# --- bad input --------------------------------------------------------------


def _edit_config(field, value):
  def edit(run_dir):
    path = run_dir / 'config.json'
    record = json.loads(path.read_text())
    if field.startswith('config.'):
      record['config'][field[7:]] = value
    else:
      record[field] = value
    path.write_text(json.dumps(record))
  return edit


def _file_at(tmp_path):
  (tmp_path / 'a_file').write_text('x')
  return str(tmp_path / 'a_file' / 'run')


NEW_RUN_INPUTS = [
    (['--learning_rate', 'inf'], 'must be finite'),
    (['--learning_rate', 'nan'], 'must be finite'),
    (['--noise', 'nan'], 'must be finite'),
    (['--noise', '-inf'], 'must be finite'),
]
PATH_INPUTS = [
    (lambda tmp: '/proc/x/run', 'cannot be created'),
    (_file_at, 'which is a file'),
    (lambda tmp: str(tmp / ('n' * 300)), 'more than the 255'),
]
RESUME_EDITS = [
    (_edit_config('config.batch_size', 'abc'), 'batch_size must be int'),
    (_edit_config('config', None), '"config" must be an object'),
    (_edit_config('seeds', 'two'), '"seeds" must be an integer'),
    (_edit_config('config.batch_size', 16), 'written with 32'),
    (_edit_config('config.noise', float('nan')), 'must be finite'),
    (_edit_config('iterations', 0), '"iterations" must be at least 1'),
]


def test_bad_inputs_are_refused_before_compiling(base_run, tmp_path,
                                                 monkeypatch):
  tried = refused = 0
  compiled = []
  monkeypatch.setattr(runner, 'programs',
                      lambda *a, **k: compiled.append(a) or pytest.fail('ran'))
  for extra, needle in NEW_RUN_INPUTS:
    new = tmp_path / f'new{tried}'
    code, _, err = launch('toy', '--run-dir', str(new), *extra, *COMMON)
    tried += 1
    one_line(code, err)
    assert needle in err and not new.exists(), err
    refused += 1
  for make, needle in PATH_INPUTS:
    code, _, err = launch('quick', '--run-dir', make(tmp_path), *COMMON)
    tried += 1
    one_line(code, err)
    assert needle in err, err
    refused += 1
  for edit, needle in RESUME_EDITS:
    run_dir = tmp_path / f'edited{tried}'
    shutil.copytree(base_run, run_dir)
    edit(run_dir)
    before = snapshot(run_dir)
    code, _, err = launch('--resume', str(run_dir), '--iterations', '16')
    tried += 1
    one_line(code, err)
    assert needle in err, err
    assert snapshot(run_dir) == before
    refused += 1
  # Subcommands: one line, not argparse's usage block.
  for argv in (['evaluate'], ['evaluate', str(base_run), '--episodes', 'x'],
               ['compare'], ['compare', str(base_run), '--at']):
    code, _, err = launch(*argv)
    tried += 1
    one_line(code, err)
    refused += 1
  report('bad inputs refused', refused, tried)
  assert not compiled


# --- damaged checkpoints ----------------------------------------------------


def _flip(path: pathlib.Path, count: int, rng: random.Random) -> None:
  data = bytearray(path.read_bytes())
  for i in rng.sample(range(len(data)), min(count, len(data))):
    data[i] ^= 0xFF
  path.write_bytes(bytes(data))


def _truncate(path: pathlib.Path, count: int, rng: random.Random) -> None:
  del count, rng
  data = path.read_bytes()
  path.write_bytes(data[:len(data) // 2])


def _file_kinds(step_dir: pathlib.Path) -> dict[str, pathlib.Path]:
  """One file of each kind in a checkpoint, by a name for the kind."""
  kinds = {}
  for p in sorted(step_dir.rglob('*')):
    if p.is_file():
      rel = str(p.relative_to(step_dir))
      kinds.setdefault(re.sub(r'/[0-9a-f]{32}$', '/DATA', rel), p)
  return kinds


def _damage_and_resume(base_run, longer_run, tmp_path, kind, damage, count,
                       seed):
  """Damages one file of checkpoint 12 and resumes to 16: the resume must be
  refused in one line naming the previous checkpoint, leaving the folder
  as it was, or (a byte nobody reads) match the straight run exactly.
  Returns 'refused' or 'identical'."""
  run_dir = tmp_path / f'damaged_{seed}'
  shutil.copytree(base_run, run_dir)
  target = _file_kinds(run_dir / 'checkpoints' / '12')[kind]
  damage(target, count, random.Random(seed))
  before = snapshot(run_dir)
  code, _, err = launch('--resume', str(run_dir), '--iterations', '16')
  if code == 0:
    assert no_wall(records(run_dir)) == no_wall(records(longer_run)), kind
    return 'identical'
  one_line(code, err)
  assert 'the previous checkpoint is 8' in err, err
  assert snapshot(run_dir) == before
  return 'refused'


def test_flipped_data_bytes_are_refused_and_the_previous_checkpoint_works(
    base_run, longer_run, tmp_path):
  run_dir = tmp_path / 'flipped'
  shutil.copytree(base_run, run_dir)
  kinds = _file_kinds(run_dir / 'checkpoints' / '12')
  data = [k for k in kinds if k.startswith('default/ocdbt.process_0/d/')]
  # Every data file, 64 bytes each: none may restore silently.
  for p in sorted((run_dir / 'checkpoints' / '12').rglob('d/*')):
    _flip(p, 64, random.Random(0))
  assert data
  code, _, err = launch('--resume', str(run_dir), '--iterations', '16')
  one_line(code, err)
  assert 'checkpoint' in err and 'the previous checkpoint is 8' in err, err
  # As offered: set checkpoint 12 aside, and the resume from 8 replays 9-16.
  shutil.move(str(run_dir / 'checkpoints' / '12'), str(tmp_path / 'aside'))
  code, _, err = launch('--resume', str(run_dir), '--iterations', '16')
  assert code == 0, err
  assert no_wall(records(run_dir)) == no_wall(records(longer_run))


@pytest.mark.slow
def test_damage_to_each_kind_of_checkpoint_file(base_run, longer_run,
                                                tmp_path):
  kinds = sorted(_file_kinds(base_run / 'checkpoints' / '12'))
  outcomes = {}
  seed = 0
  for kind in kinds:
    for name, damage, count in (('flip1', _flip, 1), ('flip64', _flip, 64),
                                ('truncate', _truncate, 0)):
      seed += 1
      outcomes[f'{kind} {name}'] = _damage_and_resume(
          base_run, longer_run, tmp_path, kind, damage, count, seed)
  refused = sum(v == 'refused' for v in outcomes.values())
  report('damaged checkpoints refused', refused, len(outcomes))
  report('damaged checkpoints refused or resumed bit-identically',
         len(outcomes), len(outcomes))
  print(json.dumps(outcomes, indent=1))


# --- signals ----------------------------------------------------------------


def _signal_inside_gc_callback() -> bool:
  """Sends SIGTERM from inside a garbage-collection callback (JAX keeps
  one, jax._src.lib._xla_gc_callback); returns whether KeyboardInterrupt
  reached the caller."""
  def callback(phase, info):
    del info
    if phase == 'start':
      os.kill(os.getpid(), signal.SIGTERM)
      _ = [0] * 8  # the handler runs here, inside the callback
  gc.callbacks.append(callback)
  try:
    with contextlib.redirect_stderr(io.StringIO()):  # 'Exception ignored'
      gc.collect()
    return False
  except KeyboardInterrupt:
    return True
  finally:
    gc.callbacks.remove(callback)


# What Python reports of the KeyboardInterrupt the gc callback swallowed.
@pytest.mark.filterwarnings('ignore::pytest.PytestUnraisableExceptionWarning')
def test_a_signal_inside_a_gc_callback_is_not_lost():
  from train import stop_signals  # pylint: disable=g-import-not-at-top

  def raising(signum, frame):
    raise KeyboardInterrupt
  # The cause: Python drops an exception raised inside a gc callback.
  previous = signal.signal(signal.SIGTERM, raising)
  try:
    assert not _signal_inside_gc_callback()
  finally:
    signal.signal(signal.SIGTERM, previous)
  assert stop_signals.install()
  try:
    _signal_inside_gc_callback()
    assert stop_signals.requested()
    with pytest.raises(KeyboardInterrupt):
      stop_signals.check()
  finally:
    stop_signals.restore()
  assert signal.getsignal(signal.SIGTERM) is previous


# --- kills and signals (subprocesses) ---------------------------------------


def _env() -> dict[str, str]:
  path = os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH'))
                         if p)
  env = dict(os.environ, PYTHONPATH=path)
  env[launcher_toy.SLEEP_ENV] = SLEEP_S
  return env


def _start(run_dir: pathlib.Path) -> subprocess.Popen:
  return subprocess.Popen(
      [sys.executable, str(REPO / 'tests' / 'launcher_toy.py'), *SUB_ARGS,
       '--run-dir', str(run_dir)],
      env=_env(), cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _wait_for(proc, run_dir, after_folder: bool, delay: float) -> None:
  """Sleeps `delay` seconds after the launch, or after the run folder
  appears (`after_folder`)."""
  if after_folder:
    deadline = time.time() + 180
    while (not run_dir.exists() and proc.poll() is None
           and time.time() < deadline):
      time.sleep(0.002)
  time.sleep(delay)


@pytest.fixture(scope='module')
def straight_sub(tmp_path_factory) -> list[dict]:
  """The metrics of an uninterrupted run of the subprocesses' experiment
  (here, in-process: the metrics are the same, the host sleep aside)."""
  run_dir = tmp_path_factory.mktemp('straight') / 'run'
  code, _, err = launch(*SUB_ARGS, '--run-dir', str(run_dir))
  assert code == 0, err
  return no_wall(records(run_dir))


def _finish(run_dir: pathlib.Path) -> str:
  """Takes the folder a stopped launch left on to the end: --resume, or a
  new run where it was never initialised. Returns which."""
  if run_dir.exists() and (run_dir / 'config.json').exists() and not (
      run_dir / '.initialising').exists():
    code, _, err = launch('--resume', str(run_dir))
    assert code == 0, err
    return 'resumed'
  code, _, err = launch(*SUB_ARGS, '--run-dir', str(run_dir))
  assert code == 0, err
  return 'new'


def _kill_trial(tmp_path, straight_sub, trial: int, rng: random.Random):
  run_dir = tmp_path / f'kill{trial}'
  proc = _start(run_dir)
  after_folder = trial % 2 == 1
  # Half from launch (compile included), half over the first second after
  # the folder appears (config.json, checkpoint 0).
  _wait_for(proc, run_dir, after_folder,
            rng.uniform(0, 1.0) if after_folder else rng.uniform(0, 9.0))
  proc.kill()
  proc.wait()
  how = _finish(run_dir)
  return how, no_wall(records(run_dir)) == straight_sub


def _signal_trial(tmp_path, trial: int, rng: random.Random):
  """Sends SIGTERM or SIGINT at a random moment; returns (honoured,
  resumable_and_identical or None, detail)."""
  run_dir = tmp_path / f'signal{trial}'
  sig = signal.SIGTERM if trial % 2 == 0 else signal.SIGINT
  proc = _start(run_dir)
  _wait_for(proc, run_dir, trial % 4 >= 2,
            rng.uniform(0, 1.0) if trial % 4 >= 2 else rng.uniform(0, 9.0))
  lines_at_signal = len(records(run_dir))
  alive = proc.poll() is None
  proc.send_signal(sig)
  try:
    _, err = proc.communicate(timeout=120)
  except subprocess.TimeoutExpired:
    proc.kill()
    proc.wait()
    return False, f'{sig.name} at line {lines_at_signal}: still running'
  err = err.decode()
  final = len(records(run_dir))
  detail = (f'{sig.name} at {lines_at_signal} lines, rc {proc.returncode}, '
            f'{final} lines, {err.strip()[-200:]!r}')
  if not alive or lines_at_signal >= SUB_ITERS:
    ok = True  # it had finished before the signal
  elif proc.returncode == 0:
    ok = False  # the signal was lost: the run went on to the end
  else:
    # Stopped: by the launcher (130, within one iteration); or, in the
    # moment before its handlers are set, by Python's own (-SIGTERM;
    # SIGINT's KeyboardInterrupt exits with -SIGINT). Never a crash.
    ok = (proc.returncode in (130, -sig, -signal.SIGINT)
          and final <= lines_at_signal + 2)
    if proc.returncode == 130:
      ok = ok and err.strip().splitlines()[-1] == 'error: interrupted'
  return ok, detail


def test_a_kill_in_the_first_second_of_the_folder(tmp_path, straight_sub):
  # Within the first second after the folder appears (config.json,
  # checkpoint 0): the stuck-folder window of a launcher without the marker.
  how, identical = _kill_trial(tmp_path, straight_sub, 1, random.Random(1))
  assert identical, how


@pytest.mark.slow
def test_random_kills(tmp_path, straight_sub):
  rng = random.Random(46)
  tried = survived = identical = resumed = 0
  for trial in range(20):
    tried += 1
    how, same = _kill_trial(tmp_path, straight_sub, trial, rng)
    survived += 1  # _finish asserts the folder resumed or was taken
    identical += same
    resumed += how == 'resumed'
  report('kills survived', survived, tried)
  report('killed folders resumed (the rest taken by a new run)', resumed,
         tried)
  report('resumes bit-identical', identical, tried)
  assert identical == tried


@pytest.mark.slow
def test_random_signals(tmp_path, straight_sub):
  rng = random.Random(17)
  tried = honoured = identical = 0
  failures = []
  for trial in range(20):
    tried += 1
    ok, detail = _signal_trial(tmp_path, trial, rng)
    honoured += ok
    if not ok:
      failures.append(detail)
    _finish(tmp_path / f'signal{trial}')
    identical += no_wall(records(tmp_path / f'signal{trial}')) == straight_sub
  report('signals honoured', honoured, tried)
  report('resumes after a signal bit-identical', identical, tried)
  assert not failures, failures
  assert identical == tried
