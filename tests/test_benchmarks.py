"""The benchmark scripts run end to end at a tiny size and report every row."""

import json
import math

import pytest

import jax
import jax.numpy as jp

from benchmarks import control_cost

import tiny


def test_control_laws_stay_in_the_action_box():
  key = jax.random.PRNGKey(0)
  for law in control_cost.LAWS:
    u = control_cost.controls(law, key, (256, 8))
    assert u.shape == (256, 8)
    assert float(jp.abs(u).max()) <= 1.0
  assert float(jp.abs(control_cost.controls('zero', key, (4, 2))).max()) == 0
  assert float(control_cost.controls('uniform', key, (256, 8)).std()) > 0.5


def test_control_cost_reports_one_row_per_law(tmp_path, capsys):
  out = tmp_path / 'rows.json'
  assert control_cost.main(['--task', 'point_2d', '--batch', '4',
                            '--steps', '3', '--json', str(out)]) == 0
  rows = json.loads(out.read_text())
  assert [r['controls'] for r in rows] == list(control_cost.LAWS)
  assert all(math.isfinite(r['steps_per_s']) and r['steps_per_s'] > 0
             for r in rows)
  assert 'device:' in capsys.readouterr().out


def test_control_cost_rejects_bad_input_in_one_line(capsys):
  cases = ((['--task', 'no_such_task'], "unknown task 'no_such_task'"),
           (['--task', 'point_2d', '--batch', '0'], 'must be >= 1'))
  for argv, cause in cases:
    with pytest.raises(SystemExit) as exit_info:
      control_cost.main(argv)
    assert exit_info.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert 'error:' in last and cause in last


def test_outer_iteration_reports_a_start_presets_own_metric(tmp_path):
  # Start presets log success from rho_0, not coverage; the script once
  # read 'coverage' after timing everything and lost a GPU call's row.
  from benchmarks import outer_iteration
  # The sweep that tests/test_evaluate.py launches, from the test run's cache.
  out = tmp_path / 'rows.json'
  assert outer_iteration.main([
      'brownian_gmaze', '--repeats', '1', '--seeds', str(tiny.SEEDS),
      '--set', *tiny.as_pairs(tiny.BROWNIAN_GMAZE), '--json', str(out)]) == 0
  (row,) = json.loads(out.read_text())
  assert row['task_metric'] == 'success_rho0'
  assert 0.0 <= row['task_metric_after'] <= 1.0
  assert row['env_steps_per_iteration'] == 12 * 60 * 2 * tiny.SEEDS
  assert row['iteration_s'] > 0 and row['raw_mjx_steps_per_s'] > 0
  assert 0 < row['step_trace_s'] < row['first_iteration_s']
  assert 0 < row['init_trace_s'] < row['init_compile_s']


@pytest.mark.parametrize('argv', [['no_such_preset'],
                                  ['goalgan_point4d', '--set', 'num_envs=1.5'],
                                  ['goalgan_point4d', '--set', 'bogus=1']])
def test_outer_iteration_bad_arguments_are_one_usage_line(argv, capsys):
  from benchmarks import outer_iteration
  with pytest.raises(SystemExit) as exit_info:
    outer_iteration.main(argv)
  assert exit_info.value.code == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert 'error:' in err[-1]
  assert 'Traceback' not in '\n'.join(err)


def test_scaling_overrides_go_to_every_preset_or_the_one_named():
  from benchmarks import scaling  # pylint: disable=g-import-not-at-top
  pairs = ['num_envs=8', 'brownian_key:horizon=60', 'goalgan_point4d:a=1']
  assert scaling._overrides('brownian_key', pairs) == {'num_envs': '8',
                                                       'horizon': '60'}
  assert scaling._overrides('goalgan_point4d', pairs) == {'num_envs': '8',
                                                          'a': '1'}
  with pytest.raises(SystemExit, match='expected'):
    scaling._overrides('brownian_key', ['brownian_key:horizon'])


def test_scaling_table_speedup_is_against_the_fewest_devices():
  from benchmarks import scaling  # pylint: disable=g-import-not-at-top
  # Seed and env splits each against their own fewest devices.
  rows = [dict(preset='p', split=split, devices=d, seeds=2, num_envs=8,
               init_compile_s=1.0, first_iteration_s=1.0,
               iteration_s=2.0 / d, env_steps_per_s=scale * d)
          for split, scale in (('seeds', 100.0), ('envs', 30.0))
          for d in (1, 2, 4)]
  table = scaling._table(rows, 'strong')
  assert table.splitlines()[0] == 'strong scaling'
  assert [line.split('|')[-2].strip() for line in table.splitlines()[3:]] == [
      '1.00', '2.00', '4.00'] * 2


@pytest.mark.parametrize('argv', [['no_such_preset', 'uniform_point2d'],
                                  ['uniform_point2d'],
                                  ['goalgan_point2d', 'uniform_point2d',
                                   '--set', 'bogus=1']])
def test_together_bad_arguments_are_one_usage_line(argv, capsys):
  """benchmarks/together.py refuses before it starts any process: an
  unknown preset, one preset alone, a bad override."""
  from benchmarks import together
  with pytest.raises(SystemExit) as exit_info:
    together.main(argv)
  assert exit_info.value.code == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert 'error:' in err[-1]
  assert 'Traceback' not in '\n'.join(err)
