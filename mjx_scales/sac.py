"""Soft actor-critic (Haarnoja et al. 2018) on replayed transitions.

GUAPO's learner and baseline (thesis ch. 4.6-4.7, Table 4.1): a tanh-squashed
Gaussian actor, twin critics with Polyak-averaged targets, and a temperature
tuned towards a target entropy. One `update` is one gradient step on the
critics, the actor and the temperature, then a target move.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar, NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jp
import optax
from flax import struct

from mjx_scales import ddpg, distributions, normalizer, replay
from mjx_scales.networks import Network, activation
from mjx_scales.optimizers import PolicyOptimizer

_LOG_STD_RANGE = (-5.0, 2.0)


@dataclasses.dataclass(frozen=True)
class SACConfig:
  learning_rate: float = 3e-4
  gamma: float = 0.99
  target_rate: float = 0.005  # per update
  init_temperature: float = 1.0
  # None: -action_size, the usual target entropy.
  target_entropy: float | None = None
  # Critic targets are clipped to [min_return, clip_return] (as DDPG's are):
  # a bound the rewards guarantee stops a critic that overestimates from
  # feeding on its own targets. Infinite: no clip, Haarnoja et al.'s SAC.
  min_return: float = -math.inf
  clip_return: float = math.inf
  # The fields where an infinity is a setting (no bound), not an error: a
  # config record writes it as 'inf' / '-inf' (train/configs.py).
  UNBOUNDED: ClassVar[tuple[str, ...]] = ('min_return', 'clip_return')


class TanhGaussianNet(nn.Module):
  """obs -> {'mean', 'log_std'} of the pre-tanh Gaussian, state dependent."""

  hidden: tuple[int, ...]
  action_size: int
  act: str = 'relu'

  @nn.compact
  def __call__(self, obs):
    x = obs
    for width in self.hidden:
      x = activation(self.act)(nn.Dense(width)(x))
    mean = nn.Dense(self.action_size)(x)
    log_std = jp.clip(nn.Dense(self.action_size)(x), *_LOG_STD_RANGE)
    return {'mean': mean, 'log_std': log_std}


def tanh_gaussian_policy(obs_size: int, action_size: int,
                         hidden=(256, 256), act: str = 'relu') -> Network:
  module = TanhGaussianNet(tuple(hidden), action_size, act)
  return Network(lambda key: module.init(key, jp.zeros((1, obs_size))),
                 module.apply)


def sample_action(dist, key: jax.Array):
  """(action in (-1, 1), its log-probability), reparameterised."""
  pre = distributions.DiagGaussian.sample(dist, key)
  log_prob = distributions.DiagGaussian.log_prob(dist, pre)
  # log |d tanh(u) / du| = 2 (log 2 - u - softplus(-2u)), stable for large u.
  log_prob -= jp.sum(2.0 * (math.log(2.0) - pre - jax.nn.softplus(-2.0 * pre)),
                     -1)
  return jp.tanh(pre), log_prob


class SACNets(NamedTuple):
  actor: Network  # obs -> tanh-Gaussian params
  critic: Network  # (obs, action) -> Q; two independent copies are trained


@struct.dataclass
class SACParams:
  actor: Any
  critics: Any  # two critics' params, stacked on a leading axis of 2
  target_critics: Any
  log_temperature: jax.Array
  obs_stats: normalizer.RunningStats


@struct.dataclass
class SACState:
  actor_opt: Any
  critic_opt: Any
  temperature_opt: Any


def init_params(nets: SACNets, obs_size: int, key: jax.Array,
                config: SACConfig = SACConfig()) -> SACParams:
  actor_key, critic_key = jax.random.split(key)
  critics = jax.vmap(nets.critic.init)(jax.random.split(critic_key, 2))
  return SACParams(nets.actor.init(actor_key), critics, critics,
                   jp.log(jp.asarray(config.init_temperature, jp.float32)),
                   normalizer.init(obs_size))


def _twin_q(nets: SACNets, critics, obs, action):
  """[2, N] both critics' values."""
  return jax.vmap(nets.critic.apply, in_axes=(0, None, None))(critics, obs,
                                                              action)


def act(nets: SACNets, params: SACParams, obs: jax.Array, key: jax.Array,
        deterministic: bool = False) -> jax.Array:
  dist = nets.actor.apply(params.actor,
                          normalizer.normalize(params.obs_stats, obs))
  if deterministic:
    return jp.tanh(dist['mean'])
  return sample_action(dist, key)[0]


def critic_targets(nets: SACNets, params: SACParams,
                   batch: replay.Transitions, key: jax.Array,
                   config: SACConfig) -> jax.Array:
  next_obs = normalizer.normalize(params.obs_stats, batch.next_obs)
  next_action, next_log_prob = sample_action(
      nets.actor.apply(params.actor, next_obs), key)
  next_q = jp.min(_twin_q(nets, params.target_critics, next_obs,
                          next_action), 0)
  soft = next_q - jp.exp(params.log_temperature) * next_log_prob
  target = batch.reward + config.gamma * (1.0 - batch.terminal) * soft
  return jp.clip(target, config.min_return, config.clip_return)


def make_sac(nets: SACNets, config: SACConfig,
             action_size: int) -> PolicyOptimizer:
  """update(params, state, batch: replay.Transitions, key) -> (params, state,
  metrics)."""
  tx = optax.adam(config.learning_rate)
  target_entropy = (-float(action_size) if config.target_entropy is None
                    else config.target_entropy)

  def init(params: SACParams) -> SACState:
    return SACState(tx.init(params.actor), tx.init(params.critics),
                    tx.init(params.log_temperature))

  def critic_loss(critics, obs, action, target):
    q = _twin_q(nets, critics, obs, action)
    return jp.mean(jp.sum(jp.square(q - target[None]), 0)), q

  def actor_loss(actor, critics, log_temperature, obs, key):
    action, log_prob = sample_action(nets.actor.apply(actor, obs), key)
    q = jp.min(_twin_q(nets, critics, obs, action), 0)
    loss = jp.mean(jp.exp(log_temperature) * log_prob - q)
    return loss, log_prob

  def temperature_loss(log_temperature, log_prob):
    entropy_gap = jax.lax.stop_gradient(-log_prob - target_entropy)
    return jp.mean(log_temperature * entropy_gap)

  def update(params: SACParams, state: SACState, batch: replay.Transitions,
             key: jax.Array):
    target_key, actor_key = jax.random.split(key)
    obs = normalizer.normalize(params.obs_stats, batch.obs)
    target = critic_targets(nets, params, batch, target_key, config)
    (c_loss, q), grads = jax.value_and_grad(critic_loss, has_aux=True)(
        params.critics, obs, batch.action, target)
    updates, critic_opt = tx.update(grads, state.critic_opt, params.critics)
    critics = optax.apply_updates(params.critics, updates)
    (a_loss, log_prob), grads = jax.value_and_grad(actor_loss, has_aux=True)(
        params.actor, critics, params.log_temperature, obs, actor_key)
    updates, actor_opt = tx.update(grads, state.actor_opt, params.actor)
    actor = optax.apply_updates(params.actor, updates)
    t_loss, grad = jax.value_and_grad(temperature_loss)(
        params.log_temperature, log_prob)
    updates, temperature_opt = tx.update(grad, state.temperature_opt,
                                         params.log_temperature)
    log_temperature = optax.apply_updates(params.log_temperature, updates)
    target_critics = ddpg.polyak(params.target_critics, critics,
                                 config.target_rate)
    params = params.replace(actor=actor, critics=critics,
                            target_critics=target_critics,
                            log_temperature=log_temperature)
    metrics = {'critic_loss': c_loss, 'actor_loss': a_loss,
               'temperature_loss': t_loss,
               'temperature': jp.exp(log_temperature),
               'entropy': -jp.mean(log_prob), 'q_mean': jp.mean(q),
               'target_mean': jp.mean(target),
               'reward_mean': jp.mean(batch.reward)}
    return params, SACState(actor_opt, critic_opt, temperature_opt), metrics

  return PolicyOptimizer(init, update)
