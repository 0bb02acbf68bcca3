"""Brownian start expansion (Procedure 6) in states/s, against raw MJX stepping.

For each task and rollout count, in one process on one device:
  sample_nearby  one jitted SampleNearby call from the goal state: reset
                 vmapped envs to pool states, T_B Brownian steps, record every
                 visited state, subsample; states visited per second;
  raw_mjx        vmapped `mjx.step` of the same model at the same batch (the
                 rollouts of one wave) for T_B steps: the stepping limit;
  compile_s      first call (trace + compile + run) of sample_nearby.

Usage:
  python benchmarks/brownian.py --tasks point_g_maze,arm_key \
      --rollouts 200,2000,20000 --horizon 50 --rounds 4 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from train import xla_workarounds  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jp  # noqa: E402

import envs  # noqa: E402
from benchmarks import throughput  # noqa: E402
from mjx_scales.curricula import brownian  # noqa: E402


def bench_sample_nearby(env, rollouts: int, horizon: int, rounds: int,
                        key) -> dict:
  nearby = brownian.make_sample_nearby(env, horizon=horizon,
                                       num_rollouts=rollouts, rounds=rounds)
  goal = jp.asarray(env.goal_state_qpos())
  seeds = jp.broadcast_to(goal, (300, goal.shape[0]))
  valid = jp.zeros((300,), bool).at[0].set(True)
  run = jax.jit(lambda k: nearby(k, seeds, valid, 200))
  first, steady = throughput._time(run, key)  # pylint: disable=protected-access
  return {'compile_s': first, 'sample_nearby_s': steady,
          'states_per_s': rollouts * horizon / steady}


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument('--tasks', default='point_g_maze')
  parser.add_argument('--rollouts', default='200,2000')
  parser.add_argument('--horizon', type=int, default=50)
  parser.add_argument('--rounds', type=int, default=4)
  parser.add_argument('--json', default='')
  args = parser.parse_args(argv)
  xla_workarounds.avoid_cpu_deadlock()  # before JAX starts a backend
  cache = os.environ.get('MJX_SCALES_JAX_CACHE',
                         os.path.expanduser('~/.cache/mjx_scales/jax'))
  jax.config.update('jax_compilation_cache_dir', cache)
  device = jax.devices()[0].device_kind
  rows = []
  for task in args.tasks.split(','):
    env = envs.make(task)
    for rollouts in (int(r) for r in args.rollouts.split(',')):
      key = jax.random.PRNGKey(0)
      row = {'task': task, 'device': device, 'rollouts': rollouts,
             'horizon': args.horizon, 'rounds': args.rounds}
      row.update(bench_sample_nearby(env, rollouts, args.horizon,
                                     args.rounds, key))
      row['raw_mjx_steps_per_s'] = throughput.bench_raw(
          env, rollouts // args.rounds, args.horizon, key)
      row['fraction_of_raw'] = row['states_per_s'] / row['raw_mjx_steps_per_s']
      rows.append(row)
      print(json.dumps(row), flush=True)
  cols = ['task', 'rollouts', 'states_per_s', 'raw_mjx_steps_per_s',
          'fraction_of_raw', 'sample_nearby_s', 'compile_s']
  throughput.report(rows, cols, f'device: {device}  (T_B = {args.horizon}, '
                    f'{args.rounds} waves)', args.json, 19)
  return 0


if __name__ == '__main__':
  sys.exit(main())
