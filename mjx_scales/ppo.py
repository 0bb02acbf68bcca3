"""PPO with the clipped surrogate and minibatch epochs (Schulman et al. 2017)."""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jp
import optax
from flax import struct

from mjx_scales import agent, networks, normalizer, optimizers


@dataclasses.dataclass(frozen=True)
class PPOConfig:
  learning_rate: float = 3e-4
  value_learning_rate: float = 1e-3
  clip_eps: float = 0.2
  entropy_coef: float = 0.0
  # 4 epochs of 4 minibatches, the on-policy presets' PPO (point_ppo);
  # HiPPO's A.2 full-batch 10 is hippo.HiPPOConfig's.
  epochs: int = 4
  num_minibatches: int = 4
  max_grad_norm: float = 0.5
  # Penalty on Gaussian means beyond the action box (agent.mean_excess).
  mean_bound_coef: float = 0.0


@struct.dataclass
class PPOState:
  policy_opt: Any
  value_opt: Any


def surrogate_loss(nets: networks.ActorCritic, policy_params, obs_stats,
                   batch: agent.Batch, clip_eps: float | None,
                   entropy_coef: float, mean_bound_coef: float = 0.0):
  """PPO's clipped surrogate L^CLIP; `clip_eps=None` leaves the ratio
  unclipped, the importance-weighted vanilla policy gradient (HierVPG's,
  thesis Fig. 2.11)."""
  dist = nets.policy.apply(policy_params,
                           normalizer.normalize(obs_stats, batch.obs))
  log_prob = nets.dist.log_prob(dist, batch.action)
  ratio = jp.exp(log_prob - batch.log_prob)
  if clip_eps is None:
    objective = ratio * batch.advantage
  else:
    clipped = jp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps)
    objective = jp.minimum(ratio * batch.advantage,
                           clipped * batch.advantage)
  entropy = agent.masked_mean(nets.dist.entropy(dist), batch.valid)
  excess = agent.mean_excess(dist, batch.valid)
  loss = -agent.masked_mean(objective, batch.valid) - entropy_coef * entropy
  if mean_bound_coef:  # static; off, the loss is exactly the old one
    loss += mean_bound_coef * excess
  approx_kl = agent.masked_mean(batch.log_prob - log_prob, batch.valid)
  clip_frac = (jp.zeros(()) if clip_eps is None else agent.masked_mean(
      (jp.abs(ratio - 1.0) > clip_eps).astype(jp.float32), batch.valid))
  return loss, {'policy_loss': loss, 'entropy': entropy,
                'mean_excess': excess,
                'approx_kl': approx_kl, 'clip_fraction': clip_frac}


def make_ppo(nets: networks.ActorCritic, config: PPOConfig) -> optimizers.PolicyOptimizer:
  policy_tx = optax.chain(optax.clip_by_global_norm(config.max_grad_norm),
                          optax.adam(config.learning_rate))
  value_tx = optax.chain(optax.clip_by_global_norm(config.max_grad_norm),
                         optax.adam(config.value_learning_rate))

  def init(params: agent.AgentParams) -> PPOState:
    return PPOState(policy_tx.init(params.policy), value_tx.init(params.value))

  def update(params: agent.AgentParams, state: PPOState, batch: agent.Batch,
             key: jax.Array):
    batch = batch.replace(
        advantage=agent.normalize_advantages(batch.advantage, batch.valid))

    def minibatch_step(carry, mb):
      policy_params, value_params, policy_opt, value_opt = carry
      grads, metrics = jax.grad(surrogate_loss, argnums=1, has_aux=True)(
          nets, policy_params, params.obs_stats, mb, config.clip_eps,
          config.entropy_coef, config.mean_bound_coef)
      updates, policy_opt = policy_tx.update(grads, policy_opt, policy_params)
      policy_params = optax.apply_updates(policy_params, updates)
      v_loss, v_grads = jax.value_and_grad(agent.value_loss, argnums=1)(
          nets, value_params, params.obs_stats, mb)
      updates, value_opt = value_tx.update(v_grads, value_opt, value_params)
      value_params = optax.apply_updates(value_params, updates)
      return (policy_params, value_params, policy_opt, value_opt), dict(
          metrics, value_loss=v_loss)

    def epoch(carry, epoch_key):
      return jax.lax.scan(minibatch_step, carry, agent.minibatches(
          epoch_key, batch, config.num_minibatches))

    carry = (params.policy, params.value, state.policy_opt, state.value_opt)
    carry, metrics = jax.lax.scan(epoch, carry,
                                  jax.random.split(key, config.epochs))
    policy_params, value_params, policy_opt, value_opt = carry
    params = params.replace(policy=policy_params, value=value_params)
    return (params, PPOState(policy_opt, value_opt),
            jax.tree.map(jp.mean, metrics))

  return optimizers.PolicyOptimizer(init, update)
