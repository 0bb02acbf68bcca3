"""`python -m train evaluate`: a checkpoint's task metric measured afresh."""

from __future__ import annotations

import contextlib
import hashlib
import io
import json

import jax
import numpy as np
import pytest

from train import cli
from train import evaluate
from train import presets
from train import runner

import tiny


def _launch(*argv):
  out, err = io.StringIO(), io.StringIO()
  with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
    code = cli.main(list(argv))
  return code, out.getvalue(), err.getvalue()


def _snapshot(path):
  return {str(p.relative_to(path)): (hashlib.sha256(p.read_bytes()).hexdigest()
                                     if p.is_file() else 'dir')
          for p in sorted(path.rglob('*'))}


@pytest.fixture(scope='module')
def sweep_run(tmp_path_factory, module_fast_compile):
  """brownian_gmaze, tiny, seeds 4 and 5 as one program, 1 iteration."""
  run_dir = tmp_path_factory.mktemp('eval') / 'run'
  code, _, err = _launch('brownian_gmaze', *tiny.as_flags(tiny.BROWNIAN_GMAZE),
                         '--seed', '4', '--seeds', str(tiny.SEEDS),
                         '--iterations', '1', '--checkpoint-every', '1',
                         '--plot-every', '0', '--run-dir', str(run_dir))
  assert code == 0, err
  return run_dir


def test_each_seed_is_measured_with_its_own_restored_state(sweep_run):
  result = evaluate.evaluate_run(sweep_run, 0, episodes=2,
                                 deterministic=False, key=3)
  assert [row['seed'] for row in result['seeds']] == [4, 5]
  # Checkpoint 0 is the initial state, which init rebuilds from each seed's
  # key: seed s's row must be seed s's policy, measured as the command says.
  config = presets.PRESETS['brownian_gmaze'](**tiny.BROWNIAN_GMAZE,
                                             iterations=1)
  exp = presets.build_experiment(config)
  measure = jax.jit(exp.evaluate, static_argnums=(2, 3))
  # The launcher's sweep init (a hit in the test run's compilation cache).
  init, _ = runner.programs(exp, tiny.SEEDS)
  seeds = [row['seed'] for row in result['seeds']]
  states = jax.jit(init)(jax.numpy.stack([jax.random.PRNGKey(s) for s in seeds]))
  for i, row in enumerate(result['seeds']):
    state = jax.tree.map(lambda x: x[i], states)
    want = measure(state, jax.random.fold_in(jax.random.PRNGKey(3),
                                             row['seed']), 2, False)
    np.testing.assert_allclose(row['per_point'], np.asarray(want), atol=1e-6)
    assert len(row['per_point']) == 20


def test_cli_prints_afresh_next_to_logged_and_writes_nothing(sweep_run,
                                                             tmp_path):
  before = _snapshot(sweep_run)
  out_json = tmp_path / 'eval.json'
  code, out, err = _launch('evaluate', str(sweep_run), '--episodes', '1',
                           '--deterministic', '--json', str(out_json))
  assert code == 0, err
  assert _snapshot(sweep_run) == before
  logged = {r['seed']: r['success_rho0'] for r in map(
      json.loads, (sweep_run / 'metrics.jsonl').read_text().splitlines())}
  result = json.loads(out_json.read_text())
  assert result['checkpoint'] == 1 and result['deterministic']
  for row in result['seeds']:
    assert row['logged'] == logged[row['seed']]
    assert row['logged_at'] == 1
    assert 0.0 <= row['value'] <= 1.0
    assert f"| {row['seed']} | {row['value']:.3f} |" in out
  assert 'deterministic policy' in out


@pytest.mark.parametrize('argv, needle', [
    (['--checkpoint', '7'], 'no checkpoint at iteration 7 (there are 0, 1)'),
    (['--episodes', '0'], '--episodes must be at least 1'),
    (['--json', 'INSIDE'], 'outside the run folder'),
])
def test_bad_requests_are_one_line_errors(sweep_run, argv, needle):
  argv = [str(sweep_run / 'e.json') if a == 'INSIDE' else a for a in argv]
  before = _snapshot(sweep_run)
  code, _, err = _launch('evaluate', str(sweep_run), *argv)
  assert code == 2
  assert needle in err and len(err.strip().splitlines()) == 1, err
  assert _snapshot(sweep_run) == before


def test_not_a_run_folder(tmp_path):
  code, _, err = _launch('evaluate', str(tmp_path))
  assert code == 2 and 'cannot evaluate' in err and 'not a run folder' in err
