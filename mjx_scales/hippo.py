"""HiPPO: the manager and its skills trained end to end with PPO (thesis ch. 2.6, Algorithms 2-3).

Acting (Algorithm 2) is a `rollout.Policy` whose carry holds the skill z,
the steps left of its time-commitment and the commitment p ~ U{p_min..p_max},
drawn afresh at each manager decision. Both levels see the time feature
(steps left) / p_max after their observation. Learning uses Lemma 1: z is
treated as observed, so log P(tau) splits into the manager's and the skills'
log-likelihoods, each with its own clipped ratio (L^CLIP_HiPPO) and its own
baseline (Lemma 2): b_h(s) for the manager and the skill-conditioned
b_l(s, z) for the skills. Each level is an `agent` actor-critic, and their
two PPO surrogates share one Adam step.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jp
import optax
from flax import struct

from mjx_scales import agent, distributions, gae, networks, normalizer
from mjx_scales import optimizers, ppo
from mjx_scales import rollout, skills, task_training
from mjx_scales.trainer import Trainer


@dataclasses.dataclass(frozen=True)
class HiPPOConfig:
  """Appendix A.2 and docs/reference-facts.md's HiPPO settings."""

  num_skills: int = 6
  p_min: int = 5
  p_max: int = 15
  clip_eps: float = 0.1
  # False: both levels' ratios unclipped, the hierarchical vanilla policy
  # gradient (HierVPG, Fig. 2.11), otherwise HiPPO.
  clip_ratio: bool = True
  learning_rate: float = 3e-3
  # The baselines' Adam step size; A.2 gives one rate for all (equal rates
  # are one Adam step over every weight: Adam is elementwise).
  value_learning_rate: float = 3e-3
  epochs: int = 10  # gradient updates per iteration.
  num_minibatches: int = 1
  max_grad_norm: float = 0.5
  entropy_coef: float = 0.0
  # b_l(s, z) for the skills (Fig. 2.10); False: the manager's b_h(s).
  skill_baseline: bool = True
  value_coef: float = 0.5
  # MLSH's schedule (`mlsh_schedule`) when mlsh_period > 0: the manager
  # restarts every mlsh_period iterations and trains alone for the first
  # mlsh_warmup of them. 0: HiPPO's joint training throughout.
  mlsh_period: int = 0
  mlsh_warmup: int = 0
  # Whether the skills see the time feature (steps left / p_max). False:
  # agent obs and z only, the inputs of a skill pretrained alone (SNN4HRL's
  # or DIAYN's), which `with_pretrained_skills` then loads (Fig. 2.12).
  skill_time_feature: bool = True
  # False: the skills stay as they start (pretrained ones, frozen) and only
  # the manager and the baselines learn, Fig. 2.12's manager over fixed
  # skills trained with PPO.
  train_skills: bool = True


class HiPPONets(NamedTuple):
  """manager: obs + time -> logits over skills, value b_h; skills: agent
  obs + time + one-hot z -> Gaussian, value b_l (or unused)."""

  manager: networks.ActorCritic
  skills: networks.ActorCritic


@struct.dataclass
class HiPPOParams:
  manager: agent.AgentParams
  skills: agent.AgentParams


@struct.dataclass
class HiPPOBatch:
  """Both levels' samples over the same N steps.

  Attributes:
    manager: the manager's surrogate samples, valid at decision steps only;
      its obs and target also train b_h at every step.
    skills: the skills' surrogate samples; its target trains b_l.
    step_valid: [N] the steps both baselines regress on.
    skill_value_obs: [N, O + 1 + K] b_l's inputs (the full observation).
    num_envs: B, where N = T * B steps are laid out time-major; 0 when
      unknown (then Lemma 1's gradient check is skipped).
  """

  manager: agent.Batch
  skills: agent.Batch
  step_valid: jax.Array
  skill_value_obs: jax.Array
  num_envs: int = struct.field(pytree_node=False, default=0)


def make_nets(obs_size: int, agent_obs_size: int, action_size: int,
              config: HiPPOConfig, skill_hidden=(64, 64),
              manager_hidden=(32, 32), value_hidden=(64, 64),
              integration: str = 'bilinear',
              init_std: float = 1.0, act: str = 'tanh') -> HiPPONets:
  """docs/reference-facts.md: manager (32, 32) categorical, bilinear SNN skills
  (64, 64)."""
  k = config.num_skills
  manager = networks.ActorCritic(
      networks.categorical_policy(obs_size + 1, k, manager_hidden, act),
      networks.value_net(obs_size + 1, value_hidden, act),
      distributions.Categorical())
  skill_in = agent_obs_size + int(config.skill_time_feature)
  skill_nets = networks.ActorCritic(
      networks.snn_policy(skill_in, action_size, k, integration, skill_hidden,
                          act, init_std=init_std),
      networks.value_net(obs_size + 1 + k, value_hidden, act))
  return HiPPONets(manager, skill_nets)


def init_params(nets: HiPPONets, obs_size: int, agent_obs_size: int,
                num_skills: int, key: jax.Array,
                time_feature: bool = True) -> HiPPOParams:
  """Raw observations (rllab feeds them unnormalised)."""
  m_key, s_key = jax.random.split(key)
  manager = agent.init_params(nets.manager, obs_size + 1, m_key).replace(
      obs_stats=normalizer.identity(obs_size + 1))
  skill_in = agent_obs_size + int(time_feature) + num_skills
  skill = agent.init_params(nets.skills, skill_in, s_key).replace(
      obs_stats=normalizer.identity(skill_in))
  return HiPPOParams(manager, skill)


def manager_input(obs, time):
  return jp.concatenate([obs, time[..., None]], -1)


def skill_input(obs, time, latent, agent_obs_size, num_skills,
                time_feature: bool = True):
  own = obs[..., :agent_obs_size]
  return skills.with_latent(manager_input(own, time) if time_feature else own,
                            latent, num_skills)


def with_pretrained_skills(params: HiPPOParams, skill_params: Any,
                           obs_stats: normalizer.RunningStats | None = None
                           ) -> HiPPOParams:
  """`params` whose skills are a pretrained latent policy's weights (and its
  observation statistics), to fine-tune end to end (Fig. 2.12). The
  policy must have HiPPO's skill network with `skill_time_feature=False`:
  `networks.snn_policy` over the agent observation, the same widths and
  integration.

  Raises:
    ValueError: the pretrained weights' shapes are not the skills'.
  """
  shapes = lambda tree: jax.tree.map(jp.shape, tree)
  if jax.tree.structure(skill_params) != jax.tree.structure(
      params.skills.policy) or shapes(skill_params) != shapes(
          params.skills.policy):
    raise ValueError('the pretrained skills are not this HiPPO\'s skill '
                     'network (build it with skill_time_feature=False and '
                     'the pretraining\'s widths and integration)')
  skill = params.skills.replace(policy=skill_params)
  if obs_stats is not None:
    skill = skill.replace(obs_stats=obs_stats)
  return params.replace(skills=skill)


def skill_value_input(obs, time, latent, num_skills):
  return skills.with_latent(manager_input(obs, time), latent, num_skills)


def hippo_policy(nets: HiPPONets, config: HiPPOConfig, agent_obs_size: int,
                 deterministic: bool = False) -> rollout.Policy:
  """Algorithm 2 as a policy; params are `HiPPOParams`.

  extras: 'log_prob' (the skill's), 'manager_log_prob', 'decision' (1 where
  the manager chose), 'latent', 'time' (the time feature the step saw).
  """
  k, p_max = config.num_skills, config.p_max

  def init_carry(key, batch):
    del key
    zeros = jp.zeros((batch,), jp.int32)
    return zeros, zeros  # (latent, steps left): 0 left, decide at once

  def step(params: HiPPOParams, carry, obs, key):
    latent, left = carry
    p_key, z_key, a_key = jax.random.split(key, 3)
    decide = left <= 0
    period = jax.random.randint(p_key, left.shape, config.p_min,
                                config.p_max + 1)
    left = jp.where(decide, period, left)
    time = left.astype(obs.dtype) / p_max
    m_dist = agent.dist_params(nets.manager, params.manager,
                               manager_input(obs, time))
    chosen = (nets.manager.dist.mode(m_dist) if deterministic
              else nets.manager.dist.sample(m_dist, z_key))
    latent = jp.where(decide, chosen.astype(jp.int32), latent)
    s_dist = agent.dist_params(
        nets.skills, params.skills,
        skill_input(obs, time, latent, agent_obs_size, k,
                    config.skill_time_feature))
    action = (nets.skills.dist.mode(s_dist) if deterministic
              else nets.skills.dist.sample(s_dist, a_key))
    extras = {'log_prob': nets.skills.dist.log_prob(s_dist, action),
              'manager_log_prob': nets.manager.dist.log_prob(m_dist, latent),
              'decision': decide.astype(obs.dtype), 'latent': latent,
              'time': time}
    return action, (latent, left - 1), extras

  return rollout.Policy(init_carry, step)


def make_batch(nets: HiPPONets, config: HiPPOConfig, agent_obs_size: int,
               params: HiPPOParams, traj: rollout.Trajectory,
               final_obs: jax.Array, bootstrap: jax.Array, gamma: float,
               lam: float) -> HiPPOBatch:
  """Advantages for both levels from the same rewards (Lemma 2): the
  manager's against b_h(s, time), the skills' against b_l(s, time, z)."""
  k = config.num_skills
  ex = traj.extras
  m_obs = manager_input(traj.obs, ex['time'])
  s_obs = skill_input(traj.obs, ex['time'], ex['latent'], agent_obs_size, k,
                      config.skill_time_feature)
  v_obs = skill_value_input(traj.obs, ex['time'], ex['latent'], k)
  # The step after the horizon would decide afresh: time feature 1 at most.
  last_time = jp.ones_like(ex['time'][-1])
  v_h = agent.values(nets.manager, params.manager, m_obs)
  last_h = agent.values(nets.manager, params.manager,
                        manager_input(final_obs, last_time)) * bootstrap
  adv_h, target_h = gae.compute_gae(traj.reward, v_h, traj.done, traj.valid,
                                    last_h, gamma, lam)
  if config.skill_baseline:
    v_l = nets.skills.value.apply(params.skills.value, v_obs)
    last_l = nets.skills.value.apply(params.skills.value, skill_value_input(
        final_obs, last_time, ex['latent'][-1], k)) * bootstrap
    adv_l, target_l = gae.compute_gae(traj.reward, v_l, traj.done,
                                      traj.valid, last_l, gamma, lam)
  else:
    adv_l, target_l = adv_h, target_h
  flat = lambda x: x.reshape((-1,) + x.shape[2:])
  manager = agent.Batch(flat(m_obs), flat(ex['latent']),
                        flat(ex['manager_log_prob']), flat(adv_h),
                        flat(target_h), flat(traj.valid * ex['decision']))
  skill = agent.Batch(flat(s_obs), flat(traj.action), flat(ex['log_prob']),
                      flat(adv_l), flat(target_l), flat(traj.valid))
  return HiPPOBatch(manager, skill, flat(traj.valid), flat(v_obs),
                    num_envs=traj.valid.shape[1])


def value_loss(nets: HiPPONets, weights, batch: HiPPOBatch,
               skill_baseline: bool) -> jax.Array:
  """b_h(s) and, with the skill baseline, b_l(s, z), on every valid step."""
  pred_h = nets.manager.value.apply(weights['manager_value'],
                                    batch.manager.obs)
  loss = agent.masked_mean(jp.square(pred_h - batch.manager.target),
                           batch.step_valid)
  if skill_baseline:
    pred_l = nets.skills.value.apply(weights['skill_value'],
                                     batch.skill_value_obs)
    loss += agent.masked_mean(jp.square(pred_l - batch.skills.target),
                              batch.step_valid)
  return loss


def skill_overlap(nets: HiPPONets, params: HiPPOParams, batch: agent.Batch,
                  num_skills: int) -> jax.Array:
  """Lemma 1's epsilon as Table 2.2 measures it: the mean over steps of
  max_{z' != z} pi_l(a | s, z') / pi_l(a | s, z), z the step's own skill.

  Small values mean diverse skills, where treating z as observed (Eq. 2.6)
  is accurate.
  """
  obs, own = batch.obs[..., :-num_skills], batch.obs[..., -num_skills:]
  z = jp.argmax(own, -1)

  def log_prob(latent):
    x = skills.with_latent(obs, jp.full(z.shape, latent), num_skills)
    dist = agent.dist_params(nets.skills, params.skills, x)
    return nets.skills.dist.log_prob(dist, batch.action)

  logps = jax.vmap(log_prob)(jp.arange(num_skills))  # [K, N]
  mine = jp.take_along_axis(logps, z[None], 0)[0]
  others = jp.where(jp.arange(num_skills)[:, None] == z[None], -jp.inf, logps)
  # Clipped at 1e4 so that one improbable action cannot swamp the mean.
  ratio = jp.exp(jp.minimum(jp.max(others, 0) - mine, jp.log(1e4)))
  return agent.masked_mean(ratio, batch.valid)


def _by_trajectory(batch: HiPPOBatch):
  """The surrogate samples as [B, T, ...] trajectories."""
  b = batch.num_envs
  by_env = lambda x: jp.swapaxes(x.reshape((-1, b) + x.shape[1:]), 0, 1)
  return (by_env(batch.manager.obs), by_env(batch.manager.valid),
          by_env(batch.skills.obs), by_env(batch.skills.action),
          by_env(batch.skills.valid))


def _log_likelihoods(nets: HiPPONets, params: HiPPOParams, num_skills: int,
                     weights, m_obs, decision, s_obs, action, valid):
  """One trajectory's ([T, ...] inputs) (exact, approximate) log P(tau)."""
  k, horizon = num_skills, valid.shape[0]
  manager = params.manager.replace(policy=weights['manager'])
  skill = params.skills.replace(policy=weights['skills'])
  base, own = s_obs[:, :-k], jp.argmax(s_obs[:, -k:], -1)
  every = jp.arange(k)
  m_dist = agent.dist_params(nets.manager, manager, m_obs)
  lp_h = jax.vmap(lambda j: nets.manager.dist.log_prob(
      m_dist, jp.full((horizon,), j)))(every)  # [K, T]
  lp_l = jax.vmap(lambda j: nets.skills.dist.log_prob(agent.dist_params(
      nets.skills, skill, skills.with_latent(
          base, jp.full((horizon,), j), k)), action))(every)  # [K, T]
  # Segment s holds the steps from the s-th decision to the next; ids out of
  # range (invalid steps) are dropped by segment_sum.
  segment = jp.where(valid > 0, jp.cumsum(decision > 0) - 1, horizon)
  total = lambda x: jax.ops.segment_sum(x, segment, horizon)
  joint = total((lp_h * decision).T) + total((lp_l * valid).T)  # [T, K]
  starts = total(decision)
  chosen = total(own * decision).astype(jp.int32)
  exact = jp.where(starts > 0, jax.nn.logsumexp(joint, -1), 0.0)
  approx = jp.where(starts > 0, jp.take_along_axis(
      joint, chosen[:, None], -1)[:, 0], 0.0)
  return jp.sum(exact), jp.sum(approx)


def trajectory_log_likelihoods(nets: HiPPONets, params: HiPPOParams,
                               batch: HiPPOBatch, num_skills: int):
  """Per trajectory, log P(tau)'s policy terms two ways: ([B] exact, [B]
  approximate).

  exact (Eq. 2.5): each segment of one time-commitment marginalises its
  skill, log sum_j pi_h(z_j | s_kp) prod_t pi_l(a_t | s_t, z_j).
  approximate (Eq. 2.6, Lemma 1): z treated as observed, log pi_h(z_kp |
  s_kp) + sum_t log pi_l(a_t | s_t, z_kp).
  """
  weights = {'manager': params.manager.policy, 'skills': params.skills.policy}
  one = lambda *t: _log_likelihoods(nets, params, num_skills, weights, *t)
  return jax.vmap(one)(*_by_trajectory(batch))


def gradient_cosine(nets: HiPPONets, params: HiPPOParams, batch: HiPPOBatch,
                    num_skills: int) -> tuple[jax.Array, jax.Array]:
  """Table 2.2's check of Lemma 1: the cosine similarity between the
  gradients of the exact (Eq. 2.5) and approximate (Eq. 2.6) log-likelihood
  of each trajectory, w.r.t. both levels' policy parameters. (mean, std)
  over the batch's trajectories."""
  weights = {'manager': params.manager.policy, 'skills': params.skills.policy}

  def grads(*trajectory):
    pair = lambda w: _log_likelihoods(nets, params, num_skills, w, *trajectory)
    exact = jax.grad(lambda w: pair(w)[0])(weights)
    approx = jax.grad(lambda w: pair(w)[1])(weights)
    flat = lambda tree: jp.concatenate(
        [x.reshape(-1) for x in jax.tree.leaves(tree)])
    return flat(exact), flat(approx)

  exact, approx = jax.vmap(grads)(*_by_trajectory(batch))  # [B, P] each
  norm = lambda g: jp.sqrt(jp.sum(jp.square(g), -1))
  cosine = jp.sum(exact * approx, -1) / jp.maximum(
      norm(exact) * norm(approx), 1e-30)
  return jp.mean(cosine), jp.std(cosine)


@struct.dataclass
class HiPPOState:
  opt: Any  # Adam over both levels' policies and baselines


def two_level_loss(nets: HiPPONets, config: HiPPOConfig, weights,
                   params: HiPPOParams, batch: HiPPOBatch):
  """L^CLIP_HiPPO over both levels plus their baselines' regression:
  (loss, metrics). weights: {'manager', 'skills', 'manager_value',
  'skill_value'}, the trainable weights; params gives the rest."""
  clip_eps = config.clip_eps if config.clip_ratio else None
  m_loss, m_metrics = ppo.surrogate_loss(
      nets.manager, weights['manager'], params.manager.obs_stats,
      batch.manager, clip_eps, config.entropy_coef)
  s_loss, s_metrics = ppo.surrogate_loss(
      nets.skills, weights['skills'], params.skills.obs_stats,
      batch.skills, clip_eps, config.entropy_coef)
  # L^CLIP_HiPPO sums the manager's terms over its decisions and the
  # skills' over every step: per step, the manager's weighs 1/p as much.
  decisions = jp.sum(batch.manager.valid) / jp.maximum(
      jp.sum(batch.skills.valid), 1.0)
  v_loss = value_loss(nets, weights, batch, config.skill_baseline)
  # Frozen skills add no gradient, so none reaches the global-norm clip.
  skill_term = s_loss if config.train_skills else 0.0
  loss = decisions * m_loss + skill_term + config.value_coef * v_loss
  metrics = {'manager_' + k: v for k, v in m_metrics.items()}
  metrics.update({'skill_' + k: v for k, v in s_metrics.items()})
  metrics['value_loss'] = v_loss
  return loss, metrics


def adam_epochs(tx: optax.GradientTransformation, loss_fn, weights, opt,
                batch, key: jax.Array, epochs: int, num_minibatches: int):
  """`epochs` passes of `num_minibatches` shuffled minibatches, one `tx` step
  on `loss_fn(weights, minibatch) -> (loss, metrics)` each: (weights, opt
  state, metrics averaged over the steps)."""
  def minibatch_step(carry, mb):
    weights, opt = carry
    grads, metrics = jax.grad(loss_fn, has_aux=True)(weights, mb)
    updates, opt = tx.update(grads, opt, weights)
    return (optax.apply_updates(weights, updates), opt), metrics

  def epoch(carry, epoch_key):
    return jax.lax.scan(minibatch_step, carry, agent.minibatches(
        epoch_key, batch, num_minibatches))

  (weights, opt), metrics = jax.lax.scan(epoch, (weights, opt),
                                         jax.random.split(key, epochs))
  return weights, opt, jax.tree.map(jp.mean, metrics)


def levels_adam(config: HiPPOConfig, extra_policy_parts: tuple[str, ...] = ()
                ) -> optax.GradientTransformation:
  """The two levels' step: global-norm clipping, then Adam at the policies'
  rate on 'manager', 'skills' (and `extra_policy_parts`) and at the
  baselines' rate on 'manager_value' and 'skill_value'."""
  labels = {'manager': 'policy', 'skills': 'policy',
            'manager_value': 'value', 'skill_value': 'value'}
  labels.update({part: 'policy' for part in extra_policy_parts})
  return optax.chain(
      optax.clip_by_global_norm(config.max_grad_norm),
      optax.multi_transform(
          {'policy': optax.adam(config.learning_rate),
           'value': optax.adam(config.value_learning_rate)}, labels))


def mean_period(traj, final_obs):
  """A trainer transform that leaves the batch as it is and logs the mean
  steps between the manager's decisions ('mean_period')."""
  decisions = jp.sum(traj.extras['decision'] * traj.valid)
  return traj, final_obs, {
      'mean_period': jp.sum(traj.valid) / jp.maximum(decisions, 1.0)}


def make_hippo(nets: HiPPONets, config: HiPPOConfig):
  """The optimiser: init(params) -> state; update(params, state, batch,
  key) -> (params, state, metrics), epochs x minibatches of Adam on both
  levels' surrogates and baselines."""
  tx = levels_adam(config)

  def trainable(params: HiPPOParams):
    return {'manager': params.manager.policy, 'skills': params.skills.policy,
            'manager_value': params.manager.value,
            'skill_value': params.skills.value}

  def init(params: HiPPOParams) -> HiPPOState:
    return HiPPOState(tx.init(trainable(params)))

  def loss_fn(weights, params: HiPPOParams, batch: HiPPOBatch):
    return two_level_loss(nets, config, weights, params, batch)

  def update(params: HiPPOParams, state: HiPPOState, batch: HiPPOBatch,
             key: jax.Array):
    overlap = (skill_overlap(nets, params, batch.skills, config.num_skills)
               if config.num_skills > 1 else jp.zeros(()))
    cosine = (gradient_cosine(nets, params, batch, config.num_skills)
              if batch.num_envs else None)
    norm = lambda b: b.replace(advantage=agent.normalize_advantages(
        b.advantage, b.valid))
    batch = batch.replace(manager=norm(batch.manager),
                          skills=norm(batch.skills))

    weights, opt, metrics = adam_epochs(
        tx, lambda w, mb: loss_fn(w, params, mb), trainable(params),
        state.opt, batch, key, config.epochs, config.num_minibatches)
    skill_policy = (weights['skills'] if config.train_skills
                    else params.skills.policy)
    params = HiPPOParams(
        params.manager.replace(policy=weights['manager'],
                               value=weights['manager_value']),
        params.skills.replace(policy=skill_policy,
                              value=weights['skill_value']))
    metrics['skill_overlap'] = overlap
    if cosine is not None:
      metrics['gradient_cosine'], metrics['gradient_cosine_std'] = cosine
    return params, HiPPOState(opt), metrics

  return optimizers.PolicyOptimizer(init, update)


@struct.dataclass
class MLSHState:
  inner: Any  # the wrapped optimiser's state
  iteration: jax.Array  # shape=(), int32: updates so far


def _reset_manager_moments(opt_state):
  """`opt_state` with every leaf under the manager's weights zeroed (Adam's
  moments of 'manager' and 'manager_value'); the step counts stay."""
  def reset(path, leaf):
    keys = {getattr(k, 'key', None) for k in path}
    return jp.zeros_like(leaf) if keys & {'manager', 'manager_value'} else leaf

  return jax.tree_util.tree_map_with_path(reset, opt_state)


def mlsh_schedule(optimizer: optimizers.PolicyOptimizer,
                  init_manager: Any, period: int,
                  warmup: int) -> optimizers.PolicyOptimizer:
  """MLSH's training schedule (Frans et al.; thesis ch. 2.7, Fig. 2.11) on a
  two-level optimiser: every `period` updates the manager starts afresh
  (new weights from `init_manager(key)`, its Adam moments zeroed), and for
  the first `warmup` updates of each period only the manager learns; then
  both do. The thesis's values: period 60, warm-up 20 (so 40 joint).

  Args:
    optimizer: the HiPPO optimiser (`make_hippo`) to wrap.
    init_manager: key -> a fresh `agent.AgentParams` for the manager.
    period, warmup: updates per period, and manager-only updates in each.
  """
  if not 0 <= warmup < period:
    raise ValueError(f'need 0 <= warmup < period, got {warmup}, {period}')

  def init(params: HiPPOParams) -> MLSHState:
    return MLSHState(optimizer.init(params), jp.zeros((), jp.int32))

  def update(params: HiPPOParams, state: MLSHState, batch: HiPPOBatch,
             key: jax.Array):
    key, reset_key = jax.random.split(key)
    phase = state.iteration % period
    new, inner, metrics = optimizer.update(params, state.inner, batch, key)
    keep = lambda old, moved: jax.tree.map(
        lambda a, b: jp.where(phase < warmup, a, b), old, moved)
    new = new.replace(skills=keep(params.skills, new.skills))
    # The period's last update hands the next rollout a fresh manager.
    last = phase == period - 1
    fresh = init_manager(reset_key)
    new = new.replace(manager=jax.tree.map(
        lambda a, b: jp.where(last, a, b), fresh, new.manager))
    inner = jax.tree.map(lambda a, b: jp.where(last, a, b),
                         _reset_manager_moments(inner), inner)
    metrics = dict(metrics, skills_frozen=(phase < warmup).astype(jp.float32))
    return new, MLSHState(inner, state.iteration + 1), metrics

  return optimizers.PolicyOptimizer(init, update)


def pretrained_init(init: Any, skill_params: Any = None,
                    obs_stats: normalizer.RunningStats | None = None) -> Any:
  """`init` (key -> params with `.skills`) whose skills start as the
  pretrained policy `skill_params` (`with_pretrained_skills`); `init`
  itself when there is none. Traces `init` once, so that skills of the
  wrong shapes raise the one-line ValueError here, before any compile."""
  if skill_params is None:
    return init
  load = lambda key: with_pretrained_skills(init(key), skill_params,
                                            obs_stats)
  jax.eval_shape(load, jax.random.PRNGKey(0))
  return load


def make_hippo_trainer(env, nets: HiPPONets, config: HiPPOConfig,
                       training, agent_obs_size: int | None = None,
                       skill_params: Any = None,
                       skill_obs_stats: normalizer.RunningStats | None = None
                       ) -> Trainer:
  """The `Trainer` of HiPPO (Algorithm 3) on the env's own tasks: the loop
  of `task_training` with the hierarchical policy, batch and optimiser;
  evaluate acts with every level sampled, or with every level's mode.

  training: a `task_training.TaskTrainingConfig` (its normalisation off).
  skill_params, skill_obs_stats: a pretrained latent policy's weights (and
    its observation statistics) the skills start from (Fig. 2.12); None:
    random skills.

  Raises:
    ValueError: the pretrained weights' shapes are not the skills'.
  """
  agent_obs_size = agent_obs_size or env.agent_obs_size
  obs_size = env.observation_size
  init = pretrained_init(
      lambda key: init_params(nets, obs_size, agent_obs_size,
                              config.num_skills, key,
                              config.skill_time_feature),
      skill_params, skill_obs_stats)

  def batch(params, traj, final_obs, bootstrap):
    return make_batch(nets, config, agent_obs_size, params, traj, final_obs,
                      bootstrap, training.gamma, training.gae_lambda)

  optimizer = make_hippo(nets, config)
  if config.mlsh_period:
    optimizer = mlsh_schedule(
        optimizer, lambda key: init_params(nets, obs_size, agent_obs_size,
                                           config.num_skills, key,
                                           config.skill_time_feature).manager,
        config.mlsh_period, config.mlsh_warmup)
  return task_training.make_task_trainer(
      env, None, optimizer, training,
      policy=hippo_policy(nets, config, agent_obs_size), transform=mean_period,
      init_params=init, make_batch=batch,
      eval_policies={d: hippo_policy(nets, config, agent_obs_size,
                                     deterministic=d) for d in (False, True)})
