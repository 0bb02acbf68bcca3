"""`python -m train evaluate RUN_DIR`: a checkpoint's task metric, measured afresh.

Training logs its task metric (coverage, success from rho_0) every
`eval_every` iterations with one episode per test point. This restores any
checkpoint of a run folder, each seed of a sweep in turn, and measures the
metric again on the preset's test points with as many episodes per point
as asked, stochastic or deterministic. It prints one row per seed next to
what metrics.jsonl logged at that iteration, and writes nothing into the
run folder. `--set FIELD=VALUE` measures the checkpoint under a changed
config (e.g. a perturbed robot, `--set mass_scale=1.5`: HiPPO's zero-shot
transfer, Table 2.1); a change to what the state holds fails the restore.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import pathlib
import sys
from typing import Any, Sequence

from train import arguments
from train import configs
from train import metrics_log
from train import run_folder
from train import run_state
from train.errors import UsageError


def _parser() -> argparse.ArgumentParser:
  parser = arguments.OneLineParser(
      prog='python -m train evaluate',
      description='Measure the task metric of a run\'s checkpoint afresh, '
      'per seed; writes nothing into the run folder.')
  parser.add_argument('run_dir', help='a run folder')
  parser.add_argument('--checkpoint', type=int, default=None,
                      help='the iteration to restore (default: the latest)')
  parser.add_argument('--episodes', type=int, default=10,
                      help='episodes per test point (default 10)')
  parser.add_argument('--deterministic', action='store_true',
                      help='act with the policy mean (default: sample, as '
                      'training evaluates)')
  parser.add_argument('--key', type=int, default=0,
                      help='PRNG seed of the evaluation episodes')
  parser.add_argument('--json', default=None,
                      help='also write the results, per test point, here')
  parser.add_argument('--set', nargs='*', default=[], metavar='FIELD=VALUE',
                      help='measure under these config changes (e.g. '
                      'mass_scale=1.5)')
  return parser


def parse_settings(pairs: Sequence[str]) -> dict[str, str]:
  """{'FIELD': 'VALUE'} from `FIELD=VALUE` strings."""
  out = {}
  for pair in pairs:
    key, sep, value = pair.partition('=')
    if not sep or not key:
      raise UsageError(f'--set {pair!r}: expected FIELD=VALUE')
    out[key] = value
  return out


def _logged(run_dir: pathlib.Path, iteration: int, metric: str,
            eval_every: int | None) -> dict[int, tuple[float, int]]:
  """{seed: (value, iteration measured at)} metrics.jsonl has at iteration.

  Runs older than the eval_iteration field measured every `eval_every`.
  """
  from mjx_scales import curriculum_training  # pylint: disable=import-outside-toplevel
  measured_at = iteration
  if eval_every:
    measured_at = curriculum_training.last_eval_iteration(iteration, eval_every)
  out = {}
  path = run_dir / run_folder.METRICS
  if not path.is_file():
    return out
  with open(path) as f:
    for line in f:
      try:
        row = json.loads(line)
      except ValueError:
        continue  # a line cut by a kill: not ours to judge here
      if row.get('iteration') == iteration and metric in row:
        out[row.get('seed', 0)] = (
            row[metric], row.get(metrics_log.EVAL_ITERATION, measured_at))
  return out


def _registry(registry: Any) -> Any:
  """`registry`, else every preset (train/presets/__init__.py)."""
  if registry is not None:
    return registry
  # The presets import envs, whose dependencies print import chatter on
  # stdout; keep it off the table and the one-line errors.
  with contextlib.redirect_stdout(io.StringIO()):
    from train import presets  # pylint: disable=import-outside-toplevel
  return presets


def load_run_experiment(run_dir: pathlib.Path, registry: Any = None,
                        verb: str = 'evaluate',
                        overrides: dict[str, str] | None = None):
  """`run_state.load_run_experiment`, by default over every preset."""
  return run_state.load_run_experiment(run_dir, _registry(registry), verb,
                                       overrides)


def load_run_state(run_dir: pathlib.Path, checkpoint: int | None,
                   registry: Any = None, verb: str = 'evaluate',
                   loaded=None):
  """`run_state.load_run_state`, by default over every preset."""
  return run_state.load_run_state(run_dir, checkpoint, _registry(registry),
                                  verb, loaded)


def load_acting(run_dir: pathlib.Path, checkpoint: int | None,
                seed_index: int, verb: str, registry: Any = None):
  """(record, exp, step, one seed's train state) of a run folder."""
  import jax  # pylint: disable=import-outside-toplevel
  loaded = load_run_experiment(run_dir, registry, verb)
  record, _, exp = loaded
  if exp.acting is None:
    raise UsageError(f'preset {record["preset"]!r} has no acting policy to '
                     f'{verb}')
  record, _, exp, step, state, options = load_run_state(
      run_dir, checkpoint, registry, verb, loaded=loaded)
  if not 0 <= seed_index < options.seeds:
    raise UsageError(f'--seed-index {seed_index} is not in the run\'s '
                     f'{options.seeds} seeds')
  if options.seeds > 1:
    state = jax.tree.map(lambda x: x[seed_index], state)
  return record, exp, step, state


def evaluate_run(run_dir: pathlib.Path, checkpoint: int | None,
                 episodes: int, deterministic: bool, key: int,
                 registry: Any = None,
                 overrides: dict[str, str] | None = None) -> dict[str, Any]:
  """Restores a checkpoint and measures each seed's task metric afresh
  (under `overrides`, FIELD -> text, of the run's config).

  Returns:
    {'preset', 'metric', 'checkpoint', 'episodes', 'deterministic', 'key',
     'overrides', 'seeds': [{'seed', 'value', 'logged', 'logged_at',
     'per_point'}]}.

  Raises:
    UsageError: not a run folder, no such checkpoint, or a preset without
      an evaluation.
  """
  loaded = load_run_experiment(run_dir, registry, overrides=overrides)
  record, _, exp = loaded
  name = record['preset']
  # Checked before the checkpoints are read.
  if exp.evaluate is None:
    raise UsageError(f'preset {name!r} has no evaluation to run afresh; its '
                     f'{exp.task_metric!r} is in metrics.jsonl')
  record, config, exp, step, state, options = load_run_state(
      run_dir, checkpoint, registry, loaded=loaded)
  import jax  # pylint: disable=import-outside-toplevel
  from train import runner  # pylint: disable=import-outside-toplevel
  measure = jax.jit(exp.evaluate, static_argnums=(2, 3))
  logged = _logged(run_dir, step, exp.task_metric,
                   configs.value_of(config, 'eval_every'))
  rows = []
  for i, seed in enumerate(runner.seed_list(options)):
    one = state if options.seeds == 1 else jax.tree.map(lambda x: x[i], state)
    eval_key = jax.random.fold_in(jax.random.PRNGKey(key), seed)
    per_point = jax.device_get(measure(one, eval_key, episodes,
                                       deterministic))
    value, at = logged.get(seed, (None, None))
    rows.append({'seed': seed, 'value': float(per_point.mean()),
                 'logged': value, 'logged_at': at,
                 'per_point': [float(v) for v in per_point]})
  return {'preset': name, 'metric': exp.task_metric, 'checkpoint': step,
          'episodes': episodes, 'deterministic': deterministic, 'key': key,
          'overrides': dict(overrides or {}), 'seeds': rows}


def _table(result: dict[str, Any]) -> str:
  metric = result['metric']
  points = len(result['seeds'][0]['per_point'])
  policy = 'deterministic' if result['deterministic'] else 'stochastic'
  changed = ''.join(f', {k}={v}' for k, v in result['overrides'].items())
  lines = [f"{result['preset']}, checkpoint {result['checkpoint']}: "
           f"{points} test points x {result['episodes']} episodes, "
           f'{policy} policy{changed}',
           f'| seed | {metric} afresh | logged at {result["checkpoint"]} |',
           '|---|---|---|']
  for row in result['seeds']:
    logged = '-'
    if row['logged'] is not None:
      logged = f"{row['logged']:.3f}"
      if row['logged_at'] != result['checkpoint']:
        logged += f" (measured at {row['logged_at']})"
    lines.append(f"| {row['seed']} | {row['value']:.3f} | {logged} |")
  return '\n'.join(lines)


def main(argv: Sequence[str], registry: Any = None) -> int:
  args = _parser().parse_args(list(argv))
  if args.episodes < 1:
    raise UsageError(f'--episodes must be at least 1, got {args.episodes}')
  run_dir = pathlib.Path(args.run_dir)
  if args.json is not None:
    out = pathlib.Path(args.json).absolute()
    if run_dir.absolute() in out.parents:
      raise UsageError('--json must be outside the run folder (evaluate '
                       'writes nothing into it)')
  overrides = parse_settings(args.set)
  result = evaluate_run(run_dir, args.checkpoint, args.episodes,
                        args.deterministic, args.key, registry, overrides)
  print(_table(result))
  if args.json is not None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + '.tmp')
    tmp.write_text(json.dumps(result, indent=1))
    os.replace(tmp, out)
  sys.stdout.flush()
  return 0
