"""SNN skill pretraining (Algorithm 1) as one pure, jittable iteration.

Each iteration runs `num_envs` episodes from the robot's start, each with a
latent z ~ Cat(1/K) fixed for the episode, adds the mutual-information bonus
alpha_H log p(z | c) to the proxy reward (Eq. 2.1), and takes one policy
step (TRPO in the thesis) with z part of the observation: the loop of
`task_training`, with the latent policy and the bonus as its transform.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jp

from mjx_scales import agent, networks, normalizer, rollout, skills
from mjx_scales import task_training
from mjx_scales.optimizers import PolicyOptimizer
from mjx_scales.trainer import Trainer


@dataclasses.dataclass(frozen=True)
class SkillTrainingConfig:
  num_skills: int = 6  # docs/reference-facts.md: latent_dim 6.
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

  def validate(self) -> None:
    """Raises ValueError, one line, on a setting out of range (horizon 0
    stands for the task's own episode length)."""
    for name in ('num_envs', 'num_skills', 'path_stride'):
      if getattr(self, name) <= 0:
        raise ValueError(f'{name} must be a positive integer, got '
                         f'{getattr(self, name)}')
    if self.horizon < 0:
      raise ValueError('horizon and sim_dt must be >= 0 (0: task default)')
    for name in ('gamma', 'gae_lambda'):
      if not 0.0 < getattr(self, name) <= 1.0:
        raise ValueError(f'{name} must be in (0, 1], got '
                         f'{getattr(self, name)}')
    if self.mi_bonus < 0:
      raise ValueError(f'mi_bonus must be >= 0, got {self.mi_bonus}')
    if not self.mesh_density > 0 or not self.grid_half > 0:
      raise ValueError('mesh_density and grid_half must be > 0')
    if self.mesh_density * self.grid_half > 2000:
      raise ValueError('the MI grid would exceed 4000 x 4000 cells')


def com_xy(traj: rollout.Trajectory) -> jax.Array:
  """[T, B, 2] the CoM after each step (the env's com_x, com_y metrics)."""
  return jp.stack([traj.metrics['com_x'], traj.metrics['com_y']], -1)


def _raw_latent(num_skills: int):
  def fix(stats: normalizer.RunningStats) -> normalizer.RunningStats:
    """The statistics with the latent's entries set to mean 0, std 1."""
    return stats.replace(mean=stats.mean.at[-num_skills:].set(0.0),
                         m2=stats.m2.at[-num_skills:].set(stats.count))
  return fix


def mi_bonus_transform(config: SkillTrainingConfig):
  """The batch rewrite of Algorithm 1: (traj, final_obs) -> (traj with the
  reward r + alpha_H log p(z | c) and z in its observations, final_obs with
  z, metrics). Its reward is the one the policy step trains on."""
  k = config.num_skills
  log_k = math.log(k) if k > 1 else 1.0

  def transform(traj, final_obs):
    latent = traj.extras['latent']
    xy = com_xy(traj)
    log_post = skills.latent_log_posterior(xy, latent, traj.valid, k,
                                           config.mesh_density,
                                           config.grid_half)
    mi = skills.mutual_information(xy, latent, traj.valid, k,
                                   config.mesh_density, config.grid_half)
    shaped = traj.replace(obs=skills.with_latent(traj.obs, latent, k),
                          reward=traj.reward + config.mi_bonus * log_post)
    metrics = {
        'mutual_information': mi,
        # I(Z; C) / log K: 1 when the CoM alone tells the skill.
        'skill_mi_fraction': mi / log_k,
        'proxy_return': jp.mean(jp.sum(traj.reward, 0)),
        'bonus_return': jp.mean(jp.sum(log_post, 0)),
        'com_speed': agent.masked_mean(traj.metrics['com_speed'],
                                       traj.valid),
        'final_distance': jp.mean(jp.linalg.norm(xy[-1], axis=-1)),
        # Non-scalars, for the visitation plot (Fig. 2.5).
        'com_paths': xy[::config.path_stride], 'latents': latent[0]}
    return shaped, skills.with_latent(final_obs, latent[-1], k), metrics

  return transform


def make_skill_trainer(env, nets: networks.ActorCritic,
                       optimizer: PolicyOptimizer,
                       config: SkillTrainingConfig) -> Trainer:
  """The `Trainer` of Algorithm 1: init(key) -> TaskTrainState; step(state)
  -> (state, metrics), one iteration; its task metric is the mutual
  information of the batch's skills and CoM cells, so it has no evaluate."""
  k = config.num_skills
  training = task_training.TaskTrainingConfig(
      num_envs=config.num_envs, horizon=config.horizon, gamma=config.gamma,
      gae_lambda=config.gae_lambda,
      normalize_observations=config.normalize_observations)
  return task_training.make_task_trainer(
      env, nets, optimizer, training, policy=skills.latent_policy(nets, k),
      transform=mi_bonus_transform(config),
      input_size=env.observation_size + k,
      fix_stats=_raw_latent(k), task_metric='mutual_information')
