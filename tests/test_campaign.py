"""The results store: time-budgeted launches, `campaign` and `report`."""

from __future__ import annotations

import io
import json
import pathlib
import statistics
import sys

import pytest

import launcher_toy
from train import campaign
from train import configs
from train import metrics_log
from train import runner
from train.errors import UsageError

REPO = pathlib.Path(__file__).resolve().parents[1]
TOY_LAUNCHER = (sys.executable, str(REPO / 'tests' / 'launcher_toy.py'))
pytestmark = pytest.mark.optimized


def _records(run_dir):
  return [json.loads(line) for line in
          (run_dir / 'metrics.jsonl').read_text().splitlines()]


def _no_wall(recs):
  return [{k: v for k, v in r.items() if k not in metrics_log.WALL_CLOCK_FIELDS}
          for r in recs]


def _options(**kw):
  return runner.RunOptions(iterations=6, checkpoint_every=0, plot_every=0,
                           **kw)


def test_a_spent_time_budget_pauses_checkpointed_and_resume_finishes(tmp_path):
  exp = launcher_toy.build_experiment(launcher_toy.ToyConfig())
  straight = runner.run(exp, tmp_path / 'straight', _options(),
                        preset='toy', out=io.StringIO())
  assert straight.status == 'completed'
  # A budget spent by the compile: the run stops after its first iteration.
  paused = runner.run(exp, tmp_path / 'run', _options(time_budget_s=1e-6),
                      preset='toy', out=io.StringIO())
  assert (paused.status, paused.end_iteration) == ('paused', 1)
  assert campaign.checkpointed_iteration(tmp_path / 'run') == 1
  resumed = runner.run(exp, tmp_path / 'run', _options(), resume=True,
                       preset='toy', out=io.StringIO())
  assert (resumed.status, resumed.end_iteration) == ('completed', 6)
  assert _no_wall(_records(tmp_path / 'run')) == _no_wall(
      _records(tmp_path / 'straight'))


@pytest.mark.parametrize('text, seconds', [('90', 90.0), ('90s', 90.0),
                                           ('20m', 1200.0), ('2h', 7200.0),
                                           ('0.5h', 1800.0)])
def test_durations(text, seconds):
  assert configs.parse_duration(text) == seconds


@pytest.mark.parametrize('text', ['0', '-5m', 'inf', 'nan', 'two', '5d', ''])
def test_bad_durations_are_refused(text):
  with pytest.raises(UsageError):
    configs.parse_duration(text)


def _plan(store, runs):
  store.mkdir(parents=True, exist_ok=True)
  (store / 'plan.json').write_text(json.dumps({'runs': runs}))


def test_campaign_starts_and_resumes_runs_and_report_tells_their_state(
    tmp_path, capsys):
  store = tmp_path / 'results'
  _plan(store, [
      dict(experiment='fig_0_0_toy', figure='Fig. 0.0', preset='toy',
           seeds=2, iterations=5, thesis=0.9, departures='a toy'),
      dict(experiment='fig_0_1_toy', figure='Fig. 0.1', preset='toy',
           seeds=1, iterations=4, thesis='the curve', departures=''),
  ])
  # The second run was started before and stopped at iteration 2.
  exp = launcher_toy.build_experiment(launcher_toy.ToyConfig())
  runner.run(exp, store / 'fig_0_1_toy' / 'toy',
             runner.RunOptions(iterations=4, checkpoint_every=2,
                               plot_every=0),
             preset='toy', stop_after=3, out=io.StringIO())
  assert campaign.checkpointed_iteration(store / 'fig_0_1_toy' / 'toy') == 2
  rows = {r['figure']: r for r in campaign.report_rows(store)}
  assert rows['Fig. 0.0']['ours'] == 'not started'
  assert rows['Fig. 0.1']['iteration'] == '2 / 4'

  code = campaign.campaign(store, budget_s=600, launcher=TOY_LAUNCHER,
                           min_share_s=1)
  assert code == 0
  out = capsys.readouterr().out
  # The less advanced run goes first.
  assert out.index('fig_0_0_toy/toy at 0/5') < out.index(
      'fig_0_1_toy/toy at 2/4')
  for name, iterations in (('fig_0_0_toy', 5), ('fig_0_1_toy', 4)):
    assert campaign.checkpointed_iteration(store / name / 'toy') == iterations
  recs = [r for r in _records(store / 'fig_0_0_toy' / 'toy')
          if r['iteration'] == 5]
  want = [r['coverage'] for r in recs]
  assert len(want) == 2
  table = (store / 'README.md').read_text()
  row = next(line for line in table.splitlines() if 'Fig. 0.0' in line)
  assert f'{statistics.fmean(want):.3f} ± {statistics.stdev(want):.3f}' in row
  assert '5 / 5' in row and 'a toy' in row and '| 0.9 |' in row
  assert campaign.campaign(store, budget_s=600, launcher=TOY_LAUNCHER) == 0
  assert 'every planned run' in capsys.readouterr().out


def test_a_signalled_launch_stops_the_campaign_as_interrupted(tmp_path,
                                                               capsys):
  """A launch stopped by a signal (exit 130, checkpointed) ends the
  campaign with 130 and says how to resume, not that the run failed."""
  store = tmp_path / 'results'
  _plan(store, [dict(experiment=f'fig_0_{i}_toy', figure=f'Fig. 0.{i}',
                     preset='toy', seeds=1, iterations=3, thesis=0.9,
                     departures='') for i in range(2)])
  interrupted = (sys.executable, '-c', 'import sys; sys.exit(130)')
  assert campaign.campaign(store, budget_s=600, launcher=interrupted,
                           min_share_s=1) == 130
  captured = capsys.readouterr()
  assert captured.out.count('campaign: fig_0_') == 1  # the second not begun
  assert 'interrupted' in captured.err and 'failed' not in captured.err
  assert (store / 'README.md').is_file()


def test_a_bad_plan_is_one_line(tmp_path):
  with pytest.raises(UsageError, match='no plan.json'):
    campaign.read_plan(tmp_path)
  _plan(tmp_path, [dict(experiment='x', preset='toy', seeds=0, iterations=3,
                        figure='')])
  with pytest.raises(UsageError, match='positive integers'):
    campaign.read_plan(tmp_path)
  _plan(tmp_path, [dict(experiment='x', preset='toy', seeds=1, iterations=3,
                        figure='', colour='red')])
  with pytest.raises(UsageError, match='must be an object'):
    campaign.read_plan(tmp_path)


def test_a_stored_run_checkpoints_every_few_minutes_of_its_last_launch(
    tmp_path):
  def timed(seconds):
    (tmp_path / 'timing.jsonl').write_text(json.dumps(
        dict(compile_s=90.0, steady_iter_s=seconds)) + '\n')
    return campaign.checkpoint_every(tmp_path)

  assert campaign.checkpoint_every(tmp_path) == 10  # never launched
  assert timed(70.0) == 4  # the Ant U-maze on 2 CPU cores: under 5 min lost
  assert timed(400.0) == 1
  assert timed(0.5) == 10
  run = campaign.PlannedRun(experiment='fig_0_0_toy', figure='Fig. 0.0',
                            preset='toy', seeds=1, iterations=5, thesis=0.9,
                            departures='', args=(), after=())
  timed(70.0)
  state = campaign.RunStatus(run, tmp_path, 2, [], None)
  command = campaign.launch_command(state, 60.0, launcher=('train',))
  assert command[command.index('--checkpoint-every') + 1] == '4'


def test_pruning_keeps_the_plot_grid_and_the_latest_pictures(tmp_path):
  # Launches that paused at 26, 63 and 182 drew pictures off the grid.
  (tmp_path / 'config.json').write_text(json.dumps({'plot_every': 30}))
  seed = tmp_path / 'plots' / 'seed_0'
  seed.mkdir(parents=True)
  names = ['coverage.png', 'goals_00026.png', 'goals_00030.png',
           'goals_00063.png', 'coverage_map_00060.png', 'goals_00182.png',
           'goals_00190.png']
  for name in names:
    (seed / name).write_bytes(b'png')
  doomed = campaign.prune_plots(tmp_path)
  assert [p.name for p in doomed] == ['goals_00026.png', 'goals_00063.png',
                                      'goals_00182.png']
  assert sorted(p.name for p in seed.iterdir()) == [
      'coverage.png', 'coverage_map_00060.png', 'goals_00030.png',
      'goals_00190.png']
  assert campaign.prune_plots(tmp_path) == []
