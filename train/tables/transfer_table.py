"""`python -m train.tables.transfer_table RUN_DIR ...`: Table 2.1's zero-shot transfer.

For each HiPPO or flat run folder (Snake or Ant Gather): the mean return of
its latest checkpoint over `--episodes` (25, the thesis's) fresh episodes,
in the training env ("initial") and with one dynamics multiplier at a time
raised to `--scale` (1.5, the original's perturbed variants in
docs/reference-facts.md): mass, joint damping, inertia, friction. The policy is
never updated; each cell is `python -m train evaluate RUN --set FIELD=S`.
Printed as markdown, one row per run and seed, each perturbed cell with
its change from the initial return, as the thesis prints them.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

from train import evaluate
from train.errors import UsageError

# (column, the HiPPO config's setting it raises, by its short form).
PERTURBATIONS = (('mass', 'mass_scale'), ('dampening', 'damping_scale'),
                 ('inertia', 'inertia_scale'), ('friction', 'friction_scale'))


def measure(run_dir: pathlib.Path, episodes: int, scale: float, key: int,
            deterministic: bool = False) -> dict:
  """{'preset', 'checkpoint', 'seeds': {seed: {column: mean return}}}."""
  columns = [('initial', {})] + [
      (column, {field: repr(scale)}) for column, field in PERTURBATIONS]
  out = {'seeds': {}}
  for column, overrides in columns:
    result = evaluate.evaluate_run(run_dir, None, episodes, deterministic,
                                   key, overrides=overrides)
    if result['metric'] != 'return':
      raise UsageError(f'{run_dir} reports {result["metric"]!r}, not a '
                       'return: Table 2.1 is for Gather runs')
    out.update(preset=result['preset'], checkpoint=result['checkpoint'])
    for row in result['seeds']:
      out['seeds'].setdefault(row['seed'], {})[column] = row['value']
  return out


def table(results: list[dict], scale: float, episodes: int) -> str:
  names = ['initial'] + [c for c, _ in PERTURBATIONS]
  lines = [f'Zero-shot transfer, mean return over {episodes} episodes; '
           f'each perturbation x{scale:g}',
           '| run | seed | checkpoint | ' + ' | '.join(names) + ' |',
           '|---' * (len(names) + 3) + '|']
  for res in results:
    for seed, row in sorted(res['seeds'].items()):
      base = row['initial']
      cells = [f'{base:.2f}']
      for name in names[1:]:
        change = (f' ({100 * (row[name] - base) / abs(base):+.0f}%)'
                  if base else '')
        cells.append(f'{row[name]:.2f}{change}')
      lines.append(f'| {res["preset"]} | {seed} | {res["checkpoint"]} | '
                   + ' | '.join(cells) + ' |')
  return '\n'.join(lines)


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(prog='python -m train.tables.transfer_table',
                                   description=__doc__.splitlines()[0])
  parser.add_argument('runs', nargs='+', help='HiPPO / flat run folders')
  parser.add_argument('--episodes', type=int, default=25)
  parser.add_argument('--scale', type=float, default=1.5,
                      help='the multiplier of each perturbation (default 1.5)')
  parser.add_argument('--key', type=int, default=0)
  parser.add_argument('--deterministic', action='store_true')
  parser.add_argument('--json', default=None, help='also write the numbers')
  args = parser.parse_args(argv)
  try:
    if args.episodes < 1 or not args.scale > 0:
      raise UsageError('need --episodes >= 1 and --scale > 0')
    results = [dict(measure(pathlib.Path(r), args.episodes, args.scale,
                            args.key, args.deterministic), run=r)
               for r in args.runs]
  except UsageError as err:
    print(f'error: {err}', file=sys.stderr)
    return 2
  print(table(results, args.scale, args.episodes))
  if args.json:
    pathlib.Path(args.json).write_text(json.dumps(
        {'scale': args.scale, 'episodes': args.episodes, 'runs': results},
        indent=1))
  return 0


if __name__ == '__main__':
  sys.exit(main())
