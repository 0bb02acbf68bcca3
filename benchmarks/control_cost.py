"""Raw MJX stepping rate under different control laws, one task and batch.

MJX's Newton solver is a `while_loop` that stops at its tolerance; under
`vmap` it runs until the batch's slowest env converges, so a contact model's
step cost depends on the controls. `bench_raw` (the raw column of every
table) uses uniform controls in [-1, 1]; this shows how far that reference
moves with the controls.

Usage:
  python benchmarks/control_cost.py --task ant_u_maze --batch 128 --steps 50
"""

from __future__ import annotations

import argparse
import functools
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from train import xla_workarounds  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jp  # noqa: E402

import envs  # noqa: E402
from benchmarks import throughput  # noqa: E402

LAWS = ('uniform', 'normal_0.3', 'zero')


def controls(law: str, key, shape):
  if law == 'uniform':
    return throughput.uniform_controls(key, shape)
  if law == 'normal_0.3':
    return jp.clip(0.3 * jax.random.normal(key, shape), -1.0, 1.0)
  return jp.zeros(shape)


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument('--task', default='ant_u_maze')
  parser.add_argument('--batch', type=int, default=128)
  parser.add_argument('--steps', type=int, default=50)
  parser.add_argument('--json', default='')
  args = parser.parse_args(argv)
  xla_workarounds.avoid_cpu_deadlock()  # before JAX starts a backend
  if args.batch < 1 or args.steps < 1:
    parser.error('--batch and --steps must be >= 1')
  try:
    env = envs.make(args.task)
  except KeyError as err:
    parser.error(str(err.args[0]) if err.args else str(err))
  key = jax.random.PRNGKey(0)
  rows = [{'task': args.task, 'batch': args.batch, 'controls': law,
           'steps_per_s': throughput.bench_raw(
               env, args.batch, args.steps, key,
               functools.partial(controls, law))}
          for law in LAWS]
  throughput.report(rows, ['task', 'batch', 'controls', 'steps_per_s'],
                    f'device: {jax.devices()[0].device_kind}', args.json)
  return 0


if __name__ == '__main__':
  sys.exit(main())
