"""Seconds per compiled outer iteration of a preset, against raw MJX stepping.

For each preset: compile time of init and of the first outer iteration
(with the part of it spent tracing and lowering, which the compilation
cache does not skip), steady seconds per outer iteration (median of
--repeats), the env steps it simulates per second, and raw vmapped
`mjx.step` of the same model at the same batch (episodes per policy
iteration) and horizon, measured in the same process. The programs are
the launcher's (`train.runner.programs`); `--seeds N` times the vmapped
N-seed sweep program instead of one seed's.

Usage:
  python benchmarks/outer_iteration.py goalgan_point2d goalgan_ant_maze \
      --repeats 3 --seeds 1 --json out.json [--set num_envs=400 ...]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from train import xla_workarounds  # noqa: E402
import jax  # noqa: E402

from benchmarks import throughput  # noqa: E402
from mjx_scales import trainer as trainer_lib  # noqa: E402
from train import configs  # noqa: E402
from train import presets  # noqa: E402
from train import runner  # noqa: E402
from train.errors import UsageError  # noqa: E402


def steady_iterations(step, state, repeats: int):
  """Runs `repeats` more compiled outer iterations from `state`:
  (state, last metrics, median seconds per iteration)."""
  times, metrics = [], None
  for _ in range(repeats):
    start = time.perf_counter()
    state, metrics = jax.block_until_ready(step(state))
    times.append(time.perf_counter() - start)
  return state, metrics, sorted(times)[len(times) // 2]


def timed_programs(init_fn, step_fn, keys, repeats: int):
  """Jits and runs a run's init and outer iteration: (state, last metrics,
  init s, first iteration s, steady s per iteration); the first two
  include their compile."""
  start = time.perf_counter()
  state = jax.block_until_ready(jax.jit(init_fn)(keys))
  init_s = time.perf_counter() - start
  step = jax.jit(step_fn)
  start = time.perf_counter()
  state, metrics = jax.block_until_ready(step(state))
  first_s = time.perf_counter() - start
  state, metrics, iter_s = steady_iterations(step, state, repeats)
  return state, metrics, init_s, first_s, iter_s


def _configured(name: str, pairs) -> object:
  """The preset's config with `--set FIELD=VALUE` pairs, parsed as the
  launcher parses its flags."""
  overrides = {}
  for pair in pairs:
    key, sep, value = pair.partition('=')
    if not sep:
      raise UsageError(f'--set {pair!r}: expected FIELD=VALUE')
    overrides[key] = value
  return configs.apply_overrides(presets.PRESETS[name](), overrides, name)


def bench_preset(name: str, config, seeds: int, repeats: int):
  exp = presets.build_experiment(config, name)
  # The launcher's own programs and keys, so this times what a run runs.
  options = runner.RunOptions(iterations=config.iterations, seeds=seeds,
                              base_seed=config.seed)
  keys = runner.seed_keys(options)
  init_fn, step_fn = runner.programs(exp, seeds)
  # Tracing (Python) is timed apart from XLA's compile: the compilation
  # cache skips the compile on a second launch, not the trace.
  start = time.perf_counter()
  lowered = jax.jit(init_fn).trace(keys).lower()
  init_trace_s = time.perf_counter() - start
  init = lowered.compile()
  state = jax.block_until_ready(init(keys))
  init_s = time.perf_counter() - start
  start = time.perf_counter()
  lowered = jax.jit(step_fn).trace(state).lower()
  step_trace_s = time.perf_counter() - start
  step = lowered.compile()
  state, metrics = jax.block_until_ready(step(state))
  first_s = time.perf_counter() - start
  state, metrics, iter_s = steady_iterations(step, state, repeats)
  env = config.env.make()
  training = trainer_lib.resolve_horizon(config.training, env)
  horizon = training.horizon
  raw = throughput.bench_raw(env, training.num_envs * seeds, horizon,
                             jax.random.PRNGKey(0))
  steps = exp.env_steps_per_iteration * seeds
  return {'preset': name, 'device': jax.devices()[0].device_kind,
          'seeds': seeds, 'num_envs': training.num_envs, 'horizon': horizon,
          'init_trace_s': init_trace_s, 'init_compile_s': init_s,
          'step_trace_s': step_trace_s, 'first_iteration_s': first_s,
          'iteration_s': iter_s, 'env_steps_per_iteration': steps,
          'env_steps_per_s': steps / iter_s, 'raw_mjx_steps_per_s': raw,
          'fraction_of_raw': steps / iter_s / raw,
          'task_metric': exp.task_metric,
          'task_metric_after': float(metrics[exp.task_metric].mean())}


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument('presets', nargs='+')
  parser.add_argument('--seeds', type=int, default=1)
  parser.add_argument('--repeats', type=int, default=3)
  parser.add_argument('--set', nargs='*', default=[],
                      help='config overrides key=value')
  parser.add_argument('--json', default='')
  args = parser.parse_args(argv)
  xla_workarounds.avoid_cpu_deadlock()  # before JAX starts a backend
  runner.enable_compilation_cache()
  rows = []
  configured = {}
  for name in args.presets:  # every bad argument before anything compiles
    if name not in presets.PRESETS:
      parser.error(f'unknown preset {name!r}')
    try:
      configured[name] = _configured(name, args.set)
      configured[name].validate()
    except (UsageError, ValueError) as e:
      parser.error(f'{name}: {e}')
  for name in args.presets:
    row = bench_preset(name, configured[name], args.seeds, args.repeats)
    rows.append(row)
    print(json.dumps(row), flush=True)
  cols = ['preset', 'seeds', 'num_envs', 'init_compile_s', 'step_trace_s',
          'first_iteration_s', 'iteration_s', 'env_steps_per_s',
          'raw_mjx_steps_per_s', 'fraction_of_raw']
  throughput.report(rows, cols, f'device: {rows[0]["device"]}', args.json)
  return 0


if __name__ == '__main__':
  sys.exit(main())
