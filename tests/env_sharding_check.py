"""Env sharding against one device, in a process that sees 4 CPU devices.

Run by tests/test_env_sharding.py with
`--xla_force_host_platform_device_count=4`; prints one JSON object:

  step:    point_ppo's outer iteration (the curriculum trainer of
           mjx_scales/curriculum_training.py) from one state, on one device and
           with its 8 envs split over 4 devices: the largest relative
           difference of any metric and of any parameter, and how many
           all-reduces XLA put into each compiled program.
  control: the policy and value gradients of one rollout, whole on one
           device, split over 4 devices by XLA, and computed from one
           device's envs only (what a missing reduction gives): each one's
           largest relative difference from the whole.
  mesh:    the launcher's resolved mesh for --seeds 2 --env-devices 2.
"""

from __future__ import annotations

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

# pylint: disable=g-import-not-at-top,wrong-import-position
import jax
import jax.numpy as jp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec as P

from mjx_scales import agent, rollout, sharding
from train import presets, runner
from train.presets import goal as goal_presets
# pylint: enable=g-import-not-at-top,wrong-import-position

TINY = dict(num_envs=8, policy_iterations=2, horizon=20, num_goals=16,
            num_new_goals=8, eval_every=1, ppo_minibatches=2)
DEVICES = 4


def rel_diff(a, b) -> float:
  """Largest |a - b| over the leaves, relative to max(|a|, 1e-3)."""
  worst = 0.0
  for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    scale = np.maximum(np.abs(x), 1e-3)
    worst = max(worst, float(np.max(np.abs(x - y) / scale, initial=0.0)))
  return worst


def all_reduces(compiled) -> int:
  return compiled.as_text().count('all-reduce(')


def check_step() -> dict:
  config = presets.PRESETS['point_ppo'](**TINY)
  exp = presets.build_experiment(config, 'point_ppo')
  state = jax.jit(exp.init)(jax.random.PRNGKey(0))
  whole = jax.jit(exp.step).lower(state).compile()
  mesh = sharding.make_mesh(DEVICES, env_devices=DEVICES)
  state_split = jax.device_put(state, sharding.replicated(mesh))
  split = jax.jit(sharding.env_program(exp.step, mesh)).lower(
      state_split).compile()
  (s1, m1), (s2, m2) = whole(state), split(state_split)
  # The state leaves laid out as it came in: the compiled step takes it
  # again (brownian_gmaze's evaluation, left split by env, once made the
  # second launcher iteration fail).
  split(s2)
  scalars = {k: v for k, v in m1.items() if np.ndim(v) == 0}
  return {'metrics': rel_diff(scalars, {k: m2[k] for k in scalars}),
          'params': rel_diff(s1.params, s2.params),
          'all_reduces_whole': all_reduces(whole),
          'all_reduces_split': all_reduces(split),
          'num_metrics': len(scalars)}


def check_control() -> dict:
  """Gradients of one rollout's policy surrogate and value loss."""
  config = presets.PRESETS['point_ppo'](**TINY)
  env = goal_presets.make_env(config)
  nets = goal_presets.make_nets(config, env)
  training = config.training
  key = jax.random.PRNGKey(1)
  params = agent.init_params(nets, env.observation_size, key)
  goal_key, task_key, run_key = jax.random.split(key, 3)
  tasks = env.make_tasks(task_key, env.sample_goal_space(goal_key,
                                                         training.num_envs))
  traj, final, alive = jax.jit(
      lambda p, t, k: rollout.run_episodes(env, agent.make_policy(nets), p, t,
                                           k, training.horizon))(
                                               params, tasks, run_key)
  batch = agent.make_batch(nets, params, traj, final.obs, alive,
                           training.gamma, training.gae_lambda, True)
  # Some advantage to follow (the tiny rollout rarely reaches a goal).
  flat = lambda x: x.reshape(training.horizon, training.num_envs,
                                *x.shape[1:])
  time_major = jax.tree.map(flat, batch)
  time_major = time_major.replace(
      advantage=jax.random.normal(key, time_major.advantage.shape))

  def grads(b):
    b = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), b)

    def surrogate(policy):
      dist = agent.dist_params(nets, params.replace(policy=policy), b.obs)
      ratio = jp.exp(nets.dist.log_prob(dist, b.action) - b.log_prob)
      return agent.masked_mean(ratio * b.advantage, b.valid)

    return (jax.grad(surrogate)(params.policy),
            jax.grad(lambda v: agent.value_loss(nets, v, params.obs_stats, b))(
                params.value))

  whole = jax.jit(grads)(time_major)
  mesh = sharding.make_mesh(DEVICES, env_devices=DEVICES)
  by_env = NamedSharding(mesh, P(None, sharding.ENVS))
  split = jax.jit(grads)(jax.device_put(time_major, by_env))
  # The bug the test must catch: each device's gradient of its own envs,
  # never reduced over the devices (device 0's is returned).
  one_shard = jax.jit(jax.shard_map(
      grads, mesh=mesh, in_specs=P(None, sharding.ENVS), out_specs=P(),
      check_vma=False))(jax.device_put(time_major, by_env))
  return {'split': rel_diff(whole, split),
          'one_shard': rel_diff(whole, one_shard)}


def check_mesh() -> dict:
  options = runner.RunOptions(iterations=1, seeds=2, env_devices=2)
  mesh, block = runner.resolve_mesh(options, env_batch=8)
  return runner.mesh_record(mesh, block, options)


if __name__ == '__main__':
  assert jax.device_count() == DEVICES, jax.devices()
  print(json.dumps({'mesh': check_mesh(), 'control': check_control(),
                    'step': check_step()}))
