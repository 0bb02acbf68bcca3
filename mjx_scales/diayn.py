"""DIAYN (Eysenbach et al. 2019): skills that a discriminator can tell apart.

The skill source of thesis Fig. 2.12 on the Block tasks ("6 skills from
DIAYN trained without walls"), beside SNN4HRL's pretraining (Algorithm 1),
whose posterior p(z | c) counts visits to CoM cells. Here the posterior is
learned: a classifier q(z | f(s')) over features of the next state, and the
skill policy pi(a | s, z) (z ~ Cat(1/K) fixed for the episode, one-hot in
its observation) is rewarded

  r = log q(z | f(s')) - log p(z)  (+ reward_weight times the env's reward)

with the on-policy optimiser it is given (PPO or TRPO; the original uses
SAC). Each iteration plays `num_envs` episodes, takes one policy step on
the pseudo-reward, then `discriminator_updates` Adam steps of
cross-entropy on the batch's (f(s'), z). The batch's mean of the reward's
first term plus log K is a lower bound on I(Z; S) (the task metric).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import jax
import jax.numpy as jp
import optax
from flax import struct

from mjx_scales import agent, networks, normalizer, rollout, skills
from mjx_scales.optimizers import PolicyOptimizer
from mjx_scales.trainer import Trainer

# traj -> [T, B, F] the features of the state after each step.
Features = Callable[[rollout.Trajectory, jax.Array], jax.Array]


@dataclasses.dataclass(frozen=True)
class DIAYNConfig:
  num_skills: int = 6  # Fig. 2.12's 6 skills.
  num_envs: int = 50
  horizon: int = 1000
  gamma: float = 0.99
  gae_lambda: float = 0.95
  discriminator_hidden: tuple[int, ...] = (64, 64)
  discriminator_learning_rate: float = 3e-4
  discriminator_updates: int = 10
  # The env's own reward added to the pseudo-reward (0: DIAYN's, none).
  reward_weight: float = 0.0


def next_observation_features(traj: rollout.Trajectory,
                              final_obs: jax.Array) -> jax.Array:
  """The observation after each step (DIAYN's default: the whole state)."""
  return jp.concatenate([traj.obs[1:], final_obs[None]], 0)


@struct.dataclass
class DIAYNState:
  params: agent.AgentParams  # the skill policy over obs + one-hot z
  opt_state: Any
  discriminator: Any  # q(z | f)'s weights
  discriminator_opt: Any
  key: jax.Array
  iteration: jax.Array  # shape=(), int32
  env_steps: jax.Array  # shape=(), float32


def pseudo_reward(discriminator: networks.Network, weights,
                  features: jax.Array, latent: jax.Array,
                  num_skills: int) -> jax.Array:
  """log q(z | f) - log p(z) with p uniform: [...] per step."""
  log_q = jax.nn.log_softmax(discriminator.apply(weights, features), -1)
  own = jp.take_along_axis(log_q, latent[..., None], -1)[..., 0]
  return own + math.log(num_skills)


def discriminator_step(discriminator: networks.Network,
                       tx: optax.GradientTransformation, weights, opt_state,
                       features: jax.Array, latent: jax.Array,
                       valid: jax.Array):
  """One Adam step of q(z | f)'s cross-entropy over the valid rows:
  (weights, opt state, {'discriminator_loss', 'discriminator_accuracy'})."""
  def loss_fn(w):
    logits = discriminator.apply(w, features)
    log_q = jax.nn.log_softmax(logits, -1)
    nll = -jp.take_along_axis(log_q, latent[..., None], -1)[..., 0]
    accuracy = (jp.argmax(logits, -1) == latent).astype(jp.float32)
    return agent.masked_mean(nll, valid), agent.masked_mean(accuracy, valid)

  (loss, accuracy), grads = jax.value_and_grad(loss_fn, has_aux=True)(
      weights)
  updates, opt_state = tx.update(grads, opt_state, weights)
  return optax.apply_updates(weights, updates), opt_state, {
      'discriminator_loss': loss, 'discriminator_accuracy': accuracy}


def make_diayn_trainer(env, nets: networks.ActorCritic,
                       optimizer: PolicyOptimizer, config: DIAYNConfig,
                       features: Features = next_observation_features,
                       feature_size: int | None = None) -> Trainer:
  """The `Trainer` of DIAYN on the env's own tasks.

  Args:
    nets: the skill actor-critic over the observation plus a one-hot z.
    optimizer: its on-policy optimiser (`ppo.make_ppo`, `trpo.make_trpo`).
    features: what the discriminator reads of the state after each step.
    feature_size: their size (default: the observation's).
  """
  k = config.num_skills
  input_size = env.observation_size + k
  discriminator = networks.mlp(feature_size or env.observation_size, k,
                               config.discriminator_hidden)
  tx = optax.adam(config.discriminator_learning_rate)
  policy = skills.latent_policy(nets, k)

  def init(key: jax.Array) -> DIAYNState:
    key, policy_key, disc_key = jax.random.split(key, 3)
    params = agent.init_params(nets, input_size, policy_key).replace(
        obs_stats=normalizer.identity(input_size))
    weights = discriminator.init(disc_key)
    return DIAYNState(params, optimizer.init(params), weights,
                      tx.init(weights), key, jp.zeros((), jp.int32),
                      jp.zeros(()))

  def step(state: DIAYNState):
    key, task_key, run_key, update_key = jax.random.split(state.key, 4)
    tasks = jax.vmap(env.sample_task)(jax.random.split(task_key,
                                                       config.num_envs))
    traj, final, _ = rollout.run_episodes(env, policy, state.params, tasks,
                                          run_key, config.horizon)
    latent = traj.extras['latent']
    feats = features(traj, final.obs)
    bonus = pseudo_reward(discriminator, state.discriminator, feats, latent,
                          k) * traj.valid
    shaped = traj.replace(
        obs=skills.with_latent(traj.obs, latent, k),
        reward=bonus + config.reward_weight * traj.reward)
    final_obs = skills.with_latent(final.obs, latent[-1], k)
    batch = agent.make_batch(nets, state.params, shaped, final_obs,
                             jp.zeros(traj.valid.shape[1]), config.gamma,
                             config.gae_lambda, True)
    params, opt_state, metrics = optimizer.update(
        state.params, state.opt_state, batch, update_key)

    def disc_update(carry, _):
      weights, opt = carry
      weights, opt, m = discriminator_step(discriminator, tx, weights, opt,
                                           feats, latent, traj.valid)
      return (weights, opt), m

    (weights, disc_opt), disc_metrics = jax.lax.scan(
        disc_update, (state.discriminator, state.discriminator_opt), None,
        length=config.discriminator_updates)
    env_steps = state.env_steps + config.num_envs * config.horizon
    iteration = state.iteration + 1
    # The first step's loss and accuracy: q on this batch before it
    # trained on it.
    metrics = dict(metrics, **jax.tree.map(lambda x: x[0], disc_metrics))
    metrics.update({
        'mutual_information_bound': agent.masked_mean(bonus, traj.valid),
        'return': jp.mean(rollout.episode_return(traj)),
        'env_steps': env_steps, 'iteration': iteration})
    return DIAYNState(params, opt_state, weights, disc_opt, key, iteration,
                      env_steps), metrics

  return Trainer(init=init, step=step, evaluate=None,
                 env_steps_per_iteration=config.num_envs * config.horizon,
                 task_metric='mutual_information_bound')
