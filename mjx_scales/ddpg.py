"""DDPG (Lillicrap et al. 2016) on replayed transitions, as goalGAIL's learner.

Thesis Eq. 4.2: the actor follows grad_a Q(s, a, g) grad_theta pi(s, g); the
critic regresses r + gamma Q'(s', pi'(s')) with target networks. One
`update` is one gradient step on each net; `update_targets` moves the
target nets, as often as the caller decides (HER's baselines: once per
cycle of updates).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jp
import optax
from flax import struct

from mjx_scales import normalizer, replay
from mjx_scales.networks import Network
from mjx_scales.optimizers import PolicyOptimizer


@dataclasses.dataclass(frozen=True)
class DDPGConfig:
  # goalGAIL's DDPG+HER (docs/reference-facts.md): lr 1e-4, 2 x 256 nets.
  actor_learning_rate: float = 1e-4
  critic_learning_rate: float = 1e-4
  gamma: float = 0.99
  # Target nets move this far towards the online ones per update_targets
  # (HER's baselines: polyak 0.95).
  target_rate: float = 0.05
  # Weight of the actor's mean squared action in its loss (HER's
  # baselines: action_l2 1); keeps tanh out of saturation.
  action_l2: float = 1.0
  # Targets are clipped to [min_return, clip_return]: with Eq. 3.1's reward
  # and episodes that end at the goal no return exceeds 1 (clip_return 1);
  # a negative reward (goalGAIL's log D) lowers min_return.
  clip_return: float = 1.0
  min_return: float = 0.0
  # Nair et al.'s Q-filter on the BC term: clone an expert action only where
  # the critic rates it above the actor's own (ch. 4.4 names it beside
  # annealing, which the thesis uses).
  q_filter: bool = False


class DDPGNets(NamedTuple):
  actor: Network  # obs -> action in [-1, 1]
  critic: Network  # (obs, action) -> Q


@struct.dataclass
class DDPGParams:
  actor: Any
  critic: Any
  target_actor: Any
  target_critic: Any
  obs_stats: normalizer.RunningStats


@struct.dataclass
class DDPGState:
  actor_opt: Any
  critic_opt: Any


def init_params(nets: DDPGNets, obs_size: int, key: jax.Array) -> DDPGParams:
  actor_key, critic_key = jax.random.split(key)
  actor, critic = nets.actor.init(actor_key), nets.critic.init(critic_key)
  return DDPGParams(actor, critic, actor, critic, normalizer.init(obs_size))


def act(nets: DDPGNets, params: DDPGParams, obs: jax.Array) -> jax.Array:
  return nets.actor.apply(params.actor,
                          normalizer.normalize(params.obs_stats, obs))


def critic_targets(nets: DDPGNets, params: DDPGParams,
                   batch: replay.Transitions, config: DDPGConfig):
  next_obs = normalizer.normalize(params.obs_stats, batch.next_obs)
  next_q = nets.critic.apply(params.target_critic, next_obs,
                             nets.actor.apply(params.target_actor, next_obs))
  target = batch.reward + config.gamma * (1.0 - batch.terminal) * next_q
  return jp.clip(target, config.min_return, config.clip_return)


def critic_loss(nets: DDPGNets, critic_params, obs, action, target):
  q = nets.critic.apply(critic_params, obs, action)
  return jp.mean(jp.square(q - target)), q


def cloning_loss(actor: Network, actor_params, obs: jax.Array,
                 expert_action: jax.Array,
                 keep: jax.Array | None = None) -> jax.Array:
  """Eq. 4.1's behavioural cloning: the mean squared distance of the actor's
  actions to the expert's, over the batch, counting only rows where `keep`
  (a [N] mask) is 1, if given."""
  imitated = actor.apply(actor_params, obs)
  distance = jp.sum(jp.square(imitated - expert_action), -1)
  return jp.mean(distance if keep is None else distance * keep)


def q_filter(nets: DDPGNets, actor_params, critic_params, obs: jax.Array,
             expert_action: jax.Array) -> jax.Array:
  """[N] 1 where Q(s, a_expert) > Q(s, pi(s)) (Nair et al. 2018)."""
  own = nets.critic.apply(critic_params, obs,
                          nets.actor.apply(actor_params, obs))
  expert = nets.critic.apply(critic_params, obs, expert_action)
  return jax.lax.stop_gradient((expert > own).astype(jp.float32))


def actor_loss(nets: DDPGNets, actor_params, critic_params, obs,
               config: DDPGConfig, expert_obs=None, expert_action=None,
               bc_weight=0.0):
  """Eq. 4.2's deterministic policy gradient as a loss, plus bc_weight times
  Eq. 4.1's behavioural cloning on expert (s, g) -> a where given.

  Returns (loss, {'bc_loss', 'bc_kept': the fraction the Q-filter kept}).
  """
  action = nets.actor.apply(actor_params, obs)
  q = nets.critic.apply(critic_params, obs, action)
  loss = -jp.mean(q) + config.action_l2 * jp.mean(jp.square(action))
  bc, kept = jp.zeros(()), jp.ones(())
  if expert_obs is not None:
    keep = (q_filter(nets, actor_params, critic_params, expert_obs,
                     expert_action) if config.q_filter else None)
    bc = cloning_loss(nets.actor, actor_params, expert_obs, expert_action,
                      keep)
    if keep is not None:
      kept = jp.mean(keep)
    loss = loss + bc_weight * bc
  return loss, {'bc_loss': bc, 'bc_kept': kept}


def make_ddpg(nets: DDPGNets, config: DDPGConfig) -> PolicyOptimizer:
  """update(params, state, batch: replay.Transitions, key, expert=None,
  bc_weight=0.) -> (params, state, metrics): one Adam step on the critic,
  then one on the actor; with `expert` transitions the actor also clones
  their actions (Eq. 4.1), weighted by bc_weight (a traced value, so it can
  be annealed)."""
  actor_tx = optax.adam(config.actor_learning_rate)
  critic_tx = optax.adam(config.critic_learning_rate)

  def init(params: DDPGParams) -> DDPGState:
    return DDPGState(actor_tx.init(params.actor),
                     critic_tx.init(params.critic))

  def update(params: DDPGParams, state: DDPGState,
             batch: replay.Transitions, key: jax.Array,
             expert: replay.Transitions | None = None, bc_weight=0.0):
    del key  # deterministic given the batch
    obs = normalizer.normalize(params.obs_stats, batch.obs)
    target = critic_targets(nets, params, batch, config)
    (c_loss, q), grads = jax.value_and_grad(critic_loss, argnums=1,
                                            has_aux=True)(
        nets, params.critic, obs, batch.action, target)
    updates, critic_opt = critic_tx.update(grads, state.critic_opt,
                                           params.critic)
    critic = optax.apply_updates(params.critic, updates)
    expert_obs = expert_action = None
    if expert is not None:
      expert_obs = normalizer.normalize(params.obs_stats, expert.obs)
      expert_action = expert.action
    (a_loss, bc_metrics), grads = jax.value_and_grad(actor_loss, argnums=1,
                                                     has_aux=True)(
        nets, params.actor, critic, obs, config, expert_obs, expert_action,
        bc_weight)
    updates, actor_opt = actor_tx.update(grads, state.actor_opt, params.actor)
    actor = optax.apply_updates(params.actor, updates)
    metrics = {'critic_loss': c_loss, 'actor_loss': a_loss,
               'q_mean': jp.mean(q), 'target_mean': jp.mean(target),
               'reward_mean': jp.mean(batch.reward)}
    if expert is not None:
      metrics['bc_loss'] = bc_metrics['bc_loss']
      if config.q_filter:
        metrics['bc_kept'] = bc_metrics['bc_kept']
    return (params.replace(actor=actor, critic=critic),
            DDPGState(actor_opt, critic_opt), metrics)

  return PolicyOptimizer(init, update)


def polyak(target, online, rate):
  """Moves every leaf of `target` `rate` of the way to `online`'s."""
  return jax.tree.map(lambda t, o: (1.0 - rate) * t + rate * o, target,
                      online)


def update_targets(params: DDPGParams, rate: float) -> DDPGParams:
  """Polyak-averages the target nets `rate` of the way to the online ones."""
  return params.replace(
      target_actor=polyak(params.target_actor, params.actor, rate),
      target_critic=polyak(params.target_critic, params.critic, rate))
