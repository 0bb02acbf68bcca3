"""Option-Critic (PPOC) in HiPPO's engine: options run until beta fires, the
termination loss moves beta the way the option's advantage says, and the
trainer runs."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

import envs
from mjx_scales import hippo, option_critic, rollout, task_training

B, H = 4, 30


@functools.cache
def _setup():
  env = envs.make('swimmer', sim_dt=0.01)
  levels = hippo.HiPPOConfig(num_skills=3, epochs=2)
  config = option_critic.OptionCriticConfig(termination_hidden=(8,))
  nets = option_critic.make_nets(env.observation_size, env.agent_obs_size,
                                 env.action_size, levels, config,
                                 skill_hidden=(16,), manager_hidden=(8,),
                                 value_hidden=(16,))
  params = option_critic.init_params(nets, env.observation_size,
                                     env.agent_obs_size, 3,
                                     jax.random.PRNGKey(0))
  return env, (levels, config), nets, params


def _with_termination_logit(params, logit):
  """beta = sigmoid(logit) in every state, for every option."""
  weights = jax.tree.map(jnp.zeros_like, params.termination)
  layers = sorted(weights['params'])
  last = layers[-1]
  weights['params'][last]['bias'] = jnp.full_like(
      weights['params'][last]['bias'], logit)
  return params.replace(termination=weights)


def _rollout(params):
  env, (levels, _), nets, _ = _setup()
  tasks = jax.vmap(env.sample_task)(jax.random.split(jax.random.PRNGKey(1), B))
  run = jax.jit(lambda p, t, k: rollout.run_episodes(
      env, option_critic.option_critic_policy(nets, levels,
                                              env.agent_obs_size),
      p, t, k, H))
  return jax.device_get(run(params, tasks, jax.random.PRNGKey(2)))


def test_an_option_runs_until_its_termination_fires():
  _, _, _, params = _setup()
  # beta ~ 0: the first step chooses, and that option runs to the end.
  traj, _, _ = _rollout(_with_termination_logit(params, -30.0))
  decision = np.asarray(traj.extras['decision'])
  latent = np.asarray(traj.extras['latent'])
  assert (decision[0] == 1).all() and (decision[1:] == 0).all()
  assert (latent == latent[:1]).all()
  np.testing.assert_array_equal(traj.extras['running'][0], 0.0)
  np.testing.assert_array_equal(traj.extras['previous'][1:], latent[:-1])
  # beta ~ 1: the policy over options chooses at every step, and with 3
  # options it changes its choice somewhere.
  traj, _, _ = _rollout(_with_termination_logit(params, 30.0))
  assert (np.asarray(traj.extras['decision']) == 1).all()
  assert (np.diff(np.asarray(traj.extras['latent']), axis=0) != 0).any()


def test_the_termination_loss_ends_options_worse_than_the_state():
  env, (levels, config), nets, params = _setup()
  traj, final, _ = _rollout(_with_termination_logit(params, 0.0))
  batch = option_critic.make_batch(nets, levels, env.agent_obs_size, params,
                                   traj, final.obs, jnp.zeros((B,)), 0.99,
                                   1.0)
  n = batch.valid.shape[0]
  grad_logit = lambda adv: jax.grad(
      lambda w: option_critic.termination_loss(
          nets, config, w, batch.replace(advantage=jnp.full((n,), adv)))[0])(
              _with_termination_logit(params, 0.0).termination)
  bias = lambda g: g['params'][sorted(g['params'])[-1]]['bias']
  # Gradient descent lowers beta where the option beats the state (A > 0)
  # and raises it where it does not (A + margin < 0).
  assert (bias(grad_logit(1.0)) >= 0).all() and bias(grad_logit(1.0)).sum() > 0
  assert (bias(grad_logit(-1.0)) <= 0).all() and bias(
      grad_logit(-1.0)).sum() < 0


def test_the_option_critic_trainer_runs_and_moves_every_part():
  env, (levels, config), nets, _ = _setup()
  training = task_training.TaskTrainingConfig(
      num_envs=B, horizon=H, gamma=0.99, gae_lambda=1.0,
      normalize_observations=False)
  trainer = option_critic.make_option_critic_trainer(env, nets, levels, config,
                                                     training)
  state = jax.jit(trainer.init)(jax.random.PRNGKey(0))
  new, metrics = jax.jit(trainer.step)(state)
  for name in ('termination_loss', 'termination_prob', 'value_loss',
               'skill_approx_kl', 'manager_approx_kl', 'mean_period',
               'return'):
    assert np.isfinite(float(metrics[name])), name
  assert 0.0 < float(metrics['termination_prob']) < 1.0
  for part in ('manager', 'skills'):
    old, moved = getattr(state.params, part), getattr(new.params, part)
    assert any(jax.tree.leaves(jax.tree.map(
        lambda a, b: bool(jnp.any(a != b)), old.policy, moved.policy))), part
  assert any(jax.tree.leaves(jax.tree.map(
      lambda a, b: bool(jnp.any(a != b)), state.params.termination,
      new.params.termination)))
