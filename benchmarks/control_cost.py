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
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import jax.numpy as jp  # noqa: E402
from mujoco import mjx  # noqa: E402

import envs  # noqa: E402
from benchmarks import throughput  # noqa: E402

LAWS = ('uniform', 'normal_0.3', 'zero')


def controls(law: str, key, shape):
  if law == 'uniform':
    return jax.random.uniform(key, shape, minval=-1.0, maxval=1.0)
  if law == 'normal_0.3':
    return jp.clip(0.3 * jax.random.normal(key, shape), -1.0, 1.0)
  return jp.zeros(shape)


def bench_law(env, law: str, batch: int, steps: int, key) -> float:
  model = env.mjx_model
  data = jax.jit(jax.vmap(env.reset))(jax.random.split(key, batch))
  data = data.pipeline_state

  @jax.jit
  def run(data, key):
    def body(d, k):
      d = d.replace(ctrl=controls(law, k, (batch, env.action_size)))
      for _ in range(env.config.n_substeps):
        d = jax.vmap(mjx.step, in_axes=(None, 0))(model, d)
      return d, None
    return jax.lax.scan(body, data, jax.random.split(key, steps))[0]

  _, steady = throughput._time(run, data, key)
  return batch * steps / steady


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument('--task', default='ant_u_maze')
  parser.add_argument('--batch', type=int, default=128)
  parser.add_argument('--steps', type=int, default=50)
  parser.add_argument('--json', default='')
  args = parser.parse_args(argv)
  env = envs.make(args.task)
  key = jax.random.PRNGKey(0)
  rows = [{'task': args.task, 'batch': args.batch, 'controls': law,
           'steps_per_s': bench_law(env, law, args.batch, args.steps, key)}
          for law in LAWS]
  throughput.report(rows, ['task', 'batch', 'controls', 'steps_per_s'],
                    f'device: {jax.devices()[0].device_kind}', args.json)
  return 0


if __name__ == '__main__':
  sys.exit(main())
