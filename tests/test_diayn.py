"""DIAYN: the pseudo-reward is log q(z | f) - log p(z), the discriminator
learns to tell skills apart, and the trainer runs."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import optax

import envs
from mjx_scales import diayn, networks, ppo


def test_the_pseudo_reward_is_the_log_posterior_over_the_prior():
  net = networks.mlp(3, 4, (8,))
  weights = net.init(jax.random.PRNGKey(0))
  feats = jax.random.normal(jax.random.PRNGKey(1), (5, 3))
  latent = jnp.array([0, 1, 2, 3, 1])
  got = diayn.pseudo_reward(net, weights, feats, latent, 4)
  logits = np.asarray(net.apply(weights, feats), np.float64)
  log_q = logits - np.log(np.exp(logits).sum(-1, keepdims=True))
  want = log_q[np.arange(5), np.asarray(latent)] + math.log(4)
  np.testing.assert_allclose(got, want, atol=1e-5)


def test_the_discriminator_learns_to_tell_separable_skills_apart():
  k = 3
  net = networks.mlp(2, k, (16,))
  tx = optax.adam(1e-2)
  latent = jnp.repeat(jnp.arange(k), 40)
  centres = jnp.array([[2.0, 0.0], [-2.0, 0.0], [0.0, 2.0]])
  feats = centres[latent] + 0.3 * jax.random.normal(jax.random.PRNGKey(2),
                                                    (3 * 40, 2))
  valid = jnp.ones(latent.shape)
  weights = net.init(jax.random.PRNGKey(0))
  opt = tx.init(weights)
  step = jax.jit(lambda w, o: diayn.discriminator_step(net, tx, w, o, feats,
                                                       latent, valid))
  _, _, first = step(weights, opt)
  for _ in range(60):
    weights, opt, metrics = step(weights, opt)
  assert float(metrics['discriminator_loss']) < 0.5 * float(
      first['discriminator_loss'])
  assert float(metrics['discriminator_accuracy']) > 0.95
  # An invalid row counts nowhere: labelling it wrong changes nothing.
  masked = valid.at[0].set(0.0)
  wrong = latent.at[0].set(1)
  a = diayn.discriminator_step(net, tx, weights, opt, feats, latent, masked)
  b = diayn.discriminator_step(net, tx, weights, opt, feats, wrong, masked)
  np.testing.assert_allclose(a[2]['discriminator_loss'],
                             b[2]['discriminator_loss'])


def test_the_diayn_trainer_runs_on_the_swimmer():
  env = envs.make('swimmer', sim_dt=0.01)
  k = 3
  nets = networks.ActorCritic(
      networks.gaussian_policy(env.observation_size + k, env.action_size,
                               (8,)),
      networks.value_net(env.observation_size + k, (8,)))
  config = diayn.DIAYNConfig(num_skills=k, num_envs=4, horizon=20,
                             discriminator_updates=3)
  trainer = diayn.make_diayn_trainer(env, nets, ppo.make_ppo(
      nets, ppo.PPOConfig(num_minibatches=2)), config)
  state = jax.jit(trainer.init)(jax.random.PRNGKey(0))
  new, metrics = jax.jit(trainer.step)(state)
  for name in ('mutual_information_bound', 'discriminator_loss',
               'discriminator_accuracy', 'approx_kl', 'return'):
    assert np.isfinite(float(metrics[name])), name
  # A fresh discriminator is near chance: the bound sits near 0.
  assert abs(float(metrics['mutual_information_bound'])) < 0.5
  moved = lambda a, b: any(jax.tree.leaves(jax.tree.map(
      lambda x, y: bool(jnp.any(x != y)), a, b)))
  assert moved(state.discriminator, new.discriminator)
  assert moved(state.params.policy, new.params.policy)
  assert trainer.task_metric == 'mutual_information_bound'
  assert int(new.iteration) == 1 and float(new.env_steps) == 80.0
