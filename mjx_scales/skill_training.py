"""SNN skill pretraining (Algorithm 1) as one pure, jittable iteration.

Each iteration runs `num_envs` episodes from the robot's start, each with a
latent z ~ Cat(1/K) fixed for the episode, adds the mutual-information bonus
alpha_H log p(z | c) to the proxy reward (Eq. 2.1), and takes one policy
step (TRPO in the thesis) with z part of the observation.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jp
from flax import struct

from mjx_scales import agent, networks, normalizer, rollout, skills
from mjx_scales.ppo import PolicyOptimizer


@dataclasses.dataclass(frozen=True)
class SkillTrainingConfig:
  num_skills: int = 6  # environments.md: latent_dim 6.
  num_envs: int = 100  # 50k steps per iteration at horizon 500.
  horizon: int = 500
  gamma: float = 0.99
  gae_lambda: float = 1.0  # rllab's default.
  mi_bonus: float = 0.05  # alpha_H (released swimmer script).
  mesh_density: float = 5.0  # cells per metre.
  grid_half: float = 20.0  # the grid covers [-20, 20]^2 m.
  # rllab feeds raw observations; with normalisation on, the one-hot latent
  # stays raw.
  normalize_observations: bool = False
  path_stride: int = 5  # CoM paths kept for the visitation plot.


@struct.dataclass
class SkillTrainState:
  params: agent.AgentParams
  opt_state: Any
  key: jax.Array
  iteration: jax.Array  # shape=(), int32
  env_steps: jax.Array  # shape=(), float32


def com_xy(traj: rollout.Trajectory) -> jax.Array:
  """[T, B, 2] the CoM after each step (the env's com_x, com_y metrics)."""
  return jp.stack([traj.metrics['com_x'], traj.metrics['com_y']], -1)


def _raw_latent(stats: normalizer.RunningStats,
                num_skills: int) -> normalizer.RunningStats:
  """The statistics with the latent's entries set to mean 0, std 1."""
  return stats.replace(mean=stats.mean.at[-num_skills:].set(0.0),
                       m2=stats.m2.at[-num_skills:].set(stats.count))


def make_skill_trainer(env, nets: networks.ActorCritic,
                       optimizer: PolicyOptimizer,
                       config: SkillTrainingConfig):
  """Returns (init, step): init(key) -> SkillTrainState; step(state) ->
  (state, metrics), one iteration of Algorithm 1."""
  k = config.num_skills
  input_size = env.observation_size + k
  policy = skills.latent_policy(nets, k)
  log_k = math.log(k) if k > 1 else 1.0

  def init(key: jax.Array) -> SkillTrainState:
    key, param_key = jax.random.split(key)
    params = agent.init_params(nets, input_size, param_key)
    if not config.normalize_observations:
      params = params.replace(obs_stats=normalizer.identity(input_size))
    return SkillTrainState(params, optimizer.init(params), key,
                           jp.zeros((), jp.int32), jp.zeros(()))

  def step(state: SkillTrainState):
    key, task_key, run_key, update_key = jax.random.split(state.key, 4)
    tasks = jax.vmap(env.sample_task)(jax.random.split(task_key,
                                                       config.num_envs))
    traj, final, alive = rollout.run_episodes(env, policy, state.params, tasks,
                                              run_key, config.horizon)
    latent = traj.extras['latent']
    xy = com_xy(traj)
    log_post = skills.latent_log_posterior(xy, latent, traj.valid, k,
                                           config.mesh_density,
                                           config.grid_half)
    reward = traj.reward + config.mi_bonus * log_post
    batch = agent.make_batch(
        nets, state.params,
        traj.replace(obs=skills.with_latent(traj.obs, latent, k),
                     reward=reward),
        skills.with_latent(final.obs, latent[-1], k), alive, config.gamma,
        config.gae_lambda, False)
    params, opt_state, opt_metrics = optimizer.update(
        state.params, state.opt_state, batch, update_key)
    if config.normalize_observations:
      params = agent.update_obs_stats(params, batch)
      params = params.replace(obs_stats=_raw_latent(params.obs_stats, k))
    env_steps = state.env_steps + config.num_envs * config.horizon
    iteration = state.iteration + 1
    mi = skills.mutual_information(xy, latent, traj.valid, k,
                                   config.mesh_density, config.grid_half)
    final_xy = xy[-1]
    metrics = dict(opt_metrics)
    metrics.update({
        'mutual_information': mi,
        # I(Z; C) / log K: 1 when the CoM alone tells the skill.
        'skill_mi_fraction': mi / log_k,
        'proxy_return': jp.mean(jp.sum(traj.reward, 0)),
        'bonus_return': jp.mean(jp.sum(log_post, 0)),
        'com_speed': agent.masked_mean(traj.metrics['com_speed'],
                                       traj.valid),
        'final_distance': jp.mean(jp.linalg.norm(final_xy, axis=-1)),
        'env_steps': env_steps, 'iteration': iteration,
        # Non-scalars, for the visitation plot (Fig. 2.5).
        'com_paths': xy[::config.path_stride], 'latents': latent[0]})
    return SkillTrainState(params, opt_state, key, iteration,
                           env_steps), metrics

  return init, step


def skill_params(state: SkillTrainState) -> agent.AgentParams:
  """The trained skills' parameters, what a manager freezes (ch. 2.4)."""
  return state.params
