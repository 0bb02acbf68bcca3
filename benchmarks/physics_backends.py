"""MuJoCo C (`physics='c'`) against MJX (`physics='mjx'`) on this device.

One run, one table each, in one process:

1. Env steps/s per task and batch: `env.step` under `vmap` and `lax.scan`
   with each backend (observation, reward, success, termination included),
   and vmapped raw `mjx.step` of the same model and substeps (MJX's limit).
   The C env's steps are host callbacks inside the compiled scan.
2. Per preset: compile seconds of init and of the first outer iteration,
   and steady seconds per outer iteration, with each backend
   (benchmarks/outer_iteration.py's machinery: the launcher's programs).
   The presets run smaller than their defaults (`PRESET_SETTINGS`, in the
   JSON), so that MJX's iterations fit the run.

Usage:
  python benchmarks/physics_backends.py \
      [--tasks ant_u_maze,arm_key] [--batches 128,1024] \
      [--presets goalgan_ant_maze] [--json out.json]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from train import xla_workarounds  # noqa: E402
import jax  # noqa: E402
from mujoco import mjx  # noqa: E402

from benchmarks import outer_iteration  # noqa: E402
import envs  # noqa: E402
from envs import c_physics  # noqa: E402
from train import presets  # noqa: E402
from train import runner  # noqa: E402

TASKS = ('ant_u_maze', 'ant_free', 'arm_key', 'arm_ring_peg', 'snake_gather',
         'peg_insertion')
BATCHES = (128, 1024)
PRESETS = ('goalgan_ant_maze', 'brownian_key', 'hippo_snake_gather')
# Smaller than the presets' defaults, so that an MJX outer iteration takes
# seconds to a minute here; the same settings for both backends.
PRESET_SETTINGS = {
    'goalgan_ant_maze': {'num_envs': '64', 'horizon': '100'},
    'brownian_key': {'num_envs': '64', 'horizon': '100',
                     'brownian_rollouts': '64', 'brownian_rounds': '2',
                     'num_eval_starts': '64'},
    'hippo_snake_gather': {'horizon': '400'},
}
# Steps per timed call; calls repeat until MIN_SECONDS have passed.
UNROLL = 10
MIN_SECONDS = 2.0


def _timed(fn, *args) -> tuple[float, float, int]:
  """(first call s, steady s per call, calls timed)."""
  start = time.perf_counter()
  out = jax.block_until_ready(fn(*args))
  first = time.perf_counter() - start
  calls, start = 0, time.perf_counter()
  while calls < 2 or time.perf_counter() - start < MIN_SECONDS:
    out = jax.block_until_ready(fn(*args))
    calls += 1
  del out
  return first, (time.perf_counter() - start) / calls, calls


def _actions(key, batch: int, size: int) -> jax.Array:
  return jax.random.uniform(key, (batch, size), minval=-1.0, maxval=1.0)


def bench_env(env, batch: int, key) -> dict:
  states = jax.jit(jax.vmap(env.reset))(jax.random.split(key, batch))

  @jax.jit
  def run(state, key):
    def body(s, k):
      return jax.vmap(env.step)(s, _actions(k, batch, env.action_size)), None
    return jax.lax.scan(body, state, jax.random.split(key, UNROLL))[0]

  first, steady, calls = _timed(run, states, key)
  return {'steps_per_s': batch * UNROLL / steady, 'first_call_s': first,
          'calls': calls}


def bench_raw(env, batch: int, key) -> dict:
  model, n_sub = env.mjx_model, env.config.n_substeps
  data = jax.jit(jax.vmap(env.reset))(jax.random.split(key, batch)).data

  @jax.jit
  def run(data, key):
    def body(d, k):
      d = d.replace(ctrl=_actions(k, batch, env.action_size))
      for _ in range(n_sub):
        d = jax.vmap(mjx.step, in_axes=(None, 0))(model, d)
      return d, None
    return jax.lax.scan(body, data, jax.random.split(key, UNROLL))[0]

  first, steady, calls = _timed(run, data, key)
  return {'steps_per_s': batch * UNROLL / steady, 'first_call_s': first,
          'calls': calls}


def step_rows(tasks, batches, rows=None, save=lambda: None) -> list[dict]:
  rows, key = [] if rows is None else rows, jax.random.PRNGKey(0)
  for task in tasks:
    c_env = envs.make(task, physics='c')
    mjx_env = envs.make(task, physics='mjx')
    for batch in batches:
      # The host's 1-minute load before and after the row: on a shared
      # host, a row timed beside other jobs shows it.
      row = {'task': task, 'batch': batch,
             'substeps': c_env.config.n_substeps,
             'load_before': os.getloadavg()[0]}
      for name, fn, env in (('c', bench_env, c_env),
                            ('mjx', bench_env, mjx_env),
                            ('raw_mjx', bench_raw, mjx_env)):
        result = fn(env, batch, key)
        row[name] = result['steps_per_s']
        row[f'{name}_first_call_s'] = result['first_call_s']
      row['load_after'] = os.getloadavg()[0]
      row['c_over_mjx'] = row['c'] / row['mjx']
      row['c_over_raw_mjx'] = row['c'] / row['raw_mjx']
      rows.append(row)
      print(json.dumps(row), flush=True)
      save()
  return rows


def preset_rows(names, backends=('c', 'mjx'), rows=None,
                save=lambda: None) -> list[dict]:
  rows = [] if rows is None else rows
  for name in names:
    for physics in backends:
      settings = dict(PRESET_SETTINGS.get(name, {}), physics=physics)
      config = outer_iteration._configured(  # pylint: disable=protected-access
          name, [f'{k}={v}' for k, v in settings.items()])
      load = os.getloadavg()[0]
      row = outer_iteration.bench_preset(name, config, seeds=1, repeats=1)
      row = {'preset': name, 'physics': physics, 'settings': settings,
             'load_before': load, 'load_after': os.getloadavg()[0],
             **{k: v for k, v in row.items() if k != 'preset'}}
      rows.append(row)
      print(json.dumps(row), flush=True)
      save()
  for row in rows:
    mjx_row = [r for r in rows if r['preset'] == row['preset']
               and r['physics'] == 'mjx']
    if row['physics'] == 'c' and mjx_row:
      row['mjx_over_c_iteration'] = (mjx_row[0]['iteration_s']
                                     / row['iteration_s'])
  return rows


def markdown(step, outer, header: str) -> str:
  lines = [header, '',
           '| task | batch | physics=c | physics=mjx | raw mjx.step | c / mjx '
           '| first call s (c / mjx / raw) | load |',
           '|---|---|---|---|---|---|---|---|']
  for r in step:
    lines.append(f"| {r['task']} | {r['batch']} | {r['c']:,.0f} | "
                 f"{r['mjx']:,.0f} | {r['raw_mjx']:,.0f} | "
                 f"{r['c_over_mjx']:.1f}x | {r['c_first_call_s']:.0f} / "
                 f"{r['mjx_first_call_s']:.0f} / {r['raw_mjx_first_call_s']:.0f}"
                 f" | {r.get('load_before', 0):.1f}-{r.get('load_after', 0):.1f}"
                 " |")
  if outer:
    lines += ['', '| preset (reduced) | physics | init compile s | first '
              'iteration s | iteration s | env steps/s | load |',
              '|---|---|---|---|---|---|---|']
    for r in outer:
      lines.append(f"| {r['preset']} | {r['physics']} | "
                   f"{r['init_compile_s']:.1f} | {r['first_iteration_s']:.1f}"
                   f" | {r['iteration_s']:.1f} | {r['env_steps_per_s']:,.0f} |"
                   f" {r.get('load_before', 0):.1f}-"
                   f"{r.get('load_after', 0):.1f} |")
  return '\n'.join(lines)


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument('--tasks', default=','.join(TASKS))
  parser.add_argument('--batches', default=','.join(map(str, BATCHES)))
  parser.add_argument('--presets', default=','.join(PRESETS),
                      help="comma list; '' for none")
  parser.add_argument('--preset-physics', default='c,mjx',
                      help='backends of the outer-iteration rows')
  parser.add_argument('--note', default='',
                      help='recorded in the JSON (e.g. how shared the CPU is)')
  parser.add_argument('--json', default='')
  args = parser.parse_args(argv)
  xla_workarounds.avoid_cpu_deadlock()  # before JAX starts a backend
  runner.enable_compilation_cache()
  tasks = [t for t in args.tasks.split(',') if t]
  for task in tasks:
    if task not in envs.ALL_ENVS:
      parser.error(f'unknown task {task!r}')
  names = [p for p in args.presets.split(',') if p]
  for name in names:
    if name not in presets.PRESETS:
      parser.error(f'unknown preset {name!r}')
  batches = [int(b) for b in args.batches.split(',') if b]
  start = time.perf_counter()
  device = jax.devices()[0].device_kind
  step, outer = [], []
  result = {
      'device': device, 'cpu_count': os.cpu_count(),
      'c_threads': c_physics.default_threads(),
      'date': datetime.date.today().isoformat(), 'note': args.note,
      'unroll': UNROLL, 'jax': jax.__version__,
      'preset_settings': {n: PRESET_SETTINGS.get(n, {}) for n in names},
      'env_steps_per_s': step, 'outer_iteration': outer,
  }

  def save():  # after every row, so that a cut-short run keeps its rows
    result['total_s'] = time.perf_counter() - start
    result['markdown'] = markdown(
        step, outer, f'device: {device}, {os.cpu_count()} CPUs, '
        f'{result["date"]}; env steps/s')
    if args.json:
      with open(args.json, 'w') as f:
        json.dump(result, f, indent=1)

  step_rows(tasks, batches, step, save)
  preset_rows(names, args.preset_physics.split(','), outer, save)
  save()
  print('\n' + result['markdown'])
  return 0


if __name__ == '__main__':
  sys.exit(main())
