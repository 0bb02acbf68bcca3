"""Option-Critic for continuous actions (PPOC), in HiPPO's engine.

One of the prior hierarchical methods HiPPO is compared with (thesis ch. 2.7,
Fig. 2.11, A.7): Bacon et al.'s option-critic with Gaussian intra-option
policies and a softmax policy over options trained by PPO (Klissarov et al.,
"Learnings Options End-to-End for Continuous Action Tasks"). Where HiPPO
draws a time-commitment p ~ U{p_min..p_max}, an option here runs until its
learned termination beta(s, w) fires, and the policy over options then
chooses afresh.

The levels are HiPPO's networks (`hippo.make_nets`) with the time feature
held at 0: the manager is the policy over options pi_O(w | s) with b_h(s) =
V_O(s), and the skills are the intra-option policies pi(a | s, w) with the
skill-conditioned baseline b_l(s, w) = Q_O(s, w). Both are trained by
`hippo.two_level_loss` (the manager on its decisions, the options on every
step). The terminations minimise the option-critic's termination loss

  E_t[ beta(s_t, w_{t-1}) (Q_O(s_t, w_{t-1}) - V_O(s_t) + margin) ]

over the steps where an option was running, the advantage held fixed: an
option whose value is below the state's ends more often, and `margin` (the
deliberation cost xi) keeps options from ending at every step.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jp
from flax import struct

from mjx_scales import agent, hippo, networks, optimizers
from mjx_scales import rollout, task_training
from mjx_scales.trainer import Trainer


@dataclasses.dataclass(frozen=True)
class OptionCriticConfig:
  """The terminations' settings; both levels' PPO settings and the number of
  options are a `hippo.HiPPOConfig` beside it (`num_skills`)."""

  # xi: the deliberation cost added to the termination advantage.
  margin: float = 0.01
  termination_hidden: tuple[int, ...] = (32, 32)
  termination_coef: float = 1.0


class OptionCriticNets(NamedTuple):
  """levels: HiPPO's two; termination: obs -> one beta logit per option."""

  levels: hippo.HiPPONets
  termination: networks.Network


@struct.dataclass
class OptionCriticParams:
  manager: agent.AgentParams
  skills: agent.AgentParams
  termination: Any  # beta's weights: obs -> one logit per option

  def levels(self) -> hippo.HiPPOParams:
    return hippo.HiPPOParams(self.manager, self.skills)


@struct.dataclass
class OptionCriticBatch:
  """Both levels' samples and, per step, the option that was running.

  Attributes:
    levels: the two levels' batch (`hippo.make_batch`).
    obs: [N, O] the observation beta reads.
    previous: [N] the option running when the step began.
    advantage: [N] Q_O(s, previous) - V_O(s), held fixed.
    valid: [N] steps where an option was running (not an episode's first).
  """

  levels: hippo.HiPPOBatch
  obs: jax.Array
  previous: jax.Array
  advantage: jax.Array
  valid: jax.Array


def make_nets(obs_size: int, agent_obs_size: int, action_size: int,
              levels_config: hippo.HiPPOConfig, config: OptionCriticConfig,
              **level_kwargs) -> OptionCriticNets:
  """HiPPO's two levels (`hippo.make_nets`' keywords) and beta's MLP."""
  if not levels_config.skill_baseline:
    raise ValueError('the terminations read Q_O(s, w): the skill-conditioned '
                     'baseline must be on')
  levels = hippo.make_nets(obs_size, agent_obs_size, action_size,
                           levels_config, **level_kwargs)
  termination = networks.mlp(obs_size, levels_config.num_skills,
                             config.termination_hidden)
  return OptionCriticNets(levels, termination)


def init_params(nets: OptionCriticNets, obs_size: int, agent_obs_size: int,
                num_options: int, key: jax.Array,
                time_feature: bool = True) -> OptionCriticParams:
  level_key, beta_key = jax.random.split(key)
  levels = hippo.init_params(nets.levels, obs_size, agent_obs_size,
                             num_options, level_key, time_feature)
  return OptionCriticParams(levels.manager, levels.skills,
                            nets.termination.init(beta_key))


def termination_probs(nets: OptionCriticNets, weights, obs: jax.Array):
  """beta(s, w) for every option w: [..., K]."""
  return jax.nn.sigmoid(nets.termination.apply(weights, obs))


def option_critic_policy(nets: OptionCriticNets,
                         levels_config: hippo.HiPPOConfig,
                         agent_obs_size: int,
                         deterministic: bool = False) -> rollout.Policy:
  """Options run until beta fires; params are `OptionCriticParams`.

  extras: HiPPO's ('log_prob', 'manager_log_prob', 'decision', 'latent',
  'time' = 0) and 'previous', the option running when the step began, with
  'running' 1 where one was (every step but an episode's first).
  """
  k = levels_config.num_skills
  levels = nets.levels

  def init_carry(key, batch):
    del key
    return jp.zeros((batch,), jp.int32), jp.zeros((batch,), bool)

  def step(params: OptionCriticParams, carry, obs, key):
    previous, running = carry
    t_key, z_key, a_key = jax.random.split(key, 3)
    beta = jp.take_along_axis(
        termination_probs(nets, params.termination, obs),
        previous[..., None], -1)[..., 0]
    ends = (beta > 0.5) if deterministic else (
        jax.random.uniform(t_key, beta.shape) < beta)
    decide = ~running | ends
    time = jp.zeros(obs.shape[:-1], obs.dtype)
    m_dist = agent.dist_params(levels.manager, params.manager,
                               hippo.manager_input(obs, time))
    chosen = (levels.manager.dist.mode(m_dist) if deterministic
              else levels.manager.dist.sample(m_dist, z_key))
    option = jp.where(decide, chosen.astype(jp.int32), previous)
    s_dist = agent.dist_params(levels.skills, params.skills, hippo.skill_input(
        obs, time, option, agent_obs_size, k,
        levels_config.skill_time_feature))
    action = (levels.skills.dist.mode(s_dist) if deterministic
              else levels.skills.dist.sample(s_dist, a_key))
    extras = {'log_prob': levels.skills.dist.log_prob(s_dist, action),
              'manager_log_prob': levels.manager.dist.log_prob(m_dist,
                                                               option),
              'decision': decide.astype(obs.dtype), 'latent': option,
              'time': time, 'previous': previous,
              'running': running.astype(obs.dtype)}
    return action, (option, jp.ones_like(running)), extras

  return rollout.Policy(init_carry, step)


def make_batch(nets: OptionCriticNets, levels_config: hippo.HiPPOConfig,
               agent_obs_size: int, params: OptionCriticParams,
               traj: rollout.Trajectory, final_obs: jax.Array,
               bootstrap: jax.Array, gamma: float,
               lam: float) -> OptionCriticBatch:
  k = levels_config.num_skills
  levels = hippo.make_batch(nets.levels, levels_config, agent_obs_size,
                            params.levels(), traj, final_obs, bootstrap,
                            gamma, lam)
  ex = traj.extras
  zero = jp.zeros_like(ex['time'])
  q = nets.levels.skills.value.apply(
      params.skills.value, hippo.skill_value_input(
          traj.obs, zero, ex['previous'], k))
  v = agent.values(nets.levels.manager, params.manager,
                   hippo.manager_input(traj.obs, zero))
  flat = lambda x: x.reshape((-1,) + x.shape[2:])
  return OptionCriticBatch(
      levels, flat(traj.obs), flat(ex['previous']),
      jax.lax.stop_gradient(flat(q - v)), flat(traj.valid * ex['running']))


def termination_loss(nets: OptionCriticNets, config: OptionCriticConfig,
                     weights, batch: OptionCriticBatch):
  beta = jp.take_along_axis(termination_probs(nets, weights, batch.obs),
                            batch.previous[..., None], -1)[..., 0]
  loss = agent.masked_mean(beta * (batch.advantage + config.margin),
                           batch.valid)
  return loss, {'termination_loss': loss,
                'termination_prob': agent.masked_mean(beta, batch.valid)}


@struct.dataclass
class OptionCriticState:
  opt: Any


def make_option_critic(nets: OptionCriticNets,
                       levels_config: hippo.HiPPOConfig,
                       config: OptionCriticConfig):
  """Adam over both levels (HiPPO's losses and step sizes) and beta (the
  policies' step size), epochs x minibatches as HiPPO's."""
  h = levels_config
  tx = hippo.levels_adam(h, extra_policy_parts=('termination',))

  def trainable(params: OptionCriticParams):
    return {'manager': params.manager.policy, 'skills': params.skills.policy,
            'manager_value': params.manager.value,
            'skill_value': params.skills.value,
            'termination': params.termination}

  def init(params: OptionCriticParams) -> OptionCriticState:
    return OptionCriticState(tx.init(trainable(params)))

  def loss_fn(weights, params: OptionCriticParams, batch: OptionCriticBatch):
    loss, metrics = hippo.two_level_loss(nets.levels, h, weights,
                                         params.levels(), batch.levels)
    t_loss, t_metrics = termination_loss(nets, config,
                                         weights['termination'], batch)
    return loss + config.termination_coef * t_loss, dict(metrics,
                                                         **t_metrics)

  def update(params: OptionCriticParams, state: OptionCriticState,
             batch: OptionCriticBatch, key: jax.Array):
    norm = lambda b: b.replace(advantage=agent.normalize_advantages(
        b.advantage, b.valid))
    batch = batch.replace(levels=batch.levels.replace(
        manager=norm(batch.levels.manager), skills=norm(batch.levels.skills)))
    weights, opt, metrics = hippo.adam_epochs(
        tx, lambda w, mb: loss_fn(w, params, mb), trainable(params),
        state.opt, batch, key, h.epochs, h.num_minibatches)
    params = OptionCriticParams(
        params.manager.replace(policy=weights['manager'],
                               value=weights['manager_value']),
        params.skills.replace(policy=weights['skills'],
                              value=weights['skill_value']),
        weights['termination'])
    return params, OptionCriticState(opt), metrics

  return optimizers.PolicyOptimizer(init, update)


def make_option_critic_trainer(env, nets: OptionCriticNets,
                               levels_config: hippo.HiPPOConfig,
                               config: OptionCriticConfig, training,
                               agent_obs_size: int | None = None,
                               skill_params: Any = None,
                               skill_obs_stats: Any = None) -> Trainer:
  """The `Trainer` of Option-Critic on the env's own tasks: `task_training`'s
  loop with the options' policy, batch and optimiser (as HiPPO's); the
  options start from `skill_params`, pretrained skills, when given
  (`hippo.make_hippo_trainer`'s)."""
  agent_obs_size = agent_obs_size or env.agent_obs_size
  obs_size = env.observation_size

  def batch(params, traj, final_obs, bootstrap):
    return make_batch(nets, levels_config, agent_obs_size, params, traj,
                      final_obs, bootstrap, training.gamma,
                      training.gae_lambda)

  init = hippo.pretrained_init(
      lambda key: init_params(nets, obs_size, agent_obs_size,
                              levels_config.num_skills, key,
                              levels_config.skill_time_feature),
      skill_params, skill_obs_stats)

  return task_training.make_task_trainer(
      env, None, make_option_critic(nets, levels_config, config), training,
      policy=option_critic_policy(nets, levels_config, agent_obs_size),
      transform=hippo.mean_period, init_params=init, make_batch=batch,
      eval_policies={d: option_critic_policy(nets, levels_config,
                                             agent_obs_size, deterministic=d)
                     for d in (False, True)})
