"""Env and training throughput against the raw MJX stepping limit and a peer.

For each task and batch size, in one process on one device:
  raw_mjx     vmapped `mjx.step` of the same model, same substeps (the limit);
  task_step   our `env.step` (obs, reward, success, termination) under vmap;
  brax_wrap   our env through Brax's training wrappers (episode + auto-reset),
              the peer pipeline users drive Playground/Brax envs with;
  brax_ant    (Ant tasks) Brax's own MJX Ant, `brax.envs.get_environment`,
              through the same wrappers: the peer env;
  train       full training throughput: rollout + GAE + PPO update, env steps
              per second of wall time;
  compile_s   first call (trace + compile + run) of the training iteration.

Usage:
  python benchmarks/throughput.py --tasks point_2d,ant_u_maze \
      --batch 1024,4096,16384,65536 --unroll 100 --json out.json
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
import jax.numpy as jp  # noqa: E402
from mujoco import mjx  # noqa: E402

import envs  # noqa: E402
from mjx_scales import agent, networks, ppo, rollout  # noqa: E402


REPEATS = 3


def _time(fn, *args, repeats: int | None = None):
  """(first-call seconds, median steady seconds)."""
  repeats = REPEATS if repeats is None else repeats
  start = time.perf_counter()
  jax.block_until_ready(fn(*args))
  first = time.perf_counter() - start
  if repeats == 0:  # --compile-only: warm the persistent cache.
    return first, first
  times = []
  for _ in range(repeats):
    start = time.perf_counter()
    jax.block_until_ready(fn(*args))
    times.append(time.perf_counter() - start)
  return first, sorted(times)[len(times) // 2]


def _batched_states(env, batch: int, key):
  keys = jax.random.split(key, batch)
  return jax.jit(jax.vmap(env.reset))(keys)


def uniform_controls(key, shape):
  return jax.random.uniform(key, shape, minval=-1.0, maxval=1.0)


def bench_raw(env, batch: int, unroll: int, key,
              controls=uniform_controls) -> float:
  """Steps/s of vmapped `mjx.step` driven by `controls(key, [batch, nu])`."""
  model = env.mjx_model
  n_sub = env.config.n_substeps
  data = _batched_states(env, batch, key).pipeline_state
  action_size = env.action_size

  @jax.jit
  def run(data, key):
    def body(d, k):
      d = d.replace(ctrl=controls(k, (batch, action_size)))
      for _ in range(n_sub):
        d = jax.vmap(mjx.step, in_axes=(None, 0))(model, d)
      return d, None
    return jax.lax.scan(body, data, jax.random.split(key, unroll))[0]

  _, steady = _time(run, data, key)
  return batch * unroll / steady


def bench_env(step_fn, state, action_size: int, batch: int, unroll: int,
              key) -> float:
  @jax.jit
  def run(state, key):
    def body(s, k):
      a = jax.random.uniform(k, (batch, action_size), minval=-1.0, maxval=1.0)
      return step_fn(s, a), None
    return jax.lax.scan(body, state, jax.random.split(key, unroll))[0]

  _, steady = _time(run, state, key)
  return batch * unroll / steady


def bench_brax_wrappers(env, batch: int, unroll: int, key) -> float:
  from brax.envs.wrappers import training as brax_training
  wrapped = brax_training.wrap(env, episode_length=env.config.episode_length)
  state = jax.jit(wrapped.reset)(jax.random.split(key, batch))
  return bench_env(wrapped.step, state, env.action_size, batch, unroll, key)


def bench_brax_ant(batch: int, unroll: int, key) -> float:
  from brax import envs as brax_envs
  from brax.envs.wrappers import training as brax_training
  peer = brax_training.wrap(brax_envs.get_environment('ant', backend='mjx'),
                            episode_length=1000)
  state = jax.jit(peer.reset)(jax.random.split(key, batch))
  return bench_env(peer.step, state, peer.action_size, batch, unroll, key)


def bench_train(env, batch: int, unroll: int, key):
  """One policy iteration: `unroll` steps of `batch` envs, GAE, PPO update."""
  nets = networks.ActorCritic(
      networks.gaussian_policy(env.observation_size, env.action_size, (64, 64)),
      networks.value_net(env.observation_size, (64, 64)))
  optimizer = ppo.make_ppo(nets, ppo.PPOConfig(epochs=4, num_minibatches=4))
  policy = agent.make_policy(nets)
  params = agent.init_params(nets, env.observation_size, key)
  opt_state = optimizer.init(params)
  goals = (env.sample_goals(key, batch) if env.goal_size
           else jp.zeros((batch, 0)))
  tasks = env.make_tasks(key, goals)

  @jax.jit
  def iteration(params, opt_state, key):
    run_key, update_key = jax.random.split(key)
    traj, final, alive = rollout.run_episodes(env, policy, params, tasks,
                                              run_key, unroll)
    batch_ = agent.make_batch(nets, params, traj, final.obs, alive, 0.99,
                              0.95, True)
    params, opt_state, _ = optimizer.update(params, opt_state, batch_,
                                            update_key)
    return agent.update_obs_stats(params, batch_), opt_state

  first, steady = _time(iteration, params, opt_state, key)
  return batch * unroll / steady, first


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument('--tasks', default='point_2d,ant_u_maze')
  parser.add_argument('--batch', default='1024,4096,16384,65536')
  parser.add_argument('--unroll', type=int, default=100)
  parser.add_argument('--skip-peer', action='store_true')
  parser.add_argument('--json', default='')
  parser.add_argument('--compile-only', action='store_true',
                      help='one call per program: fills the compilation '
                      'cache (timings are then first-call times)')
  args = parser.parse_args(argv)
  xla_workarounds.avoid_cpu_deadlock()  # before JAX starts a backend
  global REPEATS
  REPEATS = 0 if args.compile_only else 3
  cache = os.environ.get('MJX_SCALES_JAX_CACHE',
                         os.path.expanduser('~/.cache/mjx_scales/jax'))
  jax.config.update('jax_compilation_cache_dir', cache)
  jax.config.update('jax_persistent_cache_min_compile_time_secs', 0.0)
  device = jax.devices()[0].device_kind
  rows = []
  key = jax.random.PRNGKey(0)
  for task in args.tasks.split(','):
    env = envs.make(task)
    for batch in [int(b) for b in args.batch.split(',')]:
      row = {'task': task, 'batch': batch, 'device': device,
             'unroll': args.unroll}
      row['raw_mjx'] = bench_raw(env, batch, args.unroll, key)
      state = _batched_states(env, batch, key)
      row['task_step'] = bench_env(jax.vmap(env.step), state, env.action_size,
                                   batch, args.unroll, key)
      if not args.skip_peer:
        row['brax_wrap'] = bench_brax_wrappers(env, batch, args.unroll, key)
        if task.startswith('ant'):
          row['brax_ant'] = bench_brax_ant(batch, args.unroll, key)
      row['train'], row['compile_s'] = bench_train(env, batch, args.unroll,
                                                   key)
      row['train_over_raw'] = row['train'] / row['raw_mjx']
      rows.append(row)
      print(json.dumps(row), flush=True)
  report(rows, ['task', 'batch', 'raw_mjx', 'task_step', 'brax_wrap',
                'brax_ant', 'train', 'train_over_raw', 'compile_s'],
         f'device: {rows[0]["device"] if rows else "?"} '
         '(steps/s; train = rollout + GAE + PPO update)', args.json, 14)
  return 0


def report(rows, cols, header: str, json_path: str | None,
           width: int = 18) -> None:
  """Prints `header` and a plain-text table of `cols` of `rows` (floats to 4
  significant digits, missing cells blank); writes the rows as JSON too."""
  print(f'\n{header}')
  print(' | '.join(f'{c:>{width}}' for c in cols))
  for row in rows:
    cells = [row.get(c, '') for c in cols]
    print(' | '.join(f'{v:>{width}.4g}' if isinstance(v, float)
                     else f'{v!s:>{width}}' for v in cells))
  if json_path:
    with open(json_path, 'w') as f:
      json.dump(rows, f, indent=1)


if __name__ == '__main__':
  sys.exit(main())
