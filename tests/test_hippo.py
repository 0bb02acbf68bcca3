"""Tests of HiPPO: the random time-commitment rollout, both levels' batches, the update."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
import tolerances
from mjx_scales import agent, hippo, networks, rollout, skills, task_training
from train import configs, presets
from train.presets import hippo as hippo_presets

B, H = 6, 40


@functools.cache
def _setup(p_min=5, p_max=15, skill_baseline=True):
  env = envs.make('swimmer', sim_dt=0.01)
  config = hippo.HiPPOConfig(p_min=p_min, p_max=p_max, epochs=2,
                             skill_baseline=skill_baseline)
  nets = hippo.make_nets(env.observation_size, env.agent_obs_size,
                         env.action_size, config, (16,), (8,), (16,))
  params = hippo.init_params(nets, env.observation_size, env.agent_obs_size,
                             config.num_skills, jax.random.PRNGKey(0))
  return env, config, nets, params


@functools.cache
def _rollout(p_min=5, p_max=15):
  env, config, nets, params = _setup(p_min, p_max)
  tasks = jax.vmap(env.sample_task)(jax.random.split(jax.random.PRNGKey(1),
                                                     B))
  run = jax.jit(lambda p, t, k: rollout.run_episodes(
      env, hippo.hippo_policy(nets, config, env.agent_obs_size), p, t, k, H))
  return jax.device_get(run(params, tasks, jax.random.PRNGKey(2)))


def test_commitments_are_drawn_in_bounds_and_the_skill_is_held():
  traj, _, _ = _rollout()
  decision = np.asarray(traj.extras['decision'])
  latent = np.asarray(traj.extras['latent'])
  time = np.asarray(traj.extras['time'])
  assert (decision[0] == 1).all()  # the manager chooses at the first step
  periods = []
  for b in range(B):
    starts = np.flatnonzero(decision[:, b])
    periods += list(np.diff(starts))
    for s, e in zip(starts, list(starts[1:]) + [H]):
      assert (latent[s:e, b] == latent[s, b]).all()
      # (p - count) / p_max: p / 15 at the decision, then down by 1 / 15.
      left = time[s:e, b] * 15
      np.testing.assert_allclose(np.diff(left), -1.0, atol=1e-5)
      if e < H:
        np.testing.assert_allclose(left[0], e - s, atol=1e-5)
  assert min(periods) >= 5 and max(periods) <= 15
  assert len(set(periods)) > 3  # random, not fixed


def test_a_fixed_commitment_decides_every_p_steps():
  traj, _, _ = _rollout(3, 3)
  decision = np.asarray(traj.extras['decision'])
  want = (np.arange(H) % 3 == 0).astype(float)
  np.testing.assert_array_equal(decision, np.broadcast_to(want[:, None],
                                                          (H, B)))


def test_the_manager_learns_from_decisions_and_the_skills_from_every_step():
  env, config, nets, params = _setup()
  traj, final, alive = _rollout()
  batch = hippo.make_batch(nets, config, env.agent_obs_size, params, traj,
                           final.obs, jnp.zeros((B,)), 0.999, 1.0)
  decision = np.asarray(traj.extras['decision']).reshape(-1)
  np.testing.assert_array_equal(batch.manager.valid, decision)
  np.testing.assert_array_equal(batch.skills.valid, 1.0)
  np.testing.assert_array_equal(batch.step_valid, 1.0)
  assert batch.manager.obs.shape[-1] == env.observation_size + 1
  assert batch.skills.obs.shape[-1] == env.agent_obs_size + 1 + 6
  # Different baselines give different skill and manager advantages...
  assert not np.allclose(batch.manager.advantage, batch.skills.advantage)
  # ...and without the skill baseline the skills use the manager's.
  env, config, nets, params = _setup(skill_baseline=False)
  plain = hippo.make_batch(nets, config, env.agent_obs_size, params, traj,
                           final.obs, jnp.zeros((B,)), 0.999, 1.0)
  np.testing.assert_allclose(plain.skills.advantage, plain.manager.advantage)


def test_one_update_moves_both_levels_within_the_clip():
  env, config, nets, params = _setup()
  traj, final, _ = _rollout()
  batch = hippo.make_batch(nets, config, env.agent_obs_size, params, traj,
                           final.obs, jnp.zeros((B,)), 0.999, 1.0)
  optimizer = hippo.make_hippo(nets, config)
  new, _, metrics = jax.jit(optimizer.update)(
      params, optimizer.init(params), batch, jax.random.PRNGKey(3))
  for old, moved in ((params.manager.policy, new.manager.policy),
                     (params.skills.policy, new.skills.policy),
                     (params.manager.value, new.manager.value),
                     (params.skills.value, new.skills.value)):
    changed = jax.tree.map(lambda a, b: bool(jnp.any(a != b)), old, moved)
    assert any(jax.tree.leaves(changed))
  for key in ('manager_approx_kl', 'skill_approx_kl', 'value_loss'):
    assert np.isfinite(float(metrics[key])), key
  assert abs(float(metrics['skill_approx_kl'])) < 0.1
  # Freshly initialised skills barely differ: Lemma 1's epsilon is near 1.
  assert 0.3 < float(metrics['skill_overlap']) <= 1e4
  # Table 2.2's gradient check is logged beside it.
  assert -1.0 <= float(metrics['gradient_cosine']) <= 1.0
  # The baselines take their own step size: at 0 they stay, the policies
  # still move.
  frozen = hippo.make_hippo(nets, dataclasses.replace(
      config, value_learning_rate=0.0))
  new, _, _ = jax.jit(frozen.update)(params, frozen.init(params), batch,
                                     jax.random.PRNGKey(3))
  same = lambda a, b: all(jax.tree.leaves(jax.tree.map(
      lambda x, y: bool(jnp.all(x == y)), a, b)))
  assert same(params.manager.value, new.manager.value)
  assert same(params.skills.value, new.skills.value)
  assert not same(params.skills.policy, new.skills.policy)


def test_hier_vpg_is_hippo_with_the_ratios_unclipped():
  env, config, nets, params = _setup()
  traj, final, _ = _rollout()
  batch = hippo.make_batch(nets, config, env.agent_obs_size, params, traj,
                           final.obs, jnp.zeros((B,)), 0.999, 1.0)
  # A large step leaves HiPPO's clip range within the epochs, so the two
  # objectives part after the first update.
  fast = dataclasses.replace(config, learning_rate=0.05, epochs=4)
  moved = {}
  for clip in (True, False):
    optimizer = hippo.make_hippo(nets, dataclasses.replace(fast,
                                                           clip_ratio=clip))
    new, _, metrics = jax.jit(optimizer.update)(
        params, optimizer.init(params), batch, jax.random.PRNGKey(3))
    moved[clip] = new
    assert (float(metrics['skill_clip_fraction']) > 0.0) == clip
  diff = jax.tree.map(lambda a, b: float(jnp.max(jnp.abs(a - b))),
                      moved[True].skills.policy, moved[False].skills.policy)
  assert max(jax.tree.leaves(diff)) > 1e-6


def test_mlsh_restarts_the_manager_each_period_and_warms_it_up_alone():
  env, config, nets, params = _setup()
  traj, final, _ = _rollout()
  batch = hippo.make_batch(nets, config, env.agent_obs_size, params, traj,
                           final.obs, jnp.zeros((B,)), 0.999, 1.0)
  init_manager = lambda key: hippo.init_params(
      nets, env.observation_size, env.agent_obs_size, config.num_skills,
      key).manager
  optimizer = hippo.mlsh_schedule(hippo.make_hippo(nets, config),
                                  init_manager, period=3, warmup=1)
  update = jax.jit(optimizer.update)
  same = lambda a, b: all(jax.tree.leaves(jax.tree.map(
      lambda x, y: bool(jnp.all(x == y)), a, b)))
  state, history = optimizer.init(params), [params]
  keys = jax.random.split(jax.random.PRNGKey(5), 4)
  states = []
  for key in keys:
    new, state, metrics = update(history[-1], state, batch, key)
    history.append(new)
    states.append(state)
  manager_moments = lambda s: [
      leaf for path, leaf in jax.tree_util.tree_leaves_with_path(s.inner)
      if {getattr(k, 'key', None) for k in path} & {'manager',
                                                    'manager_value'}]
  assert manager_moments(states[2])
  assert all(bool(jnp.all(m == 0)) for m in manager_moments(states[2]))
  assert any(bool(jnp.any(m != 0)) for m in manager_moments(states[1]))
  # Update 0 (warm-up): only the manager learns.
  assert same(history[1].skills, params.skills)
  assert not same(history[1].manager.policy, params.manager.policy)
  # Update 1 (joint): both learn.
  assert not same(history[2].skills.policy, history[1].skills.policy)
  # Update 2 ends the period: the next rollout sees a fresh manager, drawn
  # from that update's key, and its Adam moments start again.
  assert same(history[3].manager, init_manager(jax.random.split(keys[2])[1]))
  assert not same(history[3].skills.policy, history[2].skills.policy)
  # Update 3 opens the next period with another warm-up.
  assert same(history[4].skills, history[3].skills)
  assert float(metrics['skills_frozen']) == 1.0
  with pytest.raises(ValueError, match='warmup'):
    hippo.mlsh_schedule(hippo.make_hippo(nets, config), init_manager, 3, 3)


def test_skill_overlap_is_small_for_distinct_skills_and_one_for_equal_ones():
  env, config, nets, params = _setup()
  traj, final, _ = _rollout()
  batch = hippo.make_batch(nets, config, env.agent_obs_size, params, traj,
                           final.obs, jnp.zeros((B,)), 0.999, 1.0).skills
  # Zero kernels: the mean ignores z, every skill is the same Gaussian.
  flat = jax.tree.map(jnp.zeros_like, params.skills.policy)
  flat['params']['GaussianPolicyNet_0']['log_std'] = params.skills.policy[
      'params']['GaussianPolicyNet_0']['log_std']
  same = params.replace(skills=params.skills.replace(policy=flat))
  np.testing.assert_allclose(
      hippo.skill_overlap(nets, same, batch, config.num_skills), 1.0,
      rtol=1e-5)
  # Actions far from every other skill's mean: a tiny std makes the others'
  # likelihood vanish.
  sharp = jax.tree.map(lambda x: x, params.skills.policy)
  sharp['params']['GaussianPolicyNet_0']['log_std'] = jnp.full_like(
      sharp['params']['GaussianPolicyNet_0']['log_std'], -6.0)
  sharp_params = params.replace(skills=params.skills.replace(policy=sharp))
  on_mean = batch.replace(action=agent.dist_params(
      nets.skills, sharp_params.skills, batch.obs)['mean'])
  assert float(hippo.skill_overlap(nets, sharp_params, on_mean,
                                   config.num_skills)) < 0.02


def _segments(decision, valid):
  """[(start, end)] of each time-commitment, from the decisions."""
  starts = list(np.flatnonzero(decision)) + [int(valid.sum())]
  return list(zip(starts[:-1], starts[1:]))


def test_lemma1_likelihoods_match_the_rollout_and_a_sum_over_segments():
  env, config, nets, params = _setup()
  traj, final, _ = _rollout()
  batch = hippo.make_batch(nets, config, env.agent_obs_size, params, traj,
                           final.obs, jnp.zeros((B,)), 0.999, 1.0)
  exact, approx = jax.jit(lambda p, b: hippo.trajectory_log_likelihoods(
      nets, p, b, config.num_skills))(params, batch)
  ex, k = traj.extras, config.num_skills
  # Eq. 2.6 is the log-likelihood the rollout recorded as it acted.
  recorded = (np.sum(np.asarray(ex['manager_log_prob'] * ex['decision']), 0)
              + np.sum(np.asarray(ex['log_prob']), 0))
  np.testing.assert_allclose(approx, recorded, rtol=1e-5, atol=1e-3)
  # Eq. 2.5 segment by segment, every skill scored on every step.
  obs = np.asarray(batch.skills.obs).reshape(H, B, -1)[..., :-k]
  m_obs = np.asarray(batch.manager.obs).reshape(H, B, -1)
  for b in range(B):
    want = 0.0
    for s, e in _segments(np.asarray(ex['decision'][:, b]),
                          np.asarray(traj.valid[:, b])):
      terms = []
      for j in range(k):
        m_dist = agent.dist_params(nets.manager, params.manager, m_obs[s, b])
        lp = float(nets.manager.dist.log_prob(m_dist, jnp.asarray(j)))
        x = np.concatenate([obs[s:e, b], np.tile(np.eye(k)[j], (e - s, 1))],
                           -1).astype(np.float32)
        dist = agent.dist_params(nets.skills, params.skills, x)
        lp += float(jnp.sum(nets.skills.dist.log_prob(
            dist, traj.action[s:e, b])))
        terms.append(lp)
      want += float(np.logaddexp.reduce(terms))
    np.testing.assert_allclose(exact[b], want, rtol=1e-5)
  assert (np.asarray(exact) >= np.asarray(approx) - 1e-3).all()


def test_lemma1_gradient_cosine_is_one_for_distinct_skills_only():
  env, config, nets, params = _setup()
  traj, final, _ = _rollout()
  batch = hippo.make_batch(nets, config, env.agent_obs_size, params, traj,
                           final.obs, jnp.zeros((B,)), 0.999, 1.0)
  cosine = jax.jit(lambda p, b: hippo.gradient_cosine(
      nets, p, b, config.num_skills))
  std_key = ('params', 'GaussianPolicyNet_0', 'log_std')
  get = lambda tree: tree[std_key[0]][std_key[1]][std_key[2]]

  def with_skills(policy):
    return params.replace(skills=params.skills.replace(policy=policy))

  # Equal skills: the mixture of Eq. 2.5 no longer depends on the manager,
  # so its manager gradient is zero where Eq. 2.6's is not.
  flat = jax.tree.map(jnp.zeros_like, params.skills.policy)
  flat['params']['GaussianPolicyNet_0']['log_std'] = get(params.skills.policy)
  same = with_skills(flat)
  mean, _ = cosine(same, batch)
  assert 0.0 < float(mean) < 0.999
  weights = {'manager': same.manager.policy, 'skills': same.skills.policy}
  one = lambda w: hippo._log_likelihoods(  # pylint: disable=protected-access
      nets, same, config.num_skills, w,
      *[x[0] for x in hippo._by_trajectory(batch)])[0]  # pylint: disable=protected-access
  manager_grad = jax.grad(one)(weights)['manager']
  assert max(float(jnp.max(jnp.abs(g))) for g in
             jax.tree.leaves(manager_grad)) < 1e-5
  # Distinct, sharp skills acting on their own means: cosine ~ 1 (Table 2.2).
  sharp = jax.tree.map(lambda x: x, params.skills.policy)
  sharp['params']['GaussianPolicyNet_0']['log_std'] = jnp.full_like(
      get(sharp), -4.0)
  sharp_params = with_skills(sharp)
  on_mean = batch.replace(skills=batch.skills.replace(action=agent.dist_params(
      nets.skills, sharp_params.skills, batch.skills.obs)['mean']))
  mean, std = cosine(sharp_params, on_mean)
  np.testing.assert_allclose(float(mean), 1.0, atol=1e-4)
  assert float(std) < 1e-3


def test_gather_adds_the_proxy_reward_only_when_asked():
  plain = envs.make('swimmer_gather', sim_dt=0.01)
  shaped = envs.make('swimmer_gather', sim_dt=0.01, com_reward=1.0)
  robot = envs.make('swimmer', sim_dt=0.01)
  key, action = jax.random.PRNGKey(0), jnp.array([0.9, -0.5])
  step = lambda env: jax.jit(env.step)(jax.jit(env.reset)(key), action)
  moved = step(robot)
  proxy = float(moved.reward)
  assert float(step(plain).reward) == 0.0  # no object within reach
  # Two models (the gather one has objects) step the same robot: the proxy
  # |CoM_1 - CoM_0| / ctrl_dt rounds at the body positions' scale, over
  # ctrl_dt, through one control step of n_substeps integrator steps.
  body_scale = float(jnp.max(jnp.abs(moved.data.xpos)))
  np.testing.assert_allclose(
      float(step(shaped).reward), proxy,
      atol=tolerances.atol(body_scale / robot.config.ctrl_dt,
                           2 * robot.config.n_substeps))


def test_hippo_and_flat_presets_train_a_step():
  for method in hippo_presets.METHODS:
    # HIRO's horizon is a multiple of its goal period.
    period = dict(goal_period=4, hiro_updates=3) if method == 'hiro' else {}
    config = presets.PRESETS['hippo_snake_gather'](
        task='swimmer', method=method, num_envs=3, horizon=12, ppo_epochs=1,
        skill_hidden=(8,), manager_hidden=(8,), value_hidden=(8,), **period)
    exp = presets.build_experiment(config)
    state, metrics = jax.jit(exp.step)(jax.jit(exp.init)(
        jax.random.PRNGKey(0)))
    assert int(state.iteration) == 1 and exp.task_metric == 'return'
    assert np.isfinite(float(metrics['return']))
    if method == 'hippo':
      assert 5.0 <= float(metrics['mean_period']) <= 12.0


def test_presets_carry_appendix_a2():
  h = presets.PRESETS['hippo_snake_gather']()
  # HiPPO's own PPO and the flat method's, both at A.2's values.
  for ppo_like in (h.hippo, h.optimizer.ppo):
    assert (ppo_like.learning_rate, ppo_like.value_learning_rate,
            ppo_like.clip_eps, ppo_like.epochs, ppo_like.num_minibatches) == (
                3e-3, 3e-3, 0.1, 10, 1)
  assert (h.optimizer.algo, h.training.gamma) == ('ppo', 0.999)
  assert (h.hippo.p_min, h.hippo.p_max, h.hippo.num_skills) == (5, 15, 6)
  assert (h.networks.skill_hidden, h.networks.manager_hidden) == (
      (64, 64), (32, 32))
  assert h.training.num_envs * envs.get_config(
      'snake_gather').episode_length >= 96_000
  fixed = presets.PRESETS['hippo_fixed_p_snake_gather']().hippo
  assert fixed.p_min == fixed.p_max == 10
  assert not presets.PRESETS['hippo_no_skill_baseline_snake_gather'](
  ).hippo.skill_baseline
  flat = presets.PRESETS['ppo_snake_gather']()
  assert (flat.method, flat.optimizer.algo) == ('flat', 'ppo')
  # Ant Gather (A.2): 5000 steps, the same batch and settings.
  for name in ('hippo_ant_gather', 'hippo_fixed_p_ant_gather',
               'hippo_no_skill_baseline_ant_gather', 'ppo_ant_gather'):
    a = presets.PRESETS[name]()
    assert a.task == 'ant_gather'
    assert a.training.num_envs * envs.get_config(
        a.task).episode_length == 100_000
    assert (a.hippo.learning_rate, a.hippo.clip_eps, a.training.gamma) == (
        3e-3, 0.1, 0.999)
  assert presets.PRESETS['hippo_fixed_p_ant_gather']().hippo.p_min == 10
  assert not presets.PRESETS['hippo_no_skill_baseline_ant_gather'](
  ).hippo.skill_baseline
  assert presets.PRESETS['ppo_ant_gather']().method == 'flat'
  com = presets.PRESETS['com_reward_swimmer_gather']()
  assert (com.method, com.optimizer.algo, com.env.com_reward,
          com.training.gamma, com.optimizer.trpo.value_learning_rate) == (
              'flat', 'trpo', 1.0, 0.99, 1e-3)
  with pytest.raises(ValueError, match='p_min'):
    configs.replace_keys(h, dict(p_min=9, p_max=5)).validate()
  # HiPPO's own PPO (Algorithm 3) takes none of the flat optimisers' extras.
  for bad, match in ((dict(algo='trpo'), 'trains with PPO'),
                     (dict(normalize_obs=True), 'raw observations'),
                     (dict(ppo_epochs=0), 'ppo_epochs'),
                     (dict(method='ppo'), 'unknown method')):
    with pytest.raises(ValueError, match=match):
      configs.replace_keys(h, bad).validate()
  configs.replace_keys(h, dict(method='flat', algo='trpo',
                               normalize_obs=True)).validate()


def test_fig_2_9_and_2_11_variants_are_their_methods_and_train_a_step():
  expected = {
      'hippo_p1': dict(method='hippo', p_min=1, p_max=1),
      'ppo_action_repeat': dict(method='flat', action_repeat=10),
      'hier_vpg': dict(method='hippo', clip_ratio=False, clip_eps=0.1),
      'mlsh': dict(method='hippo', mlsh_period=60, mlsh_warmup=20, p_min=10,
                   p_max=10),
      'option_critic': dict(method='option_critic', num_skills=6),
      'hiro': dict(method='hiro', hiro_goal='xy', goal_period=10,
                   **{'training.gamma': 0.99, 'hiro.low.gamma': 0.99}),
      'hiro_no_xy': dict(method='hiro', hiro_goal='proprioceptive'),
  }
  for prefix, fields in expected.items():
    tasks = (('block_hopper', 'block_half_cheetah', 'snake_gather',
              'ant_gather') if prefix in ('hippo_p1', 'ppo_action_repeat')
             else ('snake_gather', 'ant_gather'))
    for task in tasks:
      config = presets.PRESETS[f'{prefix}_{task}']()
      value = lambda key, c=config: configs.value_of(c, key)
      assert value('task') == task
      assert {k: value(k) for k in fields} == fields, prefix
      # A.2's settings are HiPPO's for every on-policy variant.
      if value('method') != 'hiro':
        assert (value('hippo.learning_rate'), value('training.gamma'),
                value('hippo.epochs')) == (3e-3, 0.999, 10)
    small = configs.replace_keys(config, dict(
        task='swimmer', num_envs=3, horizon=0, ppo_epochs=2,
        skill_hidden=(8,), manager_hidden=(8,), value_hidden=(8,),
        sim_dt=0.01, mlsh_period=min(value('mlsh_period'), 2),
        mlsh_warmup=min(value('mlsh_warmup'), 1), hiro_updates=5))
    exp = presets.build_experiment(small)
    state, metrics = jax.jit(exp.step)(jax.jit(exp.init)(
        jax.random.PRNGKey(0)))
    assert np.isfinite(float(metrics['return'])), prefix
    if prefix == 'ppo_action_repeat':
      # Robot steps: each of the 3 envs' decisions holds its action 10 steps.
      steps = envs.get_config('swimmer').episode_length
      assert exp.trainer.env_steps_per_iteration == 3 * 10 * (-(-steps // 10))
    if prefix == 'mlsh':
      assert float(metrics['skills_frozen']) == 1.0
    if prefix == 'option_critic':
      assert 0.0 < float(metrics['termination_prob']) < 1.0
    if prefix.startswith('hiro'):
      # The swimmer's (x, y), or its heading and 2 joint angles.
      goals = 2 if prefix == 'hiro' else 3
      assert exp.trainer.init(jax.random.PRNGKey(0)).high_replay.data.action \
          .shape[-1] == goals
      assert np.isfinite(float(metrics['high_critic_loss']))
  for bad, match in ((dict(action_repeat=0), 'action_repeat'),
                     (dict(action_repeat=2), 'for --method flat'),
                     (dict(mlsh_period=5, mlsh_warmup=5), 'mlsh_warmup'),
                     (dict(method='option_critic', skill_baseline=False),
                      'skill_baseline'),
                     (dict(method='hiro', hiro_goal='joints'),
                      'unknown hiro_goal')):
    with pytest.raises(ValueError, match=match):
      presets.PRESETS['hippo_snake_gather'](**bad).validate()


def test_dynamics_multipliers_scale_the_robot():
  base, heavy = envs.make('ant_gather'), envs.make(
      'ant_gather', mass_scale=1.5, damping_scale=2.0, inertia_scale=3.0,
      friction_scale=0.5)
  for field, factor in (('body_mass', 1.5), ('dof_damping', 2.0),
                        ('body_inertia', 3.0), ('geom_friction', 0.5)):
    np.testing.assert_allclose(getattr(heavy.mj_model, field),
                               factor * getattr(base.mj_model, field))
  # The Snake swims without joint damping: Table 2.1's dampening leaves it
  # be (the thesis's Snake rows read the same under dampening and friction).
  np.testing.assert_array_equal(envs.make('snake_gather').mj_model.dof_damping,
                                0.0)
  with pytest.raises(ValueError, match='multipliers'):
    envs.make('swimmer', mass_scale=0.0)
  with pytest.raises(ValueError, match='mass_scale'):
    presets.PRESETS['hippo_ant_gather'](mass_scale=-1.0).validate()


def test_transfer_table_evaluates_a_checkpoint_under_each_perturbation(
    tmp_path, monkeypatch):
  import contextlib
  import io
  from train import cli, evaluate
  from train.tables import transfer_table
  from train.errors import UsageError
  run_dir = tmp_path / 'run'
  # The CoM reward makes a 20-step return depend on the robot's mass.
  flags = dict(num_envs=2, horizon=20, sim_dt=0.01, ppo_epochs=1,
               skill_hidden='8', manager_hidden='8', value_hidden='8',
               com_reward=1.0, iterations=1)
  # The flat baseline: Table 2.1's method-agnostic path, at less compile.
  argv = ['ppo_swimmer_gather'] + [
      a for k, v in flags.items() for a in (f'--{k}', str(v))] + [
          '--checkpoint-every', '1', '--plot-every', '0', '--run-dir',
          str(run_dir)]
  with contextlib.redirect_stdout(io.StringIO()):
    assert cli.main(argv) == 0
  monkeypatch.setattr(transfer_table, 'PERTURBATIONS',
                      (('mass', 'mass_scale'),))
  res = transfer_table.measure(run_dir, episodes=3, scale=3.0, key=0)
  assert res['preset'] == 'ppo_swimmer_gather' and res['checkpoint'] == 1
  row = res['seeds'][0]
  assert set(row) == {'initial', 'mass'}
  assert np.isfinite([row['initial'], row['mass']]).all()
  assert row['initial'] != row['mass']  # the heavier swimmer moves otherwise
  text = transfer_table.table([res], 3.0, 3)
  change = 100 * (row['mass'] - row['initial']) / abs(row['initial'])
  assert f'{row["mass"]:.2f} ({change:+.0f}%)' in text
  # Bad changes fail in one line, before any restore.
  for bad, match in (({'mass_scale': '0'}, 'mass_scale must be > 0'),
                     ({'no_such': '1'}, 'unknown option')):
    with pytest.raises(UsageError, match=match):
      evaluate.evaluate_run(run_dir, None, 1, False, 0, overrides=bad)


def test_time_commitment_ranges_sweep_as_one_program():
  """Fig. A.8's sensitivity to [p_min, p_max] as one vmapped program
  (sweep.over_values): each range's commitments stay inside it."""
  from mjx_scales import sweep, task_training  # pylint: disable=import-outside-toplevel
  env, config, nets, _ = _setup()
  training = task_training.TaskTrainingConfig(
      num_envs=B, horizon=H, gamma=0.999, gae_lambda=1.0,
      normalize_observations=False)
  ranges = jnp.array([[1, 1], [2, 4], [10, 10]])
  swept = sweep.over_values(
      lambda p: hippo.make_hippo_trainer(env, nets, dataclasses.replace(
          config, p_min=p[0], p_max=p[1]), training), ranges,
      ('p=1', 'p=2-4', 'p=10'))
  state = jax.jit(swept.init)(jax.random.PRNGKey(0))
  _, metrics = jax.jit(swept.step)(state)
  periods = [float(metrics[f'mean_period/{label}'])
             for label in ('p=1', 'p=2-4', 'p=10')]
  assert periods[0] == 1.0
  assert 2.0 <= periods[1] <= 4.0
  # 40 steps of 10: exactly 4 decisions per env.
  assert periods[2] == 10.0


def test_figs_a8_a9_presets_sweep_the_commitment_and_count_the_skills():
  for task in ('snake_gather', 'ant_gather'):
    sweep_config = presets.PRESETS[f'hippo_period_sweep_{task}']()
    assert list(zip(sweep_config.p_min_sweep, sweep_config.p_max_sweep)) == [
        (1, 5), (5, 15), (10, 20), (20, 30), (35, 45)]
    assert sweep_config.iterations == 1000
    for n in (3, 9, 12):
      assert presets.PRESETS[f'hippo_skills{n}_{task}']().hippo.num_skills \
          == n
  small = configs.replace_keys(sweep_config, dict(
      task='swimmer', num_envs=2, horizon=60, ppo_epochs=1,
      skill_hidden=(8,), manager_hidden=(8,), value_hidden=(8,),
      sim_dt=0.01, p_min_sweep=(1, 5, 20), p_max_sweep=(1, 10, 30)))
  exp = presets.build_experiment(small)
  assert exp.task_metric == 'return/p=1-1'
  _, metrics = jax.jit(exp.step)(jax.jit(exp.init)(jax.random.PRNGKey(0)))
  assert float(metrics['mean_period/p=1-1']) == 1.0
  assert 5.0 <= float(metrics['mean_period/p=5-10']) <= 10.0
  assert 20.0 <= float(metrics['mean_period/p=20-30']) <= 30.0
  for bad, match in ((dict(p_max_sweep=(5,)), 'one entry per run'),
                     (dict(p_min_sweep=(5, 1), p_max_sweep=(4, 1)),
                      '1 <= p_min <= p_max'),
                     (dict(method='flat'), 'for --method hippo')):
    with pytest.raises(ValueError, match=match):
      configs.replace_keys(sweep_config, bad).validate()


def test_pretrained_skills_load_into_hippo_and_act_as_before():
  """Fig. 2.12's fine-tuning starts from a skill policy pretrained alone: with
  skill_time_feature=False HiPPO's skills are that network, and loaded,
  they act exactly as it did for the manager's z."""
  env = envs.make('swimmer', sim_dt=0.01)
  config = hippo.HiPPOConfig(p_min=5, p_max=5, skill_time_feature=False)
  nets = hippo.make_nets(env.observation_size, env.agent_obs_size,
                         env.action_size, config, (16,), (8,), (16,))
  params = hippo.init_params(nets, env.observation_size, env.agent_obs_size,
                             config.num_skills, jax.random.PRNGKey(0),
                             time_feature=False)
  pretrained = networks.snn_policy(env.agent_obs_size, env.action_size,
                                   config.num_skills, 'bilinear', (16,))
  weights = pretrained.init(jax.random.PRNGKey(7))
  loaded = hippo.with_pretrained_skills(params, weights)
  tasks = jax.vmap(env.sample_task)(jax.random.split(jax.random.PRNGKey(1), B))
  traj, _, _ = jax.jit(lambda p, t, k: rollout.run_episodes(
      env, hippo.hippo_policy(nets, config, env.agent_obs_size,
                              deterministic=True), p, t, k, H))(
                                  loaded, tasks, jax.random.PRNGKey(2))
  z = traj.extras['latent']
  own = traj.obs[..., :env.agent_obs_size]
  dist = pretrained.apply(weights, skills.with_latent(own, z,
                                                      config.num_skills))
  # Deterministic skills act with their Gaussian's mean.
  np.testing.assert_allclose(traj.action, dist['mean'], atol=1e-5)
  assert float(jnp.std(dist['mean'])) > 1e-3
  # A network with the time feature is not the pretrained one.
  timed = hippo.HiPPOConfig(p_min=5, p_max=5)
  timed_nets = hippo.make_nets(env.observation_size, env.agent_obs_size,
                               env.action_size, timed, (16,), (8,), (16,))
  with pytest.raises(ValueError, match='skill_time_feature=False'):
    hippo.with_pretrained_skills(hippo.init_params(
        timed_nets, env.observation_size, env.agent_obs_size, 6,
        jax.random.PRNGKey(0)), weights)


def test_fixed_skills_stay_and_only_the_manager_and_baselines_learn():
  """Fig. 2.12's manager over fixed skills: train_skills off leaves the
  skills' weights exactly as they were, and their surrogate adds no
  gradient, so the manager takes the step it takes with the skills'
  surrogate left out of the loss."""
  env, config, nets, params = _setup()
  traj, final, _ = _rollout()
  batch = hippo.make_batch(nets, config, env.agent_obs_size, params, traj,
                           final.obs, jnp.zeros((B,)), 0.999, 1.0)
  fixed = dataclasses.replace(config, train_skills=False)
  optimizer = hippo.make_hippo(nets, fixed)
  new, _, _ = jax.jit(optimizer.update)(params, optimizer.init(params),
                                        batch, jax.random.PRNGKey(3))
  same = lambda a, b: all(jax.tree.leaves(jax.tree.map(
      lambda x, y: bool(jnp.all(x == y)), a, b)))
  assert same(params.skills.policy, new.skills.policy)
  assert not same(params.manager.policy, new.manager.policy)
  assert not same(params.skills.value, new.skills.value)
  # The loss's gradient reaches no skill weight.
  weights = {'manager': params.manager.policy,
             'skills': params.skills.policy,
             'manager_value': params.manager.value,
             'skill_value': params.skills.value}
  grads = jax.grad(lambda w: hippo.two_level_loss(
      nets, fixed, w, params, batch)[0])(weights)
  assert all(float(jnp.max(jnp.abs(g))) == 0.0
             for g in jax.tree.leaves(grads['skills']))
  assert any(float(jnp.max(jnp.abs(g))) > 0.0
             for g in jax.tree.leaves(grads['manager']))


def test_a_trainer_starts_from_the_pretrained_skills_and_rejects_others():
  env = envs.make('swimmer', sim_dt=0.01)
  config = hippo.HiPPOConfig(p_min=5, p_max=5, skill_time_feature=False,
                             epochs=1)
  nets = hippo.make_nets(env.observation_size, env.agent_obs_size,
                         env.action_size, config, (16,), (8,), (16,))
  pretrained = networks.snn_policy(env.agent_obs_size, env.action_size,
                                   config.num_skills, 'bilinear', (16,))
  weights = pretrained.init(jax.random.PRNGKey(7))
  training = task_training.TaskTrainingConfig(num_envs=2, horizon=10)
  trainer = hippo.make_hippo_trainer(env, nets, config, training,
                                     skill_params=weights)
  state = jax.jit(trainer.init)(jax.random.PRNGKey(0))
  for got, want in zip(jax.tree.leaves(state.params.skills.policy),
                       jax.tree.leaves(weights)):
    np.testing.assert_array_equal(got, want)
  # Every seed's skills are the pretrained ones; the manager is random.
  other = jax.jit(trainer.init)(jax.random.PRNGKey(1))
  for a, b in zip(jax.tree.leaves(other.params.skills.policy),
                  jax.tree.leaves(weights)):
    np.testing.assert_array_equal(a, b)
  assert any(bool(jnp.any(a != b)) for a, b in zip(
      jax.tree.leaves(state.params.manager.policy),
      jax.tree.leaves(other.params.manager.policy)))
  # Skills of other widths fail when the trainer is made, before compiling.
  wide = networks.snn_policy(env.agent_obs_size, env.action_size,
                             config.num_skills, 'bilinear', (32,))
  with pytest.raises(ValueError, match='not this HiPPO'):
    hippo.make_hippo_trainer(env, nets, config, training,
                             skill_params=wide.init(jax.random.PRNGKey(7)))


def test_fig_2_12_presets_adapt_given_skills_under_the_cautious_reward():
  """ch. 2.7: DIAYN skills on the Block tasks, the SNN's on Gather with a
  penalty on the CoM's speed; HiPPO fine-tunes them, a PPO manager keeps
  them fixed, MLSH and Option-Critic fine-tune them too."""
  rows = {'block_hopper': ('diayn', 'diayn_block_hopper', 50, 0.0),
          'block_half_cheetah': ('diayn', 'diayn_block_half_cheetah', 50,
                                 0.0),
          'snake_gather': ('snn', 'snn_snake', 12, 0.1),
          'ant_gather': ('snn', 'snn_low_gear_ant', 20, 0.1)}
  for task, (source, pretraining, num_envs, penalty) in rows.items():
    assert hippo_presets.SKILL_SOURCES[task] == pretraining
    assert presets.PRESETS[pretraining]().training.num_skills == 6
    for prefix in ('hippo', 'ppo_manager', 'mlsh', 'option_critic'):
      entry = presets.PRESETS[f'{prefix}_{source}_{task}']
      assert entry.required_fields == ('skill_run',)
      config = entry()
      assert config.env.task == task and config.env.com_penalty == penalty
      assert config.training.num_envs == num_envs  # A.2's batches
      assert config.pretrained_skills and not config.hippo.skill_time_feature
      assert config.hippo.num_skills == 6  # "6 differentiated subpolicies"
      assert config.hippo.train_skills == (prefix != 'ppo_manager')
      assert config.method == ('option_critic' if prefix == 'option_critic'
                               else 'hippo')
      assert (config.hippo.mlsh_period, config.hippo.mlsh_warmup) == (
          (60, 20) if prefix == 'mlsh' else (0, 0))
      assert (config.hippo.learning_rate, config.hippo.clip_eps,
              config.training.gamma) == (3e-3, 0.1, 0.999)  # A.2
      with pytest.raises(ValueError, match='skill_run'):
        config.validate()
  for task in ('snake_gather', 'ant_gather'):
    scratch = presets.PRESETS[f'hippo_com_penalty_{task}']()
    assert not scratch.pretrained_skills and scratch.hippo.skill_time_feature
    assert scratch.env.com_penalty == hippo_presets.COM_PENALTY
    hiro = presets.PRESETS[f'hiro_com_penalty_{task}']()
    assert hiro.method == 'hiro' and hiro.hiro_goal == 'xy'
    assert hiro.env.com_penalty == hippo_presets.COM_PENALTY
  # A skill run without pretrained_skills, or fixed random skills, is a
  # mistake named before building.
  with pytest.raises(ValueError, match='pretrained_skills'):
    presets.PRESETS['hippo_snake_gather'](skill_run='/tmp').validate()
  with pytest.raises(ValueError, match='pretrained_skills'):
    presets.PRESETS['hippo_snake_gather'](train_skills=False).validate()


def test_mazes_com_reward_baseline_is_flat_trpo_at_a1s_batch():
  for task, num_envs in (('swimmer_maze0', 100), ('swimmer_maze1', 100),
                         ('swimmer_maze2', 100), ('swimmer_maze3', 100),
                         ('snake_maze0', 28)):
    config = presets.PRESETS[f'com_reward_{task}']()
    assert config.method == 'flat' and config.optimizer.algo == 'trpo'
    assert config.env.task == task and config.env.com_reward == 1.0
    assert config.training.gamma == 0.99  # A.1
    assert config.optimizer.trpo.max_kl == 0.01  # A.1's step size
    length = envs.get_config(task).episode_length
    # A.1: batch 1M low-level steps.
    assert abs(num_envs * length - 1_000_000) <= length
    assert config.training.num_envs == num_envs
    assert config.training.horizon == 0  # the maze's own path length


def _launch(*argv):
  import contextlib  # pylint: disable=import-outside-toplevel
  import io  # pylint: disable=import-outside-toplevel
  from train import cli  # pylint: disable=import-outside-toplevel
  out, err = io.StringIO(), io.StringIO()
  with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
    code = cli.main(list(argv))
  return code, err.getvalue()


@pytest.fixture(scope='module')
def diayn_run(tmp_path_factory, module_fast_compile):
  """A one-iteration diayn_block_hopper run folder, small networks."""
  del module_fast_compile
  run_dir = tmp_path_factory.mktemp('skills') / 'diayn'
  code, err = _launch('diayn_block_hopper', '--num_envs', '2', '--horizon',
                      '6', '--hidden', '8', '--value_hidden', '8',
                      '--discriminator_hidden', '8', '--iterations', '1',
                      '--run-dir', str(run_dir))
  assert code == 0, err
  return run_dir


def _given(name, run_dir, **values):
  small = dict(skill_run=str(run_dir), num_envs=2, horizon=6, ppo_epochs=1,
               skill_hidden=(8,), manager_hidden=(8,), value_hidden=(8,))
  return presets.PRESETS[name](**dict(small, **values))


def test_a_preset_fine_tunes_or_fixes_a_runs_skills(diayn_run):
  from train.presets import skill as skill_presets  # pylint: disable=import-outside-toplevel
  loaded, skill_config, step, robot = skill_presets.load_skill_run(
      str(diayn_run))
  assert step == 1 and skill_config.method == 'diayn'
  assert robot.observation_size == envs.make('block_hopper').agent_obs_size
  for name, moves in (('hippo_diayn_block_hopper', True),
                      ('ppo_manager_diayn_block_hopper', False),
                      ('option_critic_diayn_block_hopper', True)):
    exp = presets.build_experiment(_given(name, diayn_run))
    assert exp.config.skill_checkpoint == 1  # config.json names it
    start = jax.jit(exp.init)(jax.random.PRNGKey(0))
    for got, want in zip(jax.tree.leaves(start.params.skills.policy),
                         jax.tree.leaves(loaded.policy)):
      np.testing.assert_array_equal(got, want)
    state, metrics = jax.jit(exp.step)(start)
    assert np.isfinite(float(metrics['return']))
    moved = any(bool(jnp.any(a != b)) for a, b in zip(
        jax.tree.leaves(state.params.skills.policy),
        jax.tree.leaves(loaded.policy)))
    assert moved == moves, name


def test_skills_that_do_not_fit_fail_in_one_line_before_compiling(diayn_run):
  from train.errors import UsageError  # pylint: disable=import-outside-toplevel
  with pytest.raises(UsageError, match='has 6 skills, this preset 3'):
    presets.build_experiment(_given('hippo_diayn_block_hopper', diayn_run,
                                    num_skills=3))
  with pytest.raises(UsageError, match='cannot load the skills'):
    presets.build_experiment(_given('hippo_diayn_block_hopper', diayn_run,
                                    skill_hidden=(16,)))
  # The Hopper's skills on the Half-Cheetah: other robot inputs.
  with pytest.raises(UsageError, match='robot inputs'):
    presets.build_experiment(_given('hippo_diayn_block_half_cheetah',
                                    diayn_run))
  with pytest.raises(UsageError, match='single run'):
    presets.build_experiment(_given('hippo_diayn_block_hopper', diayn_run,
                                    skill_seed=1))
  with pytest.raises(ValueError, match='not a run folder'):
    _given('hippo_diayn_block_hopper', diayn_run / 'nothing').validate()
