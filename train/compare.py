"""`python -m train compare RUN_DIR ... --out DIR`: curves and tables across runs.

Runs are grouped by preset (config.json) and, where runs of one preset were
launched with different overrides, by those overrides too (the group's
label names them: `goalgan_point6d goal_noise=0.1`). Each group's curve is
drawn as the mean over its seeds (every seed of every run folder) with a
one-standard-deviation band, against outer iterations. The table lists each
group's final value as mean +- std, plus the task. Runs on the N-dimensional
point mass (tasks point_Nd) also give Fig. 3.7: final values by method and N,
as grouped bars and as a table with one column per N. `--at N` cuts every
curve at outer iteration N, so runs of different lengths compare at one
iteration (a baseline run to 100 beside Goal GAN runs to 200).
"""

from __future__ import annotations

import collections
import contextlib
import functools
import io
import json
import os
import re
import sys

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from train import arguments  # noqa: E402
from train import configs  # noqa: E402
from train.plots import learning_curve  # noqa: E402
from train import metrics_log  # noqa: E402
from train.errors import UsageError  # noqa: E402


# Fields that tell seeds and run lengths apart, not variants.
_NOT_A_VARIANT = frozenset({'seed', 'iterations', 'eval_every'})


def load_run(run_dir: str):
  """(preset, config fields, {seed: {iteration: metrics}}) of one run folder."""
  config_path = os.path.join(run_dir, 'config.json')
  metrics_path = os.path.join(run_dir, 'metrics.jsonl')
  if not (os.path.isfile(config_path) and os.path.isfile(metrics_path)):
    raise ValueError(f'{run_dir} is not a run folder (needs config.json and '
                     'metrics.jsonl)')
  with open(config_path) as f:
    config = json.load(f)
  task_metric = config.get('task_metric')
  per_seed = collections.defaultdict(dict)
  with open(metrics_path) as f:
    for line in f:
      line = line.strip()
      if line:
        row = json.loads(line)
        if not metrics_log.measured(row):
          # Carried from the last evaluation, not measured here.
          row.pop(task_metric, None)
        per_seed[(run_dir, row.get('seed', 0))][row['iteration']] = row
  preset = config.get('preset', os.path.basename(run_dir))
  return preset, comparable_config(preset, config.get('config', {})), per_seed


def comparable_config(preset: str, config: dict) -> dict:
  """config.json's `config` as {key: value}, one key per setting, so that
  runs saved flat and runs saved as a config tree compare field by field.

  A tree's leaf is keyed by its last component where no other leaf shares
  it, else by its dotted path; a flat record of a preset that is now a tree
  is first read onto the tree through its short forms.
  """
  cls = None
  if not any(isinstance(v, dict) for v in config.values()):
    cls = _tree_class(preset)
    if cls is None:
      return config
    try:
      config = configs.as_tree_data(cls, config)
    except UsageError:  # predates the tree: compare it as it is
      return config
  leaves = configs._flatten(config)  # pylint: disable=protected-access
  last = collections.Counter(k.rsplit('.', 1)[-1] for k in leaves)
  return {(k.rsplit('.', 1)[-1] if last[k.rsplit('.', 1)[-1]] == 1 else k): v
          for k, v in leaves.items()}


@functools.lru_cache(maxsize=None)
def _tree_class(preset: str):
  """The config-tree class of preset `preset`, or None (a flat preset, or
  one this version does not have)."""
  from train import registry  # pylint: disable=import-outside-toplevel
  # The presets import envs, whose dependencies print import chatter.
  with contextlib.redirect_stdout(io.StringIO()):
    from train import presets  # pylint: disable=import-outside-toplevel
  entries = presets.PRESETS
  if preset not in entries or isinstance(entries[preset], type):
    return None
  return registry.config_type(entries[preset])


def _variant_labels(runs):
  """One label per run: its preset, plus the fields its preset's runs differ in.

  A field a run's config lacks (an older run folder) counts as the value it
  ran with, the base config's default.
  """
  keys = collections.defaultdict(set)
  for preset, config, _ in runs:
    keys[preset].update(k for k in config
                        if k.rsplit('.', 1)[-1] not in _NOT_A_VARIANT)
  fields = collections.defaultdict(dict)
  for preset, config, _ in runs:
    for key in keys[preset]:
      fields[preset].setdefault(key, set()).add(
          json.dumps(_value(config, key)))
  labels = []
  for preset, config, _ in runs:
    differ = sorted(k for k, v in fields[preset].items() if len(v) > 1)
    extra = [f'{k}={_short(_value(config, k))}' for k in differ]
    labels.append(' '.join([preset] + extra))
  return labels


def _value(config, key):
  # Only a run that lacks the field pays for importing the presets.
  return config[key] if key in config else _introduced_default(key)


def _introduced_default(key):
  """The value a run folder older than field `key` ran with.

  A new config field enters with the base config's default, which keeps the
  old behaviour; a preset may change it later (point6d's episodes_per_env),
  so the base config's value is used, not the preset's.
  """
  from train import presets  # pylint: disable=import-outside-toplevel
  for base in (presets.goal.BASE, presets.start.BASE):
    values = comparable_config('', configs.to_json(base))
    if key in values:
      return values[key]
  return None


def _short(value):
  if isinstance(value, list):
    return ','.join(str(v) for v in value)
  return str(value)


def group_runs(run_dirs):
  runs = [load_run(run_dir) for run_dir in run_dirs]
  groups = collections.OrderedDict()
  for label, (_, config, per_seed) in zip(_variant_labels(runs), runs):
    group = groups.setdefault(label, {'task': config.get('task', ''),
                                      'seeds': {}})
    group['seeds'].update(per_seed)
  return groups


def curve(seeds: dict, metric: str, at: int | None = None):
  """(iterations, [S, I] values) over the iterations every seed has.

  With `at`, only iterations up to `at` count.
  """
  common = sorted(set.intersection(*[
      {i for i, r in rows.items() if metric in r and (at is None or i <= at)}
      for rows in seeds.values()]))
  values = np.array([[rows[i][metric] for i in common]
                     for rows in seeds.values()])
  return np.array(common), values


def by_dimension(finals):
  """{method: {N: (mean, std)}} of the point_Nd groups, for Fig. 3.7.

  finals: {group label: (task, mean, std)}; a group's method is its label
  without the `_pointNd` of its preset (overrides stay in the label).
  """
  table = collections.OrderedDict()
  for label, (task, mean, std) in finals.items():
    match = re.fullmatch(r'point_(\d+)d', task)
    if not match:
      continue
    n = int(match.group(1))
    method = re.sub(rf'_point{n}d\b', '', label, count=1)
    table.setdefault(method, {})[n] = (mean, std)
  return table


def _plot_by_dimension(table, metric, out_dir):
  dims = sorted({n for row in table.values() for n in row})
  width = 0.8 / len(table)
  fig, ax = plt.subplots(figsize=(6, 4))
  for k, (method, row) in enumerate(table.items()):
    xs = [i + (k - (len(table) - 1) / 2) * width
          for i, n in enumerate(dims) if n in row]
    ax.bar(xs, [row[n][0] for n in dims if n in row], width,
           yerr=[row[n][1] for n in dims if n in row], capsize=3,
           label=method)
  ax.set_xticks(range(len(dims)), [f'N = {n}' for n in dims])
  ax.set_ylabel(f'final {metric}')
  ax.set_ylim(0, 1.05)
  ax.grid(alpha=0.3, axis='y')
  ax.legend(fontsize=7)
  fig.tight_layout()
  learning_curve.save_figure(
      fig, os.path.join(out_dir, f'{metric}_by_dimension.png'), dpi=110)
  plt.close(fig)


def _dimension_table(table, at=None):
  dims = sorted({n for row in table.values() for n in row})
  lines = ['| method | ' + ' | '.join(f'N = {n}' for n in dims) + ' |',
           '|---|' + '---|' * len(dims)]
  for method, row in table.items():
    cells = [f'{row[n][0]:.3f} +- {row[n][1]:.3f}' if n in row else '-'
             for n in dims]
    lines.append(f'| {method} | ' + ' | '.join(cells) + ' |')
  upto = '' if at is None else f' up to {at}'
  lines.append(f'\nEach value is at the last iteration{upto} all seeds of its '
               'group reached (the table above gives it).')
  return '\n'.join(lines)


def _task_metric(run_dir: str) -> str:
  """The metric a run folder's config.json names ('coverage' if none)."""
  with open(os.path.join(run_dir, 'config.json')) as f:
    return json.load(f).get('task_metric') or 'coverage'


def main(argv) -> int:
  parser = arguments.OneLineParser(prog='python -m train compare',
                                   description=__doc__.splitlines()[0])
  parser.add_argument('runs', nargs='+', help='run folders')
  parser.add_argument('--metric', default=None,
                      help="default: the first run's task metric")
  parser.add_argument('--out', required=True, help='folder for PNG + table')
  parser.add_argument('--at', type=int, default=None, metavar='N',
                      help='cut every curve at outer iteration N')
  args = parser.parse_args(argv)
  if args.at is not None and args.at < 0:
    print(f'error: --at must be >= 0, got {args.at}', file=sys.stderr)
    return 2
  try:
    groups = group_runs(args.runs)
  except (ValueError, json.JSONDecodeError) as err:
    print(f'error: {err}', file=sys.stderr)
    return 2
  if args.metric is None:
    args.metric = _task_metric(args.runs[0])
  if not any(curve(g['seeds'], args.metric, args.at)[0].size
             for g in groups.values()):
    print(f'error: no run has the metric {args.metric!r} (goal runs log '
          "'coverage', start runs 'success_rho0'; pick one with --metric)",
          file=sys.stderr)
    return 2
  os.makedirs(args.out, exist_ok=True)
  fig, ax = plt.subplots(figsize=(6, 4))
  lines = [f'| preset | task | seeds | final {args.metric} (mean +- std) |',
           '|---|---|---|---|']
  finals = {}
  for preset, group in groups.items():
    iters, values = curve(group['seeds'], args.metric, args.at)
    if not len(iters):
      continue
    mean, std = values.mean(0), values.std(0)
    ax.plot(iters, mean, label=preset)
    ax.fill_between(iters, mean - std, mean + std, alpha=0.2)
    lines.append(f'| {preset} | {group["task"]} | {values.shape[0]} | '
                 f'{mean[-1]:.3f} +- {std[-1]:.3f} (it {iters[-1]}) |')
    finals[preset] = (group['task'], float(mean[-1]), float(std[-1]))
  ax.set_xlabel('outer iteration')
  ax.set_ylabel(args.metric)
  ax.grid(alpha=0.3)
  ax.legend(fontsize=7)
  fig.tight_layout()
  learning_curve.save_figure(
      fig, os.path.join(args.out, f'{args.metric}_curves.png'), dpi=110)
  plt.close(fig)
  table = '\n'.join(lines)
  dims = by_dimension(finals)
  if dims:
    _plot_by_dimension(dims, args.metric, args.out)
    table += '\n\n' + _dimension_table(dims, args.at)
  with open(os.path.join(args.out, f'{args.metric}_table.md'), 'w') as f:
    f.write(table + '\n')
  print(table)
  return 0


if __name__ == '__main__':
  sys.exit(main(sys.argv[1:]))
