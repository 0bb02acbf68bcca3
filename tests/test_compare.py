"""`python -m train compare`: curves and the final-value table across runs."""

from __future__ import annotations

import json

import pytest

from train import compare


def _run(path, preset, seeds_values, metric='coverage', **fields):
  path.mkdir()
  (path / 'config.json').write_text(json.dumps(
      {'preset': preset, 'config': {'task': 'point_4d', **fields}}))
  with open(path / 'metrics.jsonl', 'w') as f:
    for seed, values in seeds_values.items():
      for it, v in enumerate(values, 1):
        f.write(json.dumps({'iteration': it, 'seed': seed, metric: v}) + '\n')
  return str(path)


def test_table_is_mean_and_std_over_seeds_of_all_runs(tmp_path, capsys):
  a = _run(tmp_path / 'a', 'goalgan_point4d', {0: [0.1, 0.5], 1: [0.2, 0.7]})
  b = _run(tmp_path / 'b', 'goalgan_point4d', {0: [0.0, 0.9]})
  c = _run(tmp_path / 'c', 'uniform_point4d', {0: [0.1, 0.2]})
  assert compare.main([a, b, c, '--out', str(tmp_path / 'out')]) == 0
  table = (tmp_path / 'out' / 'coverage_table.md').read_text()
  # Seeds 0 and 1 of run a and seed 0 of run b are three curves.
  assert '| goalgan_point4d | point_4d | 3 | 0.700 +- 0.163 (it 2) |' in table
  assert '| uniform_point4d | point_4d | 1 | 0.200 +- 0.000 (it 2) |' in table
  assert (tmp_path / 'out' / 'coverage_curves.png').stat().st_size > 0
  assert table.strip() in capsys.readouterr().out


def test_point_nd_runs_give_fig_3_7_by_method_and_dimension(tmp_path):
  runs = [_run(tmp_path / name, preset, values, task=task)
          for name, preset, task, values in [
              ('g2', 'goalgan_point2d', 'point_2d', {0: [0.9], 1: [1.0]}),
              ('g4', 'goalgan_point4d', 'point_4d', {0: [0.8]}),
              ('u4', 'uniform_point4d', 'point_4d', {0: [0.1], 1: [0.3]}),
              ('m', 'goalgan_multipath', 'point_multi_path_maze', {0: [0.5]})]]
  assert compare.main(runs + ['--out', str(tmp_path / 'out')]) == 0
  table = (tmp_path / 'out' / 'coverage_table.md').read_text()
  assert '| method | N = 2 | N = 4 |' in table
  assert '| goalgan | 0.950 +- 0.050 | 0.800 +- 0.000 |' in table
  assert '| uniform | - | 0.200 +- 0.100 |' in table
  assert 'multipath |' not in table.split('| method |')[1]
  assert (tmp_path / 'out' / 'coverage_by_dimension.png').stat().st_size > 0


def test_at_compares_runs_of_different_lengths_at_one_iteration(tmp_path):
  long = _run(tmp_path / 'long', 'goalgan_point4d', {0: [0.2, 0.6, 0.9]})
  short = _run(tmp_path / 'short', 'gan_fit_all_point4d', {0: [0.1, 0.3]})
  assert compare.main([long, short, '--at', '2',
                       '--out', str(tmp_path / 'out')]) == 0
  table = (tmp_path / 'out' / 'coverage_table.md').read_text()
  assert '| goalgan_point4d | point_4d | 1 | 0.600 +- 0.000 (it 2) |' in table
  assert '| goalgan | 0.600 +- 0.000 |' in table  # iteration 2's, not 3's 0.9
  assert '| gan_fit_all | 0.300 +- 0.000 |' in table
  assert 'last iteration up to 2 all seeds' in table
  assert compare.main([long, '--at', '-1', '--out', str(tmp_path / 'o')]) == 2


def test_runs_of_one_preset_with_other_overrides_are_other_curves(tmp_path):
  a = _run(tmp_path / 'a', 'goalgan_point6d', {0: [0.1, 0.5]},
           goal_noise=1.0, seed=0)
  b = _run(tmp_path / 'b', 'goalgan_point6d', {0: [0.3, 0.9]},
           goal_noise=0.1, seed=0)
  c = _run(tmp_path / 'c', 'goalgan_point6d', {1: [0.2, 0.7]},
           goal_noise=0.1, seed=1)
  assert compare.main([a, b, c, '--out', str(tmp_path / 'out')]) == 0
  table = (tmp_path / 'out' / 'coverage_table.md').read_text()
  assert '| goalgan_point6d goal_noise=1.0 | point_4d | 1 | 0.500' in table
  # Seeds are not variants: b and c are one curve of two seeds.
  assert '| goalgan_point6d goal_noise=0.1 | point_4d | 2 | 0.800' in table


def test_a_run_older_than_a_field_ran_with_its_base_default(tmp_path):
  # The old run predates both fields: it ran one episode per env and c = 0.
  old = _run(tmp_path / 'old', 'goalgan_multipath', {0: [0.2, 0.4]})
  same = _run(tmp_path / 'same', 'goalgan_multipath', {1: [0.2, 0.6]},
              episodes_per_env=1, gan_generator_target=0.0)
  new = _run(tmp_path / 'new', 'goalgan_multipath', {0: [0.3, 0.9]},
             episodes_per_env=4, gan_generator_target=0.0)
  assert compare.main([old, same, new, '--out', str(tmp_path / 'out')]) == 0
  table = (tmp_path / 'out' / 'coverage_table.md').read_text()
  assert '| goalgan_multipath episodes_per_env=1 | point_4d | 2 | 0.500' in table
  assert '| goalgan_multipath episodes_per_env=4 | point_4d | 1 | 0.900' in table


def test_start_runs_need_their_metric(tmp_path, capsys):
  run = _run(tmp_path / 'a', 'brownian_gmaze', {0: [0.3, 1.0]},
             metric='success_rho0')
  assert compare.main([run, '--out', str(tmp_path / 'o1')]) == 2
  assert "--metric" in capsys.readouterr().err
  assert compare.main([run, '--metric', 'success_rho0',
                       '--out', str(tmp_path / 'o2')]) == 0


def test_a_folder_that_is_not_a_run_is_one_line(tmp_path, capsys):
  assert compare.main([str(tmp_path), '--out', str(tmp_path / 'o')]) == 2
  err = capsys.readouterr().err
  assert err.startswith('error:') and err.count('\n') == 1


if __name__ == '__main__':
  raise SystemExit(pytest.main([__file__]))


def test_a_carried_metric_is_not_read_as_measured(tmp_path):
  # Evaluated every 2 iterations: iteration 3 repeats iteration 2's value,
  # so the run's last measurement is at 2.
  path = tmp_path / 'a'
  path.mkdir()
  (path / 'config.json').write_text(json.dumps(
      {'preset': 'brownian_gmaze', 'task_metric': 'success_rho0',
       'config': {'task': 'point_g_maze'}}))
  rows = [(1, 0, 0.0), (2, 2, 0.3), (3, 2, 0.3)]
  (path / 'metrics.jsonl').write_text(''.join(
      json.dumps({'iteration': it, 'seed': 0, 'eval_iteration': at,
                  'success_rho0': v}) + '\n' for it, at, v in rows))
  assert compare.main([str(path), '--metric', 'success_rho0',
                       '--out', str(tmp_path / 'out')]) == 0
  table = (tmp_path / 'out' / 'success_rho0_table.md').read_text()
  assert '0.300 +- 0.000 (it 2)' in table
