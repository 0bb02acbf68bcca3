"""The launcher (train/cli.py, train/runner.py) end to end, on a toy preset."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time
import types

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO), str(REPO / 'tests')]
# The test run's compilation cache (tests/conftest.py) reaches the
# subprocesses through the environment, so that they compile less.

# pylint: disable=g-import-not-at-top,wrong-import-position
import launcher_toy
from train import checkpoints
from train import cli
from train import metrics_log
from train import runner
# pylint: enable=g-import-not-at-top,wrong-import-position

# Runs here are compared with runs in subprocesses, which compile with XLA's
# optimisations on: so do these.
pytestmark = pytest.mark.optimized

ITERS = 12
COMMON = ('--iterations', str(ITERS), '--checkpoint-every', '4',
          '--plot-every', '0')


def launch(*argv: str) -> tuple[int, str, str]:
  """cli.main in-process with the toy registry: (exit code, stdout, stderr)."""
  out, err = io.StringIO(), io.StringIO()
  with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
    code = cli.main(list(argv), registry=launcher_toy)
  return code, out.getvalue(), err.getvalue()


def records(run_dir: pathlib.Path) -> list[dict]:
  lines = (run_dir / 'metrics.jsonl').read_text().splitlines()
  return [json.loads(line) for line in lines]


def no_wall(recs: list[dict]) -> list[dict]:
  return [{k: v for k, v in r.items() if k not in metrics_log.WALL_CLOCK_FIELDS}
          for r in recs]


def snapshot(path: pathlib.Path) -> dict[str, str]:
  """Every file and folder under `path` with a hash of each file."""
  if not path.exists():
    return {}
  out = {}
  for p in sorted(path.rglob('*')):
    rel = str(p.relative_to(path))
    out[rel] = (hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file()
                else 'dir')
  return out


def _subprocess_env() -> dict[str, str]:
  path = os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH'))
                         if p)
  return dict(os.environ, PYTHONPATH=path)


def toy_options(**kw) -> runner.RunOptions:
  kw.setdefault('iterations', ITERS)
  return runner.RunOptions(checkpoint_every=4, plot_every=0, **kw)


@pytest.fixture(scope='module')
def base_run(tmp_path_factory) -> pathlib.Path:
  """A finished 12-iteration run of the toy preset, seed 0; do not modify."""
  run_dir = tmp_path_factory.mktemp('base') / 'run'
  code, out, err = launch('toy', '--run-dir', str(run_dir), '--iterations',
                          str(ITERS), '--checkpoint-every', '4',
                          '--plot-every', '5')
  assert code == 0, err
  assert not err, err  # no warnings either
  assert 'compiled' in out
  return run_dir


@pytest.fixture
def run_copy(base_run, tmp_path) -> pathlib.Path:
  """A copy of base_run a test may damage."""
  dst = tmp_path / 'copy'
  shutil.copytree(base_run, dst)
  return dst


# --- the run folder ---------------------------------------------------------


def test_run_folder_has_everything(base_run):
  config = json.loads((base_run / 'config.json').read_text())
  assert config['preset'] == 'toy'
  assert config['thesis_ref'] == 'test, Fig. 0.0'
  assert config['config']['learning_rate'] == 0.05
  assert config['config']['hidden'] == [4]
  assert config['seeds'] == 1 and config['seed'] == 0
  assert config['iterations'] == ITERS
  assert config['versions']['jax'] and 'orbax-checkpoint' in config['versions']
  assert config['device']['name']
  assert 'commit' in config['git']
  assert len(config['launches']) == 1

  recs = records(base_run)
  assert [r['iteration'] for r in recs] == list(range(1, ITERS + 1))
  for r in recs:
    for key in ('iteration', 'seed', 'env_steps', 'wall_s', 'env_steps_per_s',
                'iter_s', 'coverage', 'loss', 'counter'):
      assert key in r, key
    assert r['env_steps'] == r['iteration'] * 32
    assert r['counter'] == r['iteration']  # int metrics stay ints
    assert 'errors' not in r  # non-scalar metrics are for plots only
  assert all(a['wall_s'] <= b['wall_s'] for a, b in zip(recs, recs[1:]))

  assert list((base_run / 'tb').glob('events.out.tfevents.*'))
  steps = sorted(int(p.name) for p in (base_run / 'checkpoints').iterdir()
                 if p.name.isdigit())
  assert steps == [4, 8, 12]  # the latest 3 of 0, 4, 8, 12
  assert not list((base_run / 'checkpoints').glob('*tmp*'))
  pngs = {p.name for p in (base_run / 'plots').glob('*.png')}
  assert {'learning_curve.png', 'toy_loss.png'} <= pngs
  timing = [json.loads(l) for l in
            (base_run / 'timing.jsonl').read_text().splitlines()]
  assert timing[0]['compile_s'] > 0 and timing[0]['steady_iter_s'] > 0
  assert timing[0]['status'] == 'completed'


def test_checkpoint_holds_the_full_train_state(base_run):
  import jax  # pylint: disable=g-import-not-at-top
  exp = launcher_toy.build_experiment(launcher_toy.ToyConfig())
  abstract = jax.eval_shape(exp.init, jax.random.PRNGKey(0))
  ckpts = checkpoints.Checkpoints.open_existing(base_run / 'checkpoints')
  try:
    state = ckpts.restore(ckpts.latest_step(), abstract)
  finally:
    ckpts.close()
  assert int(state['iteration']) == ITERS
  assert int(state['opt'][0].count) == ITERS  # Adam's step count
  assert state['key'].shape == (2,)


# --- resume -----------------------------------------------------------------


def test_stop_then_resume_matches_straight_run(base_run, tmp_path):
  run_dir = tmp_path / 'run'
  exp = launcher_toy.build_experiment(launcher_toy.ToyConfig())
  result = runner.run(exp, run_dir, toy_options(), preset='toy',
                      stop_after=7, out=io.StringIO())
  assert result.status == 'stopped'
  assert len(records(run_dir)) == 7  # past the checkpoint at 4
  first4 = (run_dir / 'metrics.jsonl').read_bytes().splitlines(True)[:4]
  code, _, err = launch('--resume', str(run_dir))
  assert code == 0, err
  assert no_wall(records(run_dir)) == no_wall(records(base_run))
  # The lines up to the checkpoint are kept byte for byte.
  assert (run_dir / 'metrics.jsonl').read_bytes().splitlines(True)[:4] == first4
  launches = json.loads((run_dir / 'config.json').read_text())['launches']
  assert [l['start_iteration'] for l in launches] == [0, 4]
  assert (run_dir / 'plots' / 'learning_curve.png').exists()


def test_resume_ignores_and_removes_partial_checkpoint(tmp_path, base_run):
  run_dir = tmp_path / 'run'
  exp = launcher_toy.build_experiment(launcher_toy.ToyConfig())
  runner.run(exp, run_dir, toy_options(), preset='toy', stop_after=10,
             out=io.StringIO())
  # What a kill in the middle of saving step 10 leaves.
  partial = run_dir / 'checkpoints' / '10.orbax-checkpoint-tmp'
  partial.mkdir()
  (partial / 'junk').write_text('half a checkpoint')
  code, out, err = launch('--resume', str(run_dir))
  assert code == 0, err
  assert not partial.exists()
  assert no_wall(records(run_dir)) == no_wall(records(base_run))


def test_extend_finished_run_with_more_iterations(run_copy, tmp_path):
  code, out, err = launch('--resume', str(run_copy))  # nothing left to do
  assert code == 0 and 'already complete' in out, err
  # Restating a saved value is no change; more iterations is harmless.
  code, _, err = launch('toy', '--resume', str(run_copy), '--iterations', '16',
                        '--learning_rate', '0.05')
  assert code == 0, err
  straight = tmp_path / 'straight'
  code, _, err = launch('toy', '--run-dir', str(straight), '--iterations', '16',
                        '--checkpoint-every', '4', '--plot-every', '0')
  assert code == 0, err
  assert no_wall(records(run_copy)) == no_wall(records(straight))
  assert json.loads((run_copy / 'config.json').read_text())['iterations'] == 16


def test_sigkill_mid_run_resumes_from_last_checkpoint(tmp_path):
  run_dir = tmp_path / 'killed'
  # `quick` has no task field, so the CLI does not import envs to check it.
  args = ['quick', '--iterations', '60', '--checkpoint-every', '5',
          '--plot-every', '0']
  env = _subprocess_env()
  env[launcher_toy.SLEEP_ENV] = '0.03'
  proc = subprocess.Popen(
      [sys.executable, str(REPO / 'tests' / 'launcher_toy.py'), *args,
       '--run-dir', str(run_dir)],
      env=env, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
  metrics = run_dir / 'metrics.jsonl'
  deadline = time.time() + 180  # generous: two xdist workers share 2 cores
  try:
    while time.time() < deadline and proc.poll() is None:
      if metrics.exists() and metrics.read_text().count('\n') >= 12:
        break
      time.sleep(0.02)
    assert proc.poll() is None, proc.stderr.read().decode()
    proc.send_signal(signal.SIGKILL)
  finally:
    proc.wait()
  assert proc.returncode == -signal.SIGKILL
  killed_lines = metrics.read_text().count('\n')
  assert 12 <= killed_lines < 60
  code, _, err = launch('--resume', str(run_dir))
  assert code == 0, err
  launches = json.loads((run_dir / 'config.json').read_text())['launches']
  assert launches[1]['start_iteration'] >= 5  # a checkpoint past the start
  straight = tmp_path / 'straight'
  code, _, err = launch(*args, '--run-dir', str(straight))
  assert code == 0, err
  assert no_wall(records(run_dir)) == no_wall(records(straight))

  # A real process on a corrupt checkpoint: one line on stderr (no echo from
  # Orbax's background tasks at exit), folder untouched.
  _truncated_checkpoint(run_dir, step=60)
  before = snapshot(run_dir)
  done = subprocess.run(
      [sys.executable, str(REPO / 'tests' / 'launcher_toy.py'), '--resume',
       str(run_dir), '--iterations', '65'],
      env=env, cwd=REPO, capture_output=True, text=True, timeout=120)
  assert done.returncode == 2
  assert len(done.stderr.splitlines()) == 1, done.stderr
  assert done.stderr.startswith('error: cannot resume: checkpoint ')
  assert snapshot(run_dir) == before


def test_sigterm_checkpoints_last_iteration_and_exits_130(base_run, tmp_path):
  sent, shapes = [], []

  def plot(plots_dir, history, arrays):
    del plots_dir
    shapes.append(arrays['errors'].shape)  # the latest non-scalar metrics
    if len(history) == 6 and not sent:
      sent.append(True)
      os.kill(os.getpid(), signal.SIGTERM)  # what a scheduler's preemption does

  registry = types.SimpleNamespace(
      PRESETS=launcher_toy.PRESETS,
      build_experiment=lambda c: dataclasses.replace(
          launcher_toy.build_experiment(c), plot=plot))
  run_dir = tmp_path / 'run'
  err = io.StringIO()
  with (contextlib.redirect_stdout(io.StringIO()),
        contextlib.redirect_stderr(err)):
    code = cli.main(['toy', '--run-dir', str(run_dir), '--iterations', '12',
                     '--checkpoint-every', '4', '--plot-every', '3'],
                    registry=registry)
  assert code == 130 and err.getvalue() == 'error: interrupted\n'
  assert len(records(run_dir)) == 6
  assert '6' in os.listdir(run_dir / 'checkpoints')
  timing = json.loads((run_dir / 'timing.jsonl').read_text())
  assert timing['status'] == 'interrupted' and timing['end_iteration'] == 6
  assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored
  assert shapes == [(32,)] * 3  # at 3, at 6 and the final plot
  code, _, err = launch('--resume', str(run_dir))
  assert code == 0, err
  assert no_wall(records(run_dir)) == no_wall(records(base_run))


# --- seeds ------------------------------------------------------------------


def test_same_seed_same_metrics_other_seed_differs(base_run, tmp_path):
  again, other = tmp_path / 'again', tmp_path / 'other'
  assert launch('toy', '--run-dir', str(again), *COMMON)[0] == 0
  assert launch('toy', '--run-dir', str(other), '--seed', '1', *COMMON)[0] == 0
  assert no_wall(records(again)) == no_wall(records(base_run))
  a, b = records(base_run), records(other)
  assert [r['seed'] for r in b] == [1] * ITERS
  assert [r['loss'] for r in a] != [r['loss'] for r in b]


def test_three_seeds_run_as_one_vmapped_program(base_run, tmp_path):
  run_dir = tmp_path / 'sweep'
  code, out, err = launch('toy', '--run-dir', str(run_dir), '--seeds', '3',
                          *COMMON)
  assert code == 0, err
  assert 'warning' not in err  # the toy's plot got one seed's arrays
  assert (run_dir / 'plots' / 'learning_curve.png').exists()  # every seed
  for seed in range(3):
    assert (run_dir / 'plots' / f'seed_{seed}' / 'toy_loss.png').exists()
  assert not (run_dir / 'plots' / 'toy_loss.png').exists()
  assert '3 seeds in one program' in out
  recs = records(run_dir)
  assert len(recs) == 3 * ITERS
  assert [(r['iteration'], r['seed']) for r in recs] == [
      (i, s) for i in range(1, ITERS + 1) for s in range(3)]
  losses = {s: [r['loss'] for r in recs if r['seed'] == s] for s in range(3)}
  assert losses[0] != losses[1] != losses[2]
  # Seed 0 of the sweep starts from the key of the single seed-0 run.
  single = [r['loss'] for r in records(base_run)]
  assert losses[0] == pytest.approx(single, rel=1e-4)
  # One program: the checkpointed state carries the seed axis.
  meta = json.loads((run_dir / 'config.json').read_text())
  assert meta['seeds'] == 3 and meta['seed_list'] == [0, 1, 2]
  assert sorted(p.name for p in (run_dir / 'tb').iterdir()) == [
      'seed_0', 'seed_1', 'seed_2']
  timing = json.loads((run_dir / 'timing.jsonl').read_text())
  assert timing['seeds'] == 3
  import jax  # pylint: disable=g-import-not-at-top
  exp = launcher_toy.build_experiment(launcher_toy.ToyConfig())
  keys = runner.seed_keys(toy_options(seeds=3))
  abstract = jax.eval_shape(jax.vmap(exp.init), keys)
  ckpts = checkpoints.Checkpoints.open_existing(run_dir / 'checkpoints')
  try:
    state = ckpts.restore(ITERS, abstract)
  finally:
    ckpts.close()
  assert state['params']['w'].shape == (3, 4)
  # A sweep resumes too.
  assert launch('--resume', str(run_dir), '--iterations', '13')[0] == 0
  assert len(records(run_dir)) == 3 * 13


# --- bad input --------------------------------------------------------------


def _assert_one_line_error(code: int, err: str) -> None:
  assert code == 2, err
  lines = err.strip().splitlines()
  assert len(lines) == 1 and lines[0].startswith('error: '), err
  assert 'Traceback' not in err


@pytest.mark.parametrize('argv, needle', [
    (['nope'], 'unknown preset'),
    (['tyo'], "did you mean 'toy'"),
    (['toy', '--task', 'point_9d'], 'unknown task'),
    (['toy', '--learning_rate', 'fast'], 'expects a float'),
    (['toy', '--batch_size', '1.5'], 'expects an int'),
    (['toy', '--use_bias', 'maybe'], 'expects a bool'),
    (['toy', '--hidden', '4,x'], 'expects an int'),
    (['toy', '--learning_rate', '-1'], 'learning_rate must be > 0'),
    (['toy', '--learning_rat', '0.1'], 'did you mean --learning_rate'),
    (['toy', '--seeds', '0'], '--seeds must be at least 1'),
    (['toy', '--iterations', 'many'], 'expects an int'),
    (['toy', '--lr'], 'needs a value'),
    (['toy', 'extra'], 'unexpected argument'),
    (['toy', '-x'], 'unknown flag'),
])
def test_bad_flags_fail_before_anything_is_built(argv, needle, tmp_path,
                                                 monkeypatch):
  monkeypatch.setattr(runner, 'run', lambda *a, **k: pytest.fail('ran'))
  new = tmp_path / 'new'
  code, _, err = launch(*argv, '--run-dir', str(new))
  _assert_one_line_error(code, err)
  assert needle in err
  assert not new.exists()


def test_missing_run_dir_is_an_error():
  code, _, err = launch('toy')
  _assert_one_line_error(code, err)
  assert '--run-dir' in err


def test_existing_run_dir_is_never_overwritten(run_copy):
  before = snapshot(run_copy)
  code, _, err = launch('toy', '--run-dir', str(run_copy), *COMMON)
  _assert_one_line_error(code, err)
  assert 'not empty' in err and '--resume' in err
  assert snapshot(run_copy) == before


def _no_checkpoints(run_dir):
  shutil.rmtree(run_dir / 'checkpoints')


def _empty_checkpoints(run_dir):
  for p in (run_dir / 'checkpoints').iterdir():
    shutil.rmtree(p)


def _garbled_checkpoint(run_dir):
  for p in (run_dir / 'checkpoints' / '12').rglob('*'):
    if p.is_file() and p.name != 'commit_success.txt':
      p.write_bytes(b'\x00garbage' * 3)


def _truncated_checkpoint(run_dir, step=ITERS):
  for p in (run_dir / 'checkpoints' / str(step) / 'default').rglob('*'):
    if p.is_file() and 'ocdbt' in str(p):
      p.write_bytes(p.read_bytes()[:5])


def _no_config(run_dir):
  (run_dir / 'config.json').unlink()


def _corrupt_config(run_dir):
  (run_dir / 'config.json').write_text('{"preset": ')


def _short_metrics(run_dir):
  lines = (run_dir / 'metrics.jsonl').read_text().splitlines(True)
  (run_dir / 'metrics.jsonl').write_text(''.join(lines[:5]))


@pytest.mark.parametrize('damage, extra, needle', [
    (_no_checkpoints, [], 'no checkpoints'),
    (_empty_checkpoints, [], 'no complete checkpoint'),
    (_garbled_checkpoint, [], 'corrupt'),
    (_truncated_checkpoint, [], 'corrupt'),
    (_no_config, [], 'not a run folder'),
    (_corrupt_config, [], 'unreadable'),
    (_short_metrics, [], 'does not match the checkpoint'),
    (None, ['--learning_rate', '0.1'], 'different experiment'),
    (None, ['--seeds', '2'], 'different experiment'),
    (None, ['--seed', '3'], 'different experiment'),
    (None, ['--iterations', '3'], 'past --iterations'),
    (None, ['--nope', '1'], 'unknown option'),
])
def test_bad_resume_leaves_folder_untouched(run_copy, damage, extra, needle):
  if damage is not None:
    damage(run_copy)
  before = snapshot(run_copy)
  code, _, err = launch('--resume', str(run_copy), *extra)
  _assert_one_line_error(code, err)
  assert needle in err
  assert snapshot(run_copy) == before


def test_folder_in_use_is_refused(run_copy):
  from train import run_folder  # pylint: disable=g-import-not-at-top
  before = snapshot(run_copy)
  with run_folder.locked(run_copy):  # as a running launcher holds it
    code, _, err = launch('--resume', str(run_copy), '--iterations', '14')
  _assert_one_line_error(code, err)
  assert 'in use by another launcher' in err
  assert snapshot(run_copy) == before


def test_resume_of_missing_folder(tmp_path):
  code, _, err = launch('--resume', str(tmp_path / 'nothing'))
  _assert_one_line_error(code, err)
  assert not (tmp_path / 'nothing').exists()


def test_resume_with_other_preset_name(run_copy):
  before = snapshot(run_copy)
  code, _, err = launch('other', '--resume', str(run_copy))
  _assert_one_line_error(code, err)
  assert snapshot(run_copy) == before


# --- the rest of the command line -------------------------------------------


def test_list_and_help():
  code, out, _ = launch('list')
  assert code == 0
  assert 'toy' in out and 'test, Fig. 0.0' in out and 'toy linear' in out
  assert 'tasks:' in out and 'point_2d' in out
  code, out, _ = launch('--help')
  assert code == 0 and '--checkpoint-every' in out and '--resume' in out
  code, out, _ = launch('toy', '--help')
  assert code == 0
  assert '--learning_rate' in out and 'float, default 0.05' in out
  assert 'comma list of int, default 4' in out


def test_preset_help_lists_its_own_fields_before_the_groups(capsys):
  from train import cli, presets  # pylint: disable=g-import-not-at-top
  cli._preset_help('point_ppo', presets.PRESETS['point_ppo'])  # pylint: disable=protected-access
  out = capsys.readouterr().out
  own, groups = out.split('env group:')
  assert '--seed ' in own and '--iterations ' in own
  assert '--optimizer.algo ' not in own
  groups, short = groups.split('short forms')
  assert '--env.task ' in groups and '--optimizer.ppo.epochs ' in groups
  assert 'optimizer group:' in groups and 'training group:' in groups
  assert '--ppo_epochs ' in short and '--optimizer.ppo.epochs' in short

def test_override_parsing():
  from train import configs  # pylint: disable=g-import-not-at-top
  cfg = configs.apply_overrides(
      launcher_toy.ToyConfig(),
      {'learning-rate': '1e-3', 'batch_size': '1e2', 'hidden': '64,32',
       'use_bias': 'FALSE', 'task': 'point_3d', 'noise': '0'}, 'toy')
  assert cfg.learning_rate == 1e-3 and cfg.batch_size == 100
  assert cfg.hidden == (64, 32) and cfg.use_bias is False
  assert cfg.task == 'point_3d' and cfg.noise == 0.0
  assert isinstance(cfg.noise, float)
  # The JSON record rebuilds the very same config.
  assert configs.from_json(type(cfg), configs.to_json(cfg)) == cfg


def test_progress_line_rewrites_itself_on_a_tty():
  from train import progress  # pylint: disable=g-import-not-at-top

  class Tty(io.StringIO):
    def isatty(self):
      return True

  tty, log = Tty(), io.StringIO()
  for stream in (tty, log):
    p = progress.Progress('toy', 100, every=50, out=stream)
    for it in range(1, 101):
      p.update(it, 1, it * 1000, 5e4, 'coverage', 0.5, 100 - it)
    p.close()
  assert tty.getvalue().count('\r') == 100 and tty.getvalue().count('\n') == 1
  assert '[toy] it 100/100  env steps 100k  50k steps/s  coverage 0.5' in (
      tty.getvalue())
  lines = log.getvalue().splitlines()
  assert [l.split()[2] for l in lines] == ['1/100', '50/100', '100/100']
  assert '\r' not in log.getvalue() and 'ETA 1:39' in lines[0]


def test_progress_line_of_a_sweep_counts_steps_per_seed():
  from train import progress  # pylint: disable=g-import-not-at-top

  stream = io.StringIO()
  progress.Progress('toy', 10, every=1, out=stream, seeds=2).update(
      1, 1, 750e3, 5e3, 'coverage', 0.5, 9.0)
  # 2 x 750k steps at 5k steps/s: the line says the iteration took 300 s.
  assert 'env steps 750k x 2 seeds  5k steps/s' in stream.getvalue()


def test_subprocess_cli(tmp_path):
  env = _subprocess_env()
  done = subprocess.run([sys.executable, '-m', 'train', '--help'], cwd=REPO,
                        env=env, capture_output=True, text=True, timeout=180)
  assert done.returncode == 0 and 'usage: python -m train' in done.stdout
  new = tmp_path / 'new'
  done = subprocess.run(
      [sys.executable, str(REPO / 'tests' / 'launcher_toy.py'), 'toy',
       '--run-dir', str(new), '--batch_size', 'lots'],
      cwd=REPO, env=env, capture_output=True, text=True, timeout=180)
  assert done.returncode == 2
  assert done.stderr.splitlines() == [
      "error: --batch_size expects an int, got 'lots'"]
  assert not new.exists()


def test_relative_run_dir_works_and_resumes(tmp_path, monkeypatch):
  """The README's quick start passes a relative --run-dir (Orbax needs abs)."""
  monkeypatch.chdir(tmp_path)
  code, _, err = launch('toy', '--run-dir', 'runs/rel', '--iterations', '4',
                        '--checkpoint-every', '2', '--plot-every', '0')
  assert code == 0, err
  assert (tmp_path / 'runs/rel/checkpoints').is_dir()
  code, _, err = launch('--resume', 'runs/rel', '--iterations', '6')
  assert code == 0, err
