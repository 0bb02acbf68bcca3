"""metrics.jsonl and TensorBoard records: what a carried task metric does."""

from __future__ import annotations

import struct

from tensorboardX.proto import event_pb2

from train.plots import goal_plots
from train.plots import learning_curve
from train import metrics_log


def _scalars(logdir):
  """[(tag, step, value)] of every scalar in a TensorBoard event file."""
  out = []
  for path in logdir.glob('events.out.tfevents.*'):
    data = path.read_bytes()
    pos = 0
    while pos < len(data):
      # TFRecord: length (u64), its crc (u32), the event, its crc (u32).
      (length,) = struct.unpack('<Q', data[pos:pos + 8])
      event = event_pb2.Event.FromString(data[pos + 12:pos + 12 + length])
      pos += 12 + length + 4
      for value in event.summary.value:
        out.append((value.tag, event.step, value.simple_value))
  return out


def test_measured_reads_eval_iteration():
  assert metrics_log.measured({'iteration': 5, 'eval_iteration': 5})
  assert not metrics_log.measured({'iteration': 6, 'eval_iteration': 5})
  # Experiments that evaluate every iteration write no eval_iteration.
  assert metrics_log.measured({'iteration': 6})


def test_tensorboard_skips_a_carried_task_metric(tmp_path):
  tb = metrics_log.TensorBoard(tmp_path, [0], None, task_metric='coverage')
  tb.write([{'iteration': it, 'seed': 0, 'eval_iteration': at,
             'coverage': cov, 'loss': float(it)}
            for it, at, cov in [(1, 0, 0.0), (2, 2, 0.5), (3, 2, 0.5)]])
  tb.close()
  scalars = _scalars(tmp_path)
  assert [(s, v) for t, s, v in scalars if t == 'coverage'] == [(2, 0.5)]
  assert [s for t, s, _ in scalars if t == 'loss'] == [1, 2, 3]


def _carried_history():
  """Two seeds, evaluated every 2 iterations, carried in between."""
  return [{'iteration': i, 'seed': s, 'eval_iteration': i - i % 2,
           'env_steps': 100 * i,
           'coverage': 0.1 * (i - i % 2) + s}
          for i in range(1, 6) for s in (0, 1)]


def test_curves_keep_only_measured_values_per_seed():
  series = learning_curve.measured_series(_carried_history(), 'coverage')
  assert sorted(series) == [0, 1]
  assert [r['iteration'] for r in series[1]] == [2, 4]
  assert [r['coverage'] for r in series[1]] == [1.2, 1.4]


def test_run_folder_plots_leave_no_partial_file(tmp_path):
  # The goal/start curve and the learning curve write through a temporary
  # file and a rename, so a kill never leaves a half-written PNG.
  goal_plots.plot_curve(str(tmp_path / 'coverage.png'), _carried_history())
  learning_curve.plot(tmp_path, _carried_history(), 'coverage', 'toy')
  names = sorted(p.name for p in tmp_path.iterdir())
  assert names == ['coverage.png', learning_curve.FILENAME]
