"""Property and hand-computed tests of the learning core."""

import functools

import jax
import jax.numpy as jp
import numpy as np
import pytest

import envs
import tolerances
from mjx_scales import (agent, distributions, gae, networks, normalizer, ppo,
                        rollout, trpo)


def test_gae_matches_hand_computation():
  # One env, three steps, terminates at t=1; t=2 is after the end.
  rewards = jp.array([[0.0], [1.0], [0.0]])
  values = jp.array([[0.5], [0.2], [9.0]])
  dones = jp.array([[0.0], [1.0], [0.0]])
  valid = jp.array([[1.0], [1.0], [0.0]])
  gamma, lam = 0.9, 0.8
  adv, target = gae.compute_gae(rewards, values, dones, valid,
                                jp.array([7.0]), gamma, lam)
  delta1 = 1.0 - 0.2  # terminal: no bootstrap
  delta0 = 0.0 + gamma * 0.2 - 0.5
  np.testing.assert_allclose(adv[:, 0], [delta0 + gamma * lam * delta1,
                                         delta1, 0.0], rtol=1e-6)
  np.testing.assert_allclose(target[:, 0], adv[:, 0] + values[:, 0] *
                             valid[:, 0], rtol=1e-6)


def test_gae_bootstraps_at_horizon():
  rewards = jp.zeros((2, 1))
  values = jp.array([[1.0], [2.0]])
  adv, _ = gae.compute_gae(rewards, values, jp.zeros((2, 1)),
                           jp.ones((2, 1)), jp.array([3.0]), 1.0, 1.0)
  np.testing.assert_allclose(adv[:, 0], [2.0, 1.0], rtol=1e-6)


def test_gaussian_kl_and_log_prob():
  key = jax.random.PRNGKey(0)
  old = {'mean': jp.array([0.3, -1.0]), 'log_std': jp.array([0.1, -0.4])}
  new = {'mean': jp.array([0.0, -0.5]), 'log_std': jp.array([-0.2, 0.0])}
  d = distributions.DiagGaussian()
  x = jax.vmap(lambda k: d.sample(old, k))(jax.random.split(key, 200_000))
  mc_kl = jp.mean(d.log_prob(old, x) - d.log_prob(new, x))
  np.testing.assert_allclose(d.kl(old, new), mc_kl, rtol=0.02)
  assert float(d.kl(old, old)) == pytest.approx(0.0, abs=1e-7)
  np.testing.assert_allclose(-jp.mean(d.log_prob(old, x)), d.entropy(old),
                             rtol=0.01)


def test_categorical_kl_zero_on_self_and_positive():
  d = distributions.Categorical()
  p = {'logits': jp.array([0.1, 2.0, -1.0])}
  q = {'logits': jp.array([1.0, 0.0, 0.0])}
  assert float(d.kl(p, p)) == pytest.approx(0.0, abs=1e-7)
  assert float(d.kl(p, q)) > 0


def test_normalizer_matches_numpy_on_masked_batches():
  rng = np.random.default_rng(0)
  stats = normalizer.init(3)
  seen = []
  for _ in range(4):
    x = rng.normal(2.0, 3.0, size=(50, 3)).astype(np.float32)
    mask = rng.random(50) < 0.7
    stats = normalizer.update(stats, jp.asarray(x), jp.asarray(mask))
    seen.append(x[mask])
  seen = np.concatenate(seen)
  np.testing.assert_allclose(stats.mean, seen.mean(0), rtol=1e-4)
  np.testing.assert_allclose(stats.std, seen.std(0), rtol=1e-4)
  assert float(stats.count) == len(seen)


def test_identity_normalizer_passes_observations_through():
  x = jp.array([[-3.0, 0.5, 9.0], [2.0, -0.25, 4.0]])
  stats = normalizer.identity(3)
  np.testing.assert_allclose(normalizer.normalize(stats, x), x)


def test_conjugate_gradient_solves_spd_system():
  rng = np.random.default_rng(1)
  a = rng.normal(size=(6, 6))
  a = a @ a.T + 6 * np.eye(6)
  b = rng.normal(size=6)
  x = trpo.conjugate_gradient(lambda v: jp.asarray(a) @ v, jp.asarray(b), 12)
  np.testing.assert_allclose(a @ np.asarray(x), b, atol=1e-4)


def _toy_batch(nets, params, key, n=512):
  obs = jax.random.normal(key, (n, 3))
  dist = agent.dist_params(nets, params, obs)
  action = nets.dist.sample(dist, key)
  # Reward actions whose first coordinate is large: a known-good direction.
  adv = action[:, 0]
  return agent.Batch(obs, action, nets.dist.log_prob(dist, action), adv, adv,
                     jp.ones(n))


def _toy_nets():
  return networks.ActorCritic(networks.gaussian_policy(3, 2, (16,)),
                              networks.value_net(3, (16,)))


def test_trpo_step_respects_trust_region_and_improves():
  nets = _toy_nets()
  params = agent.init_params(nets, 3, jax.random.PRNGKey(0))
  batch = _toy_batch(nets, params, jax.random.PRNGKey(1))
  config = trpo.TRPOConfig(max_kl=0.01)
  opt = trpo.make_trpo(nets, config)
  new_params, _, metrics = jax.jit(opt.update)(params, opt.init(params), batch,
                                               jax.random.PRNGKey(2))
  assert float(metrics['line_search_accepted']) == 1.0
  assert 0.0 < float(metrics['kl']) <= config.max_kl * 1.0001
  assert float(metrics['surrogate_gain']) > 0.0
  old_mean = agent.dist_params(nets, params, batch.obs)['mean'][:, 0].mean()
  new_mean = agent.dist_params(nets, new_params, batch.obs)['mean'][:, 0].mean()
  assert new_mean > old_mean


def _saturated(nets, params, mean0=3.0):
  """params whose mean action's first coordinate sits near mean0."""
  policy = jax.tree_util.tree_map_with_path(
      lambda path, x: x.at[0].add(mean0) if 'Dense_1' in str(path)
      and 'bias' in str(path) else x, params.policy)
  return params.replace(policy=policy)


@pytest.mark.parametrize('algo', ['trpo', 'ppo'])
def test_mean_bound_penalty_pulls_a_saturated_mean_back(algo):
  # The advantage rewards an ever larger a_0, but an env clips a_0 at 1:
  # without the penalty the mean walks further out, with it it comes back.
  nets = _toy_nets()
  params = _saturated(nets, agent.init_params(nets, 3, jax.random.PRNGKey(0)))
  batch = _toy_batch(nets, params, jax.random.PRNGKey(1))
  excess = {}
  for coef in (0.0, 1.0):
    opt = (trpo.make_trpo(nets, trpo.TRPOConfig(mean_bound_coef=coef))
           if algo == 'trpo' else ppo.make_ppo(nets, ppo.PPOConfig(
               learning_rate=1e-2, epochs=4, mean_bound_coef=coef)))
    new, _, metrics = jax.jit(opt.update)(params, opt.init(params), batch,
                                          jax.random.PRNGKey(2))
    dist = agent.dist_params(nets, new, batch.obs)
    excess[coef] = float(agent.mean_excess(dist, batch.valid))
    assert np.isfinite(float(metrics['mean_excess']))
  before = float(agent.mean_excess(agent.dist_params(nets, params, batch.obs),
                                   batch.valid))
  assert before > 2.0  # (3 - 1)^2, give or take the init
  assert excess[0.0] > before > excess[1.0]


def _unrewarded_trajectory(nets, params, key, steps=20, envs_=16):
  """Time-major samples of the toy policy in which no step earned reward."""
  obs = jax.random.normal(key, (steps, envs_, 3))
  dist = agent.dist_params(nets, params, obs)
  action = nets.dist.sample(dist, key)
  zeros = jp.zeros((steps, envs_))
  return rollout.Trajectory(
      obs=obs, action=action, reward=zeros, done=zeros, valid=jp.ones_like(zeros),
      extras={'log_prob': nets.dist.log_prob(dist, action)}, metrics={},
      episode=jp.zeros((steps, envs_), jp.int32), hit=zeros)


def test_a_batch_without_reward_does_not_move_the_policy():
  # Sparse reward, never earned: the true advantage is 0. The critic's noise
  # must not be normalised into a full trust-region step on nothing.
  nets = _toy_nets()
  params = agent.init_params(nets, 3, jax.random.PRNGKey(0))
  traj = _unrewarded_trajectory(nets, params, jax.random.PRNGKey(1))
  final_obs = traj.obs[-1]
  assert float(jp.std(agent.values(nets, params, traj.obs))) > 1e-3
  batch = agent.make_batch(nets, params, traj, final_obs, jp.ones(16),
                           0.99, 0.95, True)
  np.testing.assert_array_equal(batch.advantage, 0.0)
  for opt in (trpo.make_trpo(nets, trpo.TRPOConfig()),
              ppo.make_ppo(nets, ppo.PPOConfig(entropy_coef=0.0))):
    new, _, _ = jax.jit(opt.update)(params, opt.init(params), batch,
                                    jax.random.PRNGKey(2))
    jax.tree.map(np.testing.assert_array_equal, new.policy, params.policy)
  # One rewarded step is signal again.
  rewarded = traj.replace(reward=traj.reward.at[5, 3].set(1.0))
  batch = agent.make_batch(nets, params, rewarded, final_obs, jp.ones(16),
                           0.99, 0.95, True)
  assert float(jp.abs(batch.advantage).max()) > 0.1


def test_ppo_update_moves_policy_toward_advantage():
  nets = _toy_nets()
  params = agent.init_params(nets, 3, jax.random.PRNGKey(0))
  batch = _toy_batch(nets, params, jax.random.PRNGKey(1))
  opt = ppo.make_ppo(nets, ppo.PPOConfig(learning_rate=1e-2, epochs=4))
  new_params, _, metrics = jax.jit(opt.update)(params, opt.init(params), batch,
                                               jax.random.PRNGKey(2))
  old_mean = agent.dist_params(nets, params, batch.obs)['mean'][:, 0].mean()
  new_mean = agent.dist_params(nets, new_params, batch.obs)['mean'][:, 0].mean()
  assert new_mean > old_mean + 0.05
  assert np.isfinite(float(metrics['value_loss']))


def test_ppo_loss_at_old_policy_is_minus_mean_advantage():
  nets = _toy_nets()
  params = agent.init_params(nets, 3, jax.random.PRNGKey(0))
  batch = _toy_batch(nets, params, jax.random.PRNGKey(1))
  loss, metrics = ppo.surrogate_loss(nets, params.policy, params.obs_stats,
                                     batch, 0.2, 0.0)
  # The ratio exp(log pi - log pi_old) is 1 up to the rounding of the log
  # probability, recomputed along the loss's path (scale: |log pi|, chain:
  # the (16,) MLP); the mean of n ratio * advantage terms rounds at
  # mean |advantage| over n additions.
  n = batch.advantage.shape[0]
  log_p_scale = float(jp.max(jp.abs(batch.log_prob)))
  ratio_err = tolerances.atol(log_p_scale, tolerances.mlp_ops(3, (16,)))
  adv_scale = float(jp.mean(jp.abs(batch.advantage)))
  np.testing.assert_allclose(
      loss, -jp.mean(batch.advantage),
      atol=adv_scale * ratio_err + tolerances.atol(adv_scale, n))
  assert float(metrics['clip_fraction']) == 0.0


@pytest.fixture(scope='module')
def point_env():
  return envs.make('point_2d')


def test_a_program_traces_the_env_once_for_all_its_call_sites(point_env):
  # Tracing MJX takes seconds; an outer iteration resets and steps its env
  # in several places (training, evaluation, Brownian expansion).
  traced = {'reset': 0, 'step': 0}

  class Counting(type(point_env)):
    def _reset(self, rng, task):
      traced['reset'] += 1
      return super()._reset(rng, task)

    def _step(self, state, action):
      traced['step'] += 1
      return super()._step(state, action)

  env = Counting(physics='mjx')  # the trace that costs seconds is MJX's

  def program(keys):
    states = jax.vmap(env.reset)(keys)
    for _ in range(3):  # three call sites, as unrolled code has
      states = jax.vmap(env.step)(states, jp.ones((keys.shape[0], 2)))
    again = jax.vmap(env.reset)(keys)
    return states.data.qpos - again.data.qpos

  keys = jax.random.split(jax.random.PRNGKey(0), 3)
  moved = jax.jit(program)(keys)
  assert traced == {'reset': 1, 'step': 1}
  assert float(jp.abs(moved).min()) > 0  # the steps did move the mass
  # One traced step serves another batch size: vmap batches its jaxpr.
  jax.vmap(env.step)(jax.vmap(env.reset)(keys[:2]), jp.zeros((2, 2)))
  assert traced == {'reset': 1, 'step': 1}


# A policy that never moves.
_STILL = rollout.stateless(lambda p, obs, k: (jp.zeros((obs.shape[0], 2)), {}))


def test_rollout_masks_after_termination(point_env):
  env = point_env
  # Start the first env on its goal: it succeeds at step 0 and is masked.
  goals = jp.array([[0.0, 0.0], [4.0, 0.5]])
  tasks = env.make_tasks(jax.random.PRNGKey(0), goals)
  traj, _, alive = jax.jit(lambda t: rollout.run_episodes(
      env, _STILL, None, t, jax.random.PRNGKey(1), 10))(tasks)
  np.testing.assert_array_equal(traj.valid[:, 0], [1] + [0] * 9)
  np.testing.assert_array_equal(traj.reward[:, 0], [1] + [0] * 9)
  np.testing.assert_array_equal(traj.valid[:, 1], [1] * 10)
  np.testing.assert_array_equal(alive, [0.0, 1.0])
  np.testing.assert_array_equal(rollout.episode_success(traj), [1.0, 0.0])


@functools.cache
def _still_queues_program(env):
  # One compiled program for both queue tests (a compile is ~15 s on CI).
  return jax.jit(lambda tasks: rollout.run_task_queues(
      env, _STILL, None, tasks, jax.random.PRNGKey(1), 6))


def _run_still_queues(env, goals):
  """A policy that never moves, on 6 `goals` queued as [2 envs, 3 each],
  for 6 steps."""
  tasks = env.make_tasks(jax.random.PRNGKey(0), jp.array(goals))
  tasks = jax.tree.map(lambda x: x.reshape((2, 3) + x.shape[1:]), tasks)
  return _still_queues_program(env)(tasks)


def test_task_queue_starts_the_next_episode_when_one_ends(point_env):
  # Env 0 queues three goals at its start, each reached at its first step;
  # env 1 queues an unreachable goal, then one at the start.
  traj, _, alive = _run_still_queues(
      point_env, [[0.0, 0.0]] * 3 + [[4.0, 0.5], [0.0, 0.0], [0.0, 0.0]])
  np.testing.assert_array_equal(traj.episode[:, 0], [0, 1, 2, 2, 2, 2])
  np.testing.assert_array_equal(traj.valid[:, 0], [1, 1, 1, 0, 0, 0])
  np.testing.assert_array_equal(traj.reward[:, 0], [1, 1, 1, 0, 0, 0])
  np.testing.assert_array_equal(traj.episode[:, 1], [0] * 6)
  np.testing.assert_array_equal(alive, [0.0, 1.0])
  ends = rollout.episode_ends(traj, alive)
  # Env 1's only episode ran the whole horizon: a finished failure.
  np.testing.assert_array_equal(ends[:, 0], [1, 1, 1, 0, 0, 0])
  np.testing.assert_array_equal(ends[:, 1], [0, 0, 0, 0, 0, 1])
  np.testing.assert_array_equal((traj.hit * ends).sum(0), [3, 0])
  np.testing.assert_array_equal(rollout.cut_episode(traj, alive), 0)


def test_task_queue_leaves_out_the_episode_the_horizon_cut(point_env):
  # Env 0 reaches its first goal at once, then chases an unreachable one
  # until the horizon cuts it: that episode has no outcome.
  traj, _, alive = _run_still_queues(
      point_env, [[0.0, 0.0], [4.0, 0.5], [0.0, 0.0]] + [[4.0, 0.5]] * 3)
  ends = rollout.episode_ends(traj, alive)
  np.testing.assert_array_equal(ends[:, 0], [1, 0, 0, 0, 0, 0])
  np.testing.assert_array_equal(rollout.cut_episode(traj, alive)[:, 0],
                                [0, 1, 1, 1, 1, 1])
  # Env 1 chased one unreachable goal the whole horizon: finished, not cut.
  np.testing.assert_array_equal(ends[:, 1], [0, 0, 0, 0, 0, 1])
  np.testing.assert_array_equal(rollout.cut_episode(traj, alive)[:, 1], 0)


def test_rollout_threads_a_hierarchical_carry(point_env):
  """A manager that re-picks a latent every p steps, p random per env."""
  env = point_env

  def init_carry(key, batch):
    return {'latent': jp.zeros(batch, jp.int32),
            'left': jp.zeros(batch, jp.int32)}

  def step(params, carry, obs, key):
    period_key, latent_key = jax.random.split(key)
    new_skill = carry['left'] <= 0
    period = jax.random.randint(period_key, carry['left'].shape, 2, 5)
    latent = jax.random.randint(latent_key, carry['left'].shape, 0, 4)
    carry = {'latent': jp.where(new_skill, latent, carry['latent']),
             'left': jp.where(new_skill, period, carry['left']) - 1}
    action = jp.stack([carry['latent'] - 1.5, jp.zeros_like(obs[:, 0])], -1)
    return action / 2.0, carry, {'latent': carry['latent'],
                                 'new_skill': new_skill}

  tasks = env.make_tasks(jax.random.PRNGKey(0), jp.full((3, 2), 4.5))
  traj, _, _ = jax.jit(lambda k: rollout.run_episodes(
      env, rollout.Policy(init_carry, step), None, tasks, k, 20))(
          jax.random.PRNGKey(2))
  new_skill = np.asarray(traj.extras['new_skill'])
  latent = np.asarray(traj.extras['latent'])
  assert new_skill[0].all()
  # The latent only changes where the manager re-chose it.
  changed = latent[1:] != latent[:-1]
  assert not (changed & ~new_skill[1:]).any()
  gaps = np.diff(np.flatnonzero(new_skill[:, 0]))
  assert gaps.min() >= 2 and gaps.max() <= 4
