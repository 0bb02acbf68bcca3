"""Demonstrations: an expert's episodes, played by the rollout engine, kept as a replay.

goalGAIL (thesis ch. 4.4) learns from D demonstrations of reaching uniform
goals. They are stored as an `replay.EpisodeReplay`, so expert relabelling
(any later state of a demonstration is a goal it also reaches) is the
replay's 'future' sampling with probability 1.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jp

from mjx_scales import replay, rollout


def expert_policy(action_fn: Callable[[jax.Array], jax.Array],
                  noise: float = 0.0,
                  random_eps: float = 0.0) -> rollout.Policy:
  """A rollout policy from action_fn(obs [B, O]) -> action [B, A].

  noise and random_eps make it sub-optimal as Fig. 4.5 does: Gaussian noise
  on the action, and a uniform random action with probability random_eps.
  """

  def step(params, obs, key):
    del params
    noise_key, coin_key, uniform_key = jax.random.split(key, 3)
    action = action_fn(obs)
    action = jp.clip(action + noise * jax.random.normal(noise_key,
                                                        action.shape),
                     -1.0, 1.0)
    uniform = jax.random.uniform(uniform_key, action.shape, minval=-1.0,
                                 maxval=1.0)
    coin = jax.random.uniform(coin_key, action.shape[:-1] + (1,))
    return jp.where(coin < random_eps, uniform, action), {}

  return rollout.stateless(step)


def collect(env, policy: rollout.Policy, goals: jax.Array, key: jax.Array,
            horizon: int, params=None):
  """Plays one episode per goal [D, G] and stores every one.

  Returns (replay of D slots, success [D]). A failed demonstration is kept:
  under expert relabelling it still shows how to reach its own later states.
  """
  task_key, run_key = jax.random.split(key)
  tasks = env.make_tasks(task_key, goals)
  traj, final, _ = rollout.run_episodes(env, policy, params, tasks, run_key,
                                        horizon)
  success = rollout.episode_success(traj)
  buffer = replay.init(goals.shape[0], horizon, env.observation_size,
                       env.action_size, env.goal_size)
  return replay.add_trajectory(buffer, traj, final.obs, goals), success
