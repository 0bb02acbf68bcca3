"""The policy optimisers' defining computations against independent ones.

PPO's clipped objective, TRPO's natural-gradient step and trust region,
GAE and SAC's entropy terms, each on a tiny hand-made batch with a numpy
(float64) reference. No env is stepped.
"""

from __future__ import annotations

import jax
import jax.numpy as jp
import numpy as np
from jax.flatten_util import ravel_pytree

import tolerances
from mjx_scales import agent, gae, networks, normalizer, ppo, replay, sac
from mjx_scales import trpo


def _policy(obs_size, action_size, hidden, seed=0):
  nets = networks.ActorCritic(
      networks.gaussian_policy(obs_size, action_size, hidden),
      networks.value_net(obs_size, (4,)))
  params = agent.init_params(nets, obs_size, jax.random.PRNGKey(seed))
  return nets, params.replace(obs_stats=normalizer.identity(obs_size))


# ---------------------------------------------------------------- PPO


def _ratio_batch():
  """A tiny policy and a batch of 8 samples whose probability ratios (new
  over acting policy) are 0.5, 0.9, 1.1, 1.5 with advantage 1, then the
  same with advantage -1: (nets, params, batch, ratio, adv, log_p)."""
  nets, params = _policy(3, 1, (4,))
  obs = jax.random.normal(jax.random.PRNGKey(1), (8, 3))
  dist = agent.dist_params(nets, params, obs)
  action = nets.dist.sample(dist, jax.random.PRNGKey(2))
  log_p = nets.dist.log_prob(dist, action)
  # The new policy is params; the batch's acting policy had probability
  # p / ratio, so the ratios are the ones chosen here.
  ratio = np.array([0.5, 0.9, 1.1, 1.5] * 2)
  adv = np.array([1.0] * 4 + [-1.0] * 4)
  batch = agent.Batch(obs, action, log_p - jp.log(jp.asarray(ratio)),
                      jp.asarray(adv), jp.zeros(8), jp.ones(8))
  return nets, params, batch, ratio, adv, log_p


def test_ppo_objective_clips_both_signs_of_the_advantage():
  nets, params, batch, ratio, adv, log_p = _ratio_batch()
  eps = 0.2
  loss, metrics = ppo.surrogate_loss(nets, params.policy, params.obs_stats,
                                     batch, eps, 0.0)
  # L^CLIP = E[min(r A, clip(r, 1 - eps, 1 + eps) A)]: at r = 0.5, 1.5 it
  # is 0.5, 1.2 for A = 1 (the clip binds at 1.5) and -0.8, -1.5 for
  # A = -1 (it binds at 0.5).
  clipped = np.clip(ratio, 1 - eps, 1 + eps)
  terms = np.minimum(ratio * adv, clipped * adv)
  np.testing.assert_allclose(terms[[0, 3, 4, 7]], [0.5, 1.2, -0.8, -1.5])
  want = -np.mean(terms)
  # exp(log p - log p_old) rounds at |log p| + |log ratio| through a few ops.
  scale = float(jp.max(jp.abs(log_p))) + float(np.max(np.abs(np.log(ratio))))
  np.testing.assert_allclose(loss, want, atol=tolerances.atol(scale, 8))
  assert float(metrics['clip_fraction']) == 0.5  # 0.5 and 1.5, both signs

  # Where the clip binds, the sample's gradient is zero; elsewhere not.
  @jax.jit
  def grad_norm(valid):
    grads = jax.grad(lambda p: ppo.surrogate_loss(
        nets, p, params.obs_stats, batch.replace(valid=valid), eps, 0.0)[0])(
            params.policy)
    flat = ravel_pytree(grads)[0]
    return jp.sqrt(flat @ flat)

  rows = lambda *i: jp.zeros(8).at[jp.asarray(i)].set(1.0)
  assert float(grad_norm(rows(3, 4))) == 0.0  # r = 1.5, A > 0; r = 0.5, A < 0
  assert float(grad_norm(rows(0))) > 1e-3 and float(grad_norm(rows(7))) > 1e-3


def test_ppo_without_the_clip_is_the_importance_weighted_policy_gradient():
  nets, params, batch, ratio, adv, log_p = _ratio_batch()
  loss, metrics = ppo.surrogate_loss(nets, params.policy, params.obs_stats,
                                     batch, None, 0.0)
  scale = float(jp.max(jp.abs(log_p))) + float(np.max(np.abs(np.log(ratio))))
  np.testing.assert_allclose(loss, -np.mean(ratio * adv),
                             atol=tolerances.atol(scale, 8))
  assert float(metrics['clip_fraction']) == 0.0
  # The samples the clip silences (r = 1.5, A > 0) still carry a gradient.
  grads = jax.grad(lambda p: ppo.surrogate_loss(
      nets, p, params.obs_stats, batch.replace(valid=jp.zeros(8).at[3].set(
          1.0)), None, 0.0)[0])(params.policy)
  flat = ravel_pytree(grads)[0]
  assert float(jp.sqrt(flat @ flat)) > 1e-3


# ---------------------------------------------------------------- TRPO


def _gaussian_kl(mean0, log_std0, mean1, log_std1):
  """KL(N0 || N1) per sample, summed over action dims, in float64."""
  var0, var1 = np.exp(2 * log_std0), np.exp(2 * log_std1)
  return np.sum(log_std1 - log_std0 + (var0 + (mean0 - mean1) ** 2)
                / (2 * var1) - 0.5, -1)


def test_trpo_steps_along_the_natural_gradient_inside_the_trust_region():
  # A linear Gaussian policy on inputs of unequal scale: the Fisher matrix
  # is far from isotropic, so F^-1 g and g point different ways.
  n, max_kl = 256, 0.05
  nets, params = _policy(2, 1, ())
  obs = jax.random.normal(jax.random.PRNGKey(1), (n, 2)) * jp.array([1.0, 4.0])
  dist = agent.dist_params(nets, params, obs)
  action = nets.dist.sample(dist, jax.random.PRNGKey(2))
  mean = np.asarray(dist['mean'], np.float64)
  log_std = np.asarray(dist['log_std'], np.float64)
  z = (np.asarray(action, np.float64) - mean) / np.exp(log_std)
  # Actions near the mean, and above it where obs_0 > 0, are good: the step
  # shrinks the std (where KL's quadratic model underestimates it) and
  # moves the mean.
  adv = 1.0 - z[:, 0] ** 2 + z[:, 0] * np.sign(np.asarray(obs[:, 0]))
  adv = (adv - adv.mean()) / adv.std()
  batch = agent.Batch(obs, action, nets.dist.log_prob(dist, action),
                      jp.asarray(adv, jp.float32), jp.zeros(n), jp.ones(n))
  config = trpo.TRPOConfig(max_kl=max_kl, value_epochs=1,
                           value_minibatches=1)
  opt = trpo.make_trpo(nets, config)
  new_params, _, _ = jax.jit(opt.update)(params, opt.init(params), batch,
                                         jax.random.PRNGKey(3))

  # The reference: Fisher and gradient in closed form from the policy's
  # Jacobian, in float64.
  flat_old, unravel = ravel_pytree(params.policy)
  flat_new = np.asarray(ravel_pytree(new_params.policy)[0], np.float64)
  def outputs(flat):
    d = nets.policy.apply(unravel(flat), obs)
    return jp.concatenate([d['mean'], d['log_std']], -1)  # [n, 2]
  jac = np.asarray(jax.jacobian(outputs)(flat_old), np.float64)  # [n, 2, P]
  j_mean, j_log_std = jac[:, 0], jac[:, 1]
  inv_var = np.exp(-2 * log_std[:, 0])
  fisher = (np.einsum('n,np,nq->pq', inv_var, j_mean, j_mean)
            + 2 * np.einsum('np,nq->pq', j_log_std, j_log_std)) / n
  fisher += config.cg_damping * np.eye(fisher.shape[0])
  score = (j_mean * (z[:, :1] * np.exp(-log_std)) + j_log_std
           * (z[:, :1] ** 2 - 1))
  grad = score.T @ adv / n
  natural = np.linalg.solve(fisher, grad)
  cos = lambda u, v: u @ v / np.linalg.norm(u) / np.linalg.norm(v)
  # The problem tells the two apart, and the full step leaves the region.
  assert cos(grad, natural) < 0.95
  full = np.sqrt(2 * max_kl / (natural @ fisher @ natural)) * natural
  flat_old = np.asarray(flat_old, np.float64)
  def kl_to(flat):
    d = nets.policy.apply(unravel(jp.asarray(flat, jp.float32)), obs)
    return np.mean(_gaussian_kl(mean, log_std,
                                np.asarray(d['mean'], np.float64),
                                np.asarray(d['log_std'], np.float64)))
  assert kl_to(flat_old + full) > max_kl * 1.05

  step = flat_new - flat_old
  assert cos(step, natural) > 0.999
  kl = kl_to(flat_new)
  assert 0.0 < kl <= max_kl
  # The accepted step is a backtracked fraction of the full one.
  fraction = np.linalg.norm(step) / np.linalg.norm(full)
  k = np.log(fraction) / np.log(config.backtrack_ratio)
  assert 0.5 < k < config.backtrack_steps and abs(k - round(k)) < 1e-2
  # And it raises the surrogate E[ratio A].
  d_new = nets.policy.apply(unravel(jp.asarray(flat_new, jp.float32)), obs)
  log_ratio = (np.asarray(nets.dist.log_prob(d_new, action), np.float64)
               - np.asarray(batch.log_prob, np.float64))
  assert np.mean(np.exp(log_ratio) * adv) > 1e-3


# ---------------------------------------------------------------- GAE


def test_gae_is_the_discounted_sum_of_td_errors_within_each_episode():
  rng = np.random.default_rng(0)
  t_len, b = 5, 3
  rewards = rng.normal(size=(t_len, b))
  values = rng.normal(size=(t_len, b))
  bootstrap = rng.normal(size=b)
  dones = np.zeros((t_len, b))
  valid = np.ones((t_len, b))
  dones[2, 0] = 1.0  # env 0 terminates at t = 2 ...
  valid[3:, 0] = 0.0  # ... and is masked after
  dones[4, 1] = 1.0  # env 1 terminates at the last step; env 2 runs on
  gamma, lam = 0.9, 0.7
  adv, target = gae.compute_gae(*(jp.asarray(x, jp.float32) for x in (
      rewards, values, dones, valid, bootstrap)), gamma, lam)
  want = np.zeros((t_len, b))
  for j in range(b):
    for t in range(t_len):
      if not valid[t, j]:
        continue
      # A_t = sum_l (gamma lam)^l delta_(t+l) until the episode ends.
      for l in range(t_len - t):
        s = t + l
        nxt = 0.0 if dones[s, j] else (
            values[s + 1, j] if s + 1 < t_len else bootstrap[j])
        want[t, j] += (gamma * lam) ** l * (
            rewards[s, j] + gamma * nxt - values[s, j])
        if dones[s, j]:
          break
  # T terms of magnitude |r| + |V| each, summed.
  scale = np.abs(rewards).max() + 2 * np.abs(values).max() + abs(bootstrap).max()
  tol = tolerances.atol(scale, 3 * t_len)
  np.testing.assert_allclose(adv, want, atol=tol)
  np.testing.assert_allclose(target, (want + values) * valid, atol=tol)


# ---------------------------------------------------------------- SAC


def _sac(obs_size=3, action_size=2):
  nets = sac.SACNets(sac.tanh_gaussian_policy(obs_size, action_size, (8,)),
                     networks.q_network(obs_size, action_size, (8,)))
  params = sac.init_params(nets, obs_size, jax.random.PRNGKey(0))
  return nets, params.replace(obs_stats=normalizer.identity(obs_size))


def _transitions(num=16, obs_size=3, action_size=2):
  keys = jax.random.split(jax.random.PRNGKey(5), 3)
  return replay.Transitions(
      obs=jax.random.normal(keys[0], (num, obs_size)),
      action=jax.random.uniform(keys[1], (num, action_size), minval=-1,
                                maxval=1),
      reward=jp.zeros(num),
      next_obs=jax.random.normal(keys[2], (num, obs_size)),
      terminal=(jp.arange(num) % 4 == 0).astype(jp.float32))


def test_sac_targets_subtract_the_temperature_times_log_pi():
  nets, params = _sac()
  batch, key = _transitions(), jax.random.PRNGKey(7)
  config = sac.SACConfig(gamma=0.9)
  at = lambda temp: np.asarray(sac.critic_targets(
      nets, params.replace(log_temperature=jp.log(jp.float32(temp))), batch,
      key, config), np.float64)
  # The sampled next action (critic_targets draws it with the same key),
  # and its log-density by the change of variables, in float64.
  next_action = np.asarray(sac.act(nets, params, batch.next_obs, key),
                           np.float64)
  dist = nets.actor.apply(params.actor, batch.next_obs)
  mean = np.asarray(dist['mean'], np.float64)
  log_std = np.asarray(dist['log_std'], np.float64)
  pre = np.arctanh(next_action)
  log_pi = np.sum(-0.5 * ((pre - mean) / np.exp(log_std)) ** 2 - log_std
                  - 0.5 * np.log(2 * np.pi) - np.log(1 - next_action ** 2), -1)
  # soft V(s') = min Q(s', a') - alpha log pi(a' | s'): the alpha = 2 and
  # alpha = 0.5 targets differ by -gamma (1 - terminal) 1.5 log pi.
  want = -config.gamma * (1 - np.asarray(batch.terminal)) * 1.5 * log_pi
  # arctanh of a float32 action near +-1 amplifies its rounding by
  # 1 / (1 - a^2).
  scale = (np.abs(log_pi).max() + 1.0) / (1 - np.abs(next_action).max() ** 2)
  np.testing.assert_allclose(at(2.0) - at(0.5), want,
                             atol=tolerances.atol(scale, 16))
  assert np.abs(want).max() > 0.5


def test_sac_actor_loss_rewards_entropy_by_the_temperature():
  nets, params = _sac()
  batch = _transitions(num=64)
  opt = sac.make_sac(nets, sac.SACConfig(learning_rate=1e-2), 2)
  def mean_log_std(temp):
    p = params.replace(log_temperature=jp.log(jp.float32(temp)))
    new, _, _ = jax.jit(opt.update)(p, opt.init(p), batch,
                                    jax.random.PRNGKey(1))
    return float(jp.mean(nets.actor.apply(new.actor, batch.obs)['log_std']))
  before = float(jp.mean(nets.actor.apply(params.actor, batch.obs)['log_std']))
  # A hot actor widens its policy to raise -alpha log pi; a cold one, whose
  # loss is -Q alone, does not get that push.
  assert mean_log_std(100.0) - before > mean_log_std(1e-3) - before + 5e-3
