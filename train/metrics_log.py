"""metrics.jsonl and TensorBoard: the per-iteration record of a run.

Each line of metrics.jsonl is one outer iteration of one seed:
`iteration` (1-based count of completed iterations), `seed`, `env_steps`
(this seed's env steps so far), the experiment's scalar metrics, and the
wall-clock fields `wall_s` (seconds since the run began, summed over its
launches), `iter_s` (this iteration) and `env_steps_per_s` (this seed's
steps over `iter_s`). Non-finite floats are written as NaN/Infinity, which
Python's json reads back.
"""

from __future__ import annotations

import json
import os
import pathlib
from typing import Any, Iterable

from train.errors import UsageError

# The iteration at which a record's task metric was measured: experiments
# that evaluate every k iterations carry the last value in between.
EVAL_ITERATION = 'eval_iteration'


def measured(record: dict[str, Any]) -> bool:
  """Whether the record's task metric was measured at its own iteration."""
  return record.get(EVAL_ITERATION, record['iteration']) == record['iteration']


# Fields that depend on the machine and the moment, not on the experiment:
# a resumed run matches an uninterrupted one everywhere else.
WALL_CLOCK_FIELDS = ('wall_s', 'iter_s', 'env_steps_per_s')
# Fields the launcher writes; an experiment metric of the same name loses.
RESERVED = ('iteration', 'seed', 'env_steps') + WALL_CLOCK_FIELDS


def read_until(path: pathlib.Path, iteration: int,
               num_seeds: int) -> tuple[list[dict[str, Any]], int]:
  """The lines of iterations <= `iteration`, checked, and their byte length.

  Writes nothing, so that a failed resume leaves the file as it was.

  Args:
    path: metrics.jsonl.
    iteration: the checkpointed iteration the run resumes from.
    num_seeds: lines per iteration.

  Returns:
    (records, size): the kept records, and the byte offset where they end
    (truncate the file there to drop the iterations after the checkpoint).

  Raises:
    UsageError: the file lacks some of those iterations or is garbled within
      them.
  """
  if not path.exists():
    if iteration == 0:
      return [], 0
    raise UsageError(f'cannot resume: {path} is missing but the checkpoint is '
                     f'at iteration {iteration}')
  data = path.read_bytes()
  records, offset = [], 0
  while offset < len(data):
    end = data.find(b'\n', offset)
    if end == -1:
      break  # a line torn by a kill; it is past any checkpoint
    try:
      record = json.loads(data[offset:end])
      it = int(record['iteration'])
    except (ValueError, KeyError, TypeError):
      raise UsageError(f'cannot resume: {path} has a garbled line at byte '
                       f'{offset}') from None
    if it > iteration:
      break
    records.append(record)
    offset = end + 1
  expected = iteration * num_seeds
  if len(records) != expected or (records and
                                  records[-1]['iteration'] != iteration):
    raise UsageError(f'cannot resume: {path} holds {len(records)} lines up to '
                     f'iteration {iteration}, expected {expected}; it does not '
                     'match the checkpoint')
  return records, offset


class MetricsLog:
  """Appends lines to metrics.jsonl, flushed per iteration.

  Flushing hands every completed iteration to the OS, so a SIGKILL loses no
  line; `sync()` (called at checkpoints) also survives a power cut.
  """

  def __init__(self, path: pathlib.Path, truncate_at: int | None = None):
    if truncate_at is not None and path.exists():
      # Drop only the iterations after the checkpoint; the bytes before it
      # stay exactly as they were.
      os.truncate(path, truncate_at)
    self._file = open(path, 'a')

  def write(self, records: Iterable[dict[str, Any]]) -> None:
    self._file.write(''.join(json.dumps(r) + '\n' for r in records))
    self._file.flush()

  def sync(self) -> None:
    os.fsync(self._file.fileno())

  def close(self) -> None:
    self._file.close()


class TensorBoard:
  """One SummaryWriter per seed: tb/ for one seed, tb/seed_<s>/ for sweeps."""

  def __init__(self, tb_dir: pathlib.Path, seeds: list[int],
               purge_step: int | None, task_metric: str | None = None):
    # pylint: disable-next=g-import-not-at-top
    from tensorboardX import SummaryWriter
    self._task_metric = task_metric  # written only where measured
    self._writers = {}
    for seed in seeds:
      logdir = tb_dir if len(seeds) == 1 else tb_dir / f'seed_{seed}'
      # purge_step hides, in TensorBoard, what a killed launch logged after
      # the checkpoint this one resumes from.
      self._writers[seed] = SummaryWriter(str(logdir), purge_step=purge_step)

  def write(self, records: Iterable[dict[str, Any]]) -> None:
    for record in records:
      writer = self._writers[record['seed']]
      step = record['iteration']
      carried = not measured(record)
      for key, value in record.items():
        if key in ('iteration', 'seed') or (carried and
                                            key == self._task_metric):
          continue
        if isinstance(value, (bool, int, float)):
          writer.add_scalar(key, float(value), global_step=step)

  def flush(self) -> None:
    for writer in self._writers.values():
      writer.flush()

  def close(self) -> None:
    for writer in self._writers.values():
      writer.close()
