"""`python -m train.tables.guapo_table RUN_DIR ...`: Table 4.1 from GUAPO run folders.

For each run (every seed of it): the greedy trials of its last iteration,
as Table 4.1's rows: insertion success, steps to insert (over the trials
that inserted), and how often the peg entered S_u and hat S_u. Printed as
a markdown table, one column per run, labelled by preset and the fields it
was launched with that differ from the preset's own.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from train import compare

ROWS = (('success', 'success rate'), ('steps', 'steps to insert'),
        ('in_region', 'in S_u'), ('in_estimated_region', 'in hat S_u'),
        ('localized', 'hole localised'))


def table(run_dirs) -> str:
  columns = []
  for run_dir in run_dirs:
    preset, _, per_seed = compare.load_run(run_dir)
    last = [rows[max(rows)] for rows in per_seed.values() if rows]
    if not last:
      raise ValueError(f'{run_dir} has no metrics yet')
    cells = []
    for key, _ in ROWS:
      values = np.array([row.get(key, np.nan) for row in last], float)
      if key == 'steps':  # over the seeds whose trials inserted
        values = values[np.array([row.get('success', 0) for row in last])
                        > 0]
      cells.append('n/a' if not values.size or np.isnan(values).all()
                   else f'{np.nanmean(values):.3g}')
    iteration = max(row['iteration'] for row in last)
    columns.append((f'{preset} (it {iteration}, {len(last)} seed'
                    f'{"s" if len(last) > 1 else ""})', cells))
  lines = ['| | ' + ' | '.join(name for name, _ in columns) + ' |',
           '|---' * (len(columns) + 1) + '|']
  for k, (_, label) in enumerate(ROWS):
    lines.append(f'| {label} | ' + ' | '.join(c[k] for _, c in columns)
                 + ' |')
  return '\n'.join(lines)


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(prog='python -m train.tables.guapo_table',
                                   description=__doc__.splitlines()[0])
  parser.add_argument('runs', nargs='+', help='run folders')
  args = parser.parse_args(argv)
  try:
    print(table(args.runs))
  except ValueError as err:
    print(f'error: {err}', file=sys.stderr)
    return 2
  return 0


if __name__ == '__main__':
  sys.exit(main())
