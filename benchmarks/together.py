"""A figure's methods as one compiled program, against one process each.

The methods of a figure that share a task (Goal GAN and Uniform on the
point mass) are run two ways, each in a fresh process with the persistent
compilation cache off, one after the other on the same device:
  separate   one process per preset, running the launcher's N-seed sweep
             program of that preset (`train.runner.programs`);
  together   one process running `mjx_scales.sweep.together` of the presets'
             trainers, so methods x seeds are one program.
For each: init compile (trace + compile + run of init), first iteration
(compile + run) and steady seconds per outer iteration (median of
--repeats); the separate rows are summed over the presets, which is what
running them one after the other costs (side by side on the same cores
they would share the device instead).

Usage:
  python benchmarks/together.py goalgan_point2d uniform_point2d --seeds 2 \
      --repeats 3 --json out.json [--set num_envs=16 ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from train import xla_workarounds  # noqa: E402
import jax  # noqa: E402

from benchmarks import outer_iteration  # noqa: E402
from benchmarks import throughput  # noqa: E402
from mjx_scales import sweep  # noqa: E402
from train import presets  # noqa: E402
from train import runner  # noqa: E402
from train.errors import UsageError  # noqa: E402


def _experiment(names, pairs):
  """The Experiment of one preset, or of `sweep.together` of several (the
  first preset's Experiment with the combined trainer)."""
  exps = {}
  for name in names:
    config = outer_iteration._configured(name, pairs)  # pylint: disable=protected-access
    config.validate()
    exps[name] = presets.build_experiment(config, name)
  first = exps[names[0]]
  if len(names) == 1:
    return first
  return dataclasses.replace(first, trainer=sweep.together(
      {name: exp.trainer for name, exp in exps.items()}))


def time_program(names, pairs, seeds: int, repeats: int) -> dict:
  """Compile and steady seconds of the N-seed program of `names` (one
  preset, or several together), in this process."""
  exp = _experiment(names, pairs)
  options = runner.RunOptions(iterations=1, seeds=seeds, base_seed=0)
  keys = runner.seed_keys(options)
  init_fn, step_fn = runner.programs(exp, seeds)
  _, metrics, init_s, first_s, iter_s = outer_iteration.timed_programs(
      init_fn, step_fn, keys, repeats)
  steps = exp.env_steps_per_iteration * seeds
  task = {k: float(v.mean()) for k, v in metrics.items()
          if isinstance(k, str) and k.split('/')[0] == exp.task_metric.split(
              '/')[0]}
  return {'mode': 'together' if len(names) > 1 else 'separate',
          'presets': list(names), 'device': jax.devices()[0].device_kind,
          'seeds': seeds, 'init_compile_s': init_s,
          'first_iteration_s': first_s, 'iteration_s': iter_s,
          'env_steps_per_iteration': steps, 'env_steps_per_s': steps / iter_s,
          'task_metric_after': task}


def _child(names, args) -> dict:
  """time_program in a fresh process, without the persistent cache."""
  cmd = [sys.executable, os.path.abspath(__file__), *names, '--in-process',
         '--seeds', str(args.seeds), '--repeats', str(args.repeats)]
  if args.set:
    cmd += ['--set', *args.set]
  env = dict(os.environ, **{runner.JAX_CACHE_ENV: 'off'})
  start = time.perf_counter()
  out = subprocess.run(cmd, env=env, check=True, capture_output=True,
                       text=True).stdout
  row = json.loads(out.strip().splitlines()[-1])
  row['process_s'] = time.perf_counter() - start
  return row


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument('presets', nargs='+')
  parser.add_argument('--seeds', type=int, default=2)
  parser.add_argument('--repeats', type=int, default=3)
  parser.add_argument('--set', nargs='*', default=[],
                      help='config overrides key=value, for every preset')
  parser.add_argument('--json', default='')
  parser.add_argument('--in-process', action='store_true',
                      help='time these presets (together if several) here')
  args = parser.parse_args(argv)
  for name in args.presets:
    if name not in presets.PRESETS:
      parser.error(f'unknown preset {name!r}')
  try:
    _experiment(args.presets, args.set)
  except (UsageError, ValueError) as e:
    parser.error(str(e))
  if args.in_process:
    xla_workarounds.avoid_cpu_deadlock()
    print(json.dumps(time_program(args.presets, args.set, args.seeds,
                                  args.repeats)), flush=True)
    return 0
  if len(args.presets) < 2:
    parser.error('give two or more presets to run together')
  rows = []
  for name in args.presets:
    rows.append(_child([name], args))
    print(json.dumps(rows[-1]), flush=True)
  separate = {'mode': 'separate (sum)', 'presets': list(args.presets),
              'device': rows[0]['device'], 'seeds': args.seeds}
  for col in ('init_compile_s', 'first_iteration_s', 'iteration_s',
              'env_steps_per_iteration', 'process_s'):
    separate[col] = sum(r[col] for r in rows)
  separate['env_steps_per_s'] = (separate['env_steps_per_iteration']
                                 / separate['iteration_s'])
  rows.append(separate)
  rows.append(_child(args.presets, args))
  print(json.dumps(rows[-1]), flush=True)
  for row in rows:
    row['label'] = row['mode'] + (
        '' if row['mode'] == 'separate (sum)' or len(row['presets']) > 1
        else f' {row["presets"][0]}')
  cols = ['label', 'seeds', 'init_compile_s', 'first_iteration_s',
          'iteration_s', 'env_steps_per_s', 'process_s']
  throughput.report(rows, cols, f'device: {rows[0]["device"]}', args.json,
                    width=24)
  return 0


if __name__ == '__main__':
  sys.exit(main())
