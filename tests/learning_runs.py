"""Short training runs of a preset, launched as a user launches them.

`train(name, overrides, iterations)` runs `python -m train NAME
<overrides> --iterations N` in a temporary folder (first the pretraining
run a manager preset loads, where it needs one) and returns its
metrics.jsonl rows, per seed, in iteration order. Learning tests compare a
metric early in such a run with the same metric later.
"""

from __future__ import annotations

import json
import pathlib
import statistics
import tempfile
from typing import Any, Sequence

from tests.golden import harness


def train(name: str, overrides: dict[str, Any], iterations: int,
          extra: Sequence[str] = (),
          skill_overrides: dict[str, Any] | None = None,
          skill_iterations: int = 1) -> dict[int, list[dict[str, Any]]]:
  """seed -> metrics.jsonl rows of a short run of preset `name`.

  Args:
    name: the preset.
    overrides: launcher flags (`{'num_envs': 16}` is `--num_envs 16`).
    iterations: outer iterations.
    extra: further launcher arguments, e.g. ('--seeds', '2').
    skill_overrides: the pretraining run's flags, for presets that load
      skills (default: the golden records' small sizes).
    skill_iterations: the pretraining run's iterations.
  """
  with tempfile.TemporaryDirectory(prefix=f'learning_{name}_') as tmp:
    tmp = pathlib.Path(tmp)
    skill_flags = []
    if harness._needs_skills(name):  # pylint: disable=protected-access
      skill, flags = harness._skill_source(name)  # pylint: disable=protected-access
      small = (harness.small_overrides(skill) if skill_overrides is None
               else skill_overrides)
      harness._launch([skill, *harness.flags(small), *flags,  # pylint: disable=protected-access
                       '--iterations', str(skill_iterations),
                       '--checkpoint-every', '0', '--plot-every', '0',
                       '--run-dir', str(tmp / 'skills')])
      skill_flags = ['--skill_run', str(tmp / 'skills')]
    harness._launch([name, *harness.flags(overrides), *skill_flags, *extra,  # pylint: disable=protected-access
                     '--iterations', str(iterations),
                     '--checkpoint-every', '0', '--plot-every', '0',
                     '--run-dir', str(tmp / 'run')])
    rows = [json.loads(line) for line in
            (tmp / 'run' / 'metrics.jsonl').read_text().splitlines() if line]
  out: dict[int, list[dict[str, Any]]] = {}
  for row in rows:
    out.setdefault(int(row.get('seed', 0)), []).append(row)
  for seed_rows in out.values():
    seed_rows.sort(key=lambda r: r['iteration'])
  return out


def series(runs: dict[int, list[dict[str, Any]]], key: str) -> list[float]:
  """The mean over seeds of metric `key`, per iteration that logged it."""
  by_iteration: dict[int, list[float]] = {}
  for seed_rows in runs.values():
    for row in seed_rows:
      if key in row and row[key] is not None:
        by_iteration.setdefault(row['iteration'], []).append(float(row[key]))
  return [statistics.fmean(v) for _, v in sorted(by_iteration.items())]


def early_late(values: Sequence[float], window: int) -> tuple[float, float]:
  """The means of the first and of the last `window` values."""
  if len(values) < 2 * window:
    raise ValueError(f'{len(values)} values, fewer than two windows of '
                     f'{window}')
  return (statistics.fmean(values[:window]),
          statistics.fmean(values[-window:]))


def trained_early_late(name: str, overrides: dict[str, Any],
                       iterations: int, key: str, window: int,
                       extra: Sequence[str] = ('--seeds', '1')
                       ) -> tuple[float, float]:
  """A one-seed run's metric `key` over its first and its last `window`
  iterations (every iteration must log it); prints the whole series."""
  values = series(train(name, overrides, iterations, extra=extra), key)
  assert len(values) == iterations, values
  early, late = early_late(values, window)
  print(f'{name} {key}: {[round(v, 3) for v in values]}; '
        f'early {early:.3f} late {late:.3f}')
  return early, late
