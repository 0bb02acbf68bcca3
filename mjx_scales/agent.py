"""An on-policy agent: its parameters, how it acts, and the batch it learns from."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jp
import optax
from flax import struct

from mjx_scales import gae, networks, normalizer, rollout


@struct.dataclass
class AgentParams:
  policy: Any
  value: Any
  obs_stats: normalizer.RunningStats


@struct.dataclass
class Batch:
  """Flattened on-policy samples, N = T * B.

  Attributes:
    obs: [N, O] raw observations.
    action: [N, A].
    log_prob: [N] log-probability under the acting policy.
    advantage: [N].
    target: [N] value-function regression target.
    valid: [N] 1 for samples that count.
  """

  obs: jax.Array
  action: jax.Array
  log_prob: jax.Array
  advantage: jax.Array
  target: jax.Array
  valid: jax.Array


def init_params(nets: networks.ActorCritic, obs_size: int,
                key: jax.Array) -> AgentParams:
  policy_key, value_key = jax.random.split(key)
  return AgentParams(nets.policy.init(policy_key), nets.value.init(value_key),
                     normalizer.init(obs_size))


def dist_params(nets: networks.ActorCritic, params: AgentParams, obs):
  return nets.policy.apply(params.policy,
                           normalizer.normalize(params.obs_stats, obs))


def values(nets: networks.ActorCritic, params: AgentParams, obs):
  return nets.value.apply(params.value,
                          normalizer.normalize(params.obs_stats, obs))


def make_policy(nets: networks.ActorCritic,
                deterministic: bool = False) -> rollout.Policy:
  """The flat acting policy; params are `AgentParams`."""

  def step(params: AgentParams, obs, key):
    dist = dist_params(nets, params, obs)
    action = (nets.dist.mode(dist) if deterministic
              else nets.dist.sample(dist, key))
    return action, {'log_prob': nets.dist.log_prob(dist, action)}

  return rollout.stateless(step)


def mean_excess(dist, valid: jax.Array, bound: float = 1.0) -> jax.Array:
  """Mean over steps of sum_a relu(|mu_a| - bound)^2 (0 without a 'mean').

  Envs clip actions to [-bound, bound]. A Gaussian mean far beyond that
  makes the fixed-std noise irrelevant after the clip: the policy stops
  exploring there and, with a sparse reward, gets no signal to come back.
  """
  if not isinstance(dist, dict) or 'mean' not in dist:
    return jp.zeros(())
  excess = jax.nn.relu(jp.abs(dist['mean']) - bound)
  return masked_mean(jp.sum(jp.square(excess), -1), valid)


def masked_mean(x: jax.Array, mask: jax.Array) -> jax.Array:
  return jp.sum(x * mask) / jp.maximum(jp.sum(mask), 1.0)


def normalize_advantages(adv: jax.Array, mask: jax.Array) -> jax.Array:
  mean = masked_mean(adv, mask)
  std = jp.sqrt(masked_mean(jp.square(adv - mean), mask))
  return (adv - mean) / (std + 1e-8) * mask


def make_batch(nets: networks.ActorCritic, params: AgentParams,
               traj: rollout.Trajectory, final_obs: jax.Array,
               final_alive: jax.Array, gamma: float, lam: float,
               bootstrap: bool) -> Batch:
  """Computes advantages and value targets and flattens [T, B] -> [N]."""
  vals = values(nets, params, traj.obs)
  last = values(nets, params, final_obs) * final_alive
  last = last if bootstrap else jp.zeros_like(last)
  adv, target = gae.compute_gae(traj.reward, vals, traj.done, traj.valid,
                                last, gamma, lam)
  # A batch without reward (a sparse task never solved) has true advantage 0
  # everywhere: GAE's values are then critic noise, which advantage
  # normalisation would blow up to unit scale and the optimiser would follow.
  rewarded = jp.any((traj.reward != 0) & (traj.valid > 0))
  adv = jp.where(rewarded, adv, 0.0)
  flat = lambda x: x.reshape((-1,) + x.shape[2:])
  return Batch(flat(traj.obs), flat(traj.action),
               flat(traj.extras['log_prob']), flat(adv), flat(target),
               flat(traj.valid))


def minibatches(key: jax.Array, batch, num_minibatches: int):
  """Shuffles and splits into [M, N // M, ...] (the remainder is dropped).

  batch: a `Batch`, or any pytree whose leaves share the leading axis N.
  """
  n = jax.tree.leaves(batch)[0].shape[0]
  size = n // num_minibatches
  perm = jax.random.permutation(key, n)[:size * num_minibatches]
  return jax.tree.map(
      lambda x: x[perm].reshape((num_minibatches, size) + x.shape[1:]), batch)


def value_loss(nets, value_params, obs_stats, batch: Batch) -> jax.Array:
  pred = nets.value.apply(value_params, normalizer.normalize(obs_stats,
                                                            batch.obs))
  return masked_mean(jp.square(pred - batch.target), batch.valid)


def fit_value(nets: networks.ActorCritic, optimizer: optax.GradientTransformation,
              params: AgentParams, opt_state, batch: Batch, key: jax.Array,
              epochs: int, num_minibatches: int):
  """Regresses the value net on the batch's targets with minibatch epochs."""

  def step(carry, mb):
    value_params, opt_state = carry
    loss, grads = jax.value_and_grad(value_loss, argnums=1)(
        nets, value_params, params.obs_stats, mb)
    updates, opt_state = optimizer.update(grads, opt_state, value_params)
    return (optax.apply_updates(value_params, updates), opt_state), loss

  def epoch(carry, epoch_key):
    return jax.lax.scan(step, carry, minibatches(epoch_key, batch,
                                                 num_minibatches))

  (value_params, opt_state), losses = jax.lax.scan(
      epoch, (params.value, opt_state), jax.random.split(key, epochs))
  return params.replace(value=value_params), opt_state, jp.mean(losses)


def update_obs_stats(params: AgentParams, batch: Batch) -> AgentParams:
  return params.replace(obs_stats=normalizer.update(
      params.obs_stats, batch.obs, batch.valid))
