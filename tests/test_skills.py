"""Tests of SNN4HRL's skill pretraining: the robots, the SNN, the MI bonus, Algorithm 1."""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from mjx_scales import agent, networks, rollout, skill_training, skills
from train import configs, presets
from train.presets import skill as skill_presets


@functools.cache
def _swimmer(**overrides):
  return envs.make('swimmer', **overrides)


# -- the robots ----------------------------------------------------------------


@pytest.mark.parametrize('name,obs,act', [('swimmer', 8, 2), ('snake', 12, 4)])
def test_robot_sizes_and_rest_pose(name, obs, act):
  env = envs.make(name)
  assert env.observation_size == obs == env.agent_obs_size
  assert env.action_size == act
  state = jax.jit(env.reset)(jax.random.PRNGKey(0))
  # The rest pose's CoM is the origin, where every rollout starts.
  np.testing.assert_allclose([state.metrics['com_x'], state.metrics['com_y']],
                             [0.0, 0.0], atol=1e-6)
  np.testing.assert_allclose(env.mj_model.actuator_ctrlrange,
                             [[-50.0, 50.0]] * act)
  assert env.config.episode_length == 500 and env.dt == pytest.approx(0.05)


def test_swimmer_reward_is_com_speed_minus_control_cost_and_obs_is_egocentric():
  env = _swimmer(sim_dt=0.01)
  reset, step = jax.jit(env.reset), jax.jit(env.step)
  state = reset(jax.random.PRNGKey(0))
  action = jnp.array([0.8, -0.6])
  for _ in range(5):
    before = np.array([state.metrics['com_x'], state.metrics['com_y']])
    state = step(state, action)
  after = np.array([state.metrics['com_x'], state.metrics['com_y']])
  speed = np.linalg.norm(after - before) / env.dt
  assert speed > 1e-3
  np.testing.assert_allclose(state.metrics['com_speed'], speed, rtol=1e-4)
  np.testing.assert_allclose(state.reward, speed - 0.5e-2 * (0.64 + 0.36),
                             rtol=1e-4)
  # Translating the robot leaves its observation unchanged (no CoM x, y).
  task = envs.Task(goal=jnp.zeros((0,)), qpos=state.data.qpos,
                   qvel=state.data.qvel)
  moved = task.replace(qpos=task.qpos.at[:2].add(jnp.array([3.0, -2.0])))
  np.testing.assert_allclose(reset(jax.random.PRNGKey(1), moved).obs,
                             reset(jax.random.PRNGKey(1), task).obs,
                             atol=1e-5)
  assert not state.done


# -- the SNN -------------------------------------------------------------------


def test_bilinear_snn_gives_each_latent_its_own_first_layer():
  obs_size, k = 3, 4
  bilinear = networks.snn_policy(obs_size, 2, k, 'bilinear', (8,))
  concat = networks.snn_policy(obs_size, 2, k, 'concat', (8,))
  first = lambda p: p['params']['GaussianPolicyNet_0']['MLP_0']['Dense_0'][
      'kernel'].shape
  assert first(bilinear.init(jax.random.PRNGKey(0))) == (
      obs_size + k + obs_size * k, 8)
  assert first(concat.init(jax.random.PRNGKey(0))) == (obs_size + k, 8)
  params = bilinear.init(jax.random.PRNGKey(0))
  obs = jax.random.normal(jax.random.PRNGKey(1), (5, obs_size))
  means = [bilinear.apply(params, skills.with_latent(
      obs, jnp.full((5,), z), k))['mean'] for z in range(k)]
  assert not np.allclose(means[0], means[1])
  with pytest.raises(ValueError, match='integration'):
    networks.snn_policy(obs_size, 2, k, 'sum')


def test_latent_is_drawn_per_episode_and_kept_to_its_end():
  env = _swimmer(sim_dt=0.01)
  k = 6
  nets = networks.ActorCritic(
      networks.snn_policy(env.observation_size, env.action_size, k),
      networks.value_net(env.observation_size + k))
  params = agent.init_params(nets, env.observation_size + k,
                             jax.random.PRNGKey(0))
  tasks = jax.vmap(env.sample_task)(jax.random.split(jax.random.PRNGKey(1),
                                                     64))
  run = jax.jit(lambda p, t, key: rollout.run_episodes(
      env, skills.latent_policy(nets, k), p, t, key, 3)[0])
  latent = np.asarray(run(params, tasks, jax.random.PRNGKey(2)).extras[
      'latent'])
  assert (latent == latent[0]).all()  # fixed within each episode
  assert len(np.unique(latent[0])) == k  # 64 draws of Cat(1/6)
  cycled = skills.latent_policy(nets, k, assign='cycle').init_carry(
      jax.random.PRNGKey(0), 8)
  np.testing.assert_array_equal(cycled, [0, 1, 2, 3, 4, 5, 0, 1])


# -- the MI bonus (Eqs. 2.1-2.2) -------------------------------------------


def test_grid_cells_are_aligned_at_the_integers():
  xy = jnp.array([[0.19, 0.0], [0.21, 0.0], [-0.01, 0.0], [0.01, 0.0],
                  [99.0, 0.0]])
  cells, num = skills.grid_cells(xy, 5.0, 2.0)
  assert num == 400
  cells = np.asarray(cells)
  assert cells[0] != cells[1] and cells[2] != cells[3]
  assert cells[3] == cells[0]  # [0, 0.2) is one cell
  assert cells[4] == (19 * 20 + 10)  # beyond the grid: its border cell


def _two_skill_batch(shared: bool):
  """T = 4 steps, B = 4 envs: skills 0 and 1 twice each; separate or shared
  cells."""
  latent = jnp.broadcast_to(jnp.array([0, 0, 1, 1]), (4, 4))
  x = jnp.where(latent == 0, 0.5, 0.5 if shared else 3.5)
  xy = jnp.stack([x, jnp.zeros_like(x)], -1)
  return xy, latent, jnp.ones((4, 4))


def test_posterior_is_one_on_separate_cells_and_uniform_on_shared_ones():
  for shared, want_post, want_mi in ((False, 0.0, math.log(2)),
                                     (True, math.log(0.5), 0.0)):
    xy, latent, valid = _two_skill_batch(shared)
    post = skills.latent_log_posterior(xy, latent, valid, 2, 5.0, 10.0)
    np.testing.assert_allclose(post, want_post, atol=1e-6)
    np.testing.assert_allclose(
        skills.mutual_information(xy, latent, valid, 2, 5.0, 10.0), want_mi,
        atol=1e-6)


def test_posterior_counts_only_valid_steps():
  xy, latent, valid = _two_skill_batch(shared=True)
  # Skill 1's last two steps are over: skill 0 then owns 4 of 6 visits.
  valid = valid.at[2:, 2:].set(0.0)
  post = np.asarray(skills.latent_log_posterior(xy, latent, valid, 2, 5.0,
                                                10.0))
  np.testing.assert_allclose(post[:2, 2:], math.log(2 / 6), atol=1e-6)
  np.testing.assert_allclose(post[:, :2], math.log(8 / 12), atol=1e-6)
  np.testing.assert_array_equal(post[2:, 2:], 0.0)


# -- Algorithm 1 ------------------------------------------------------------


def _tiny_experiment(**overrides):
  config = presets.PRESETS['snn_swimmer'](
      num_envs=8, horizon=12, sim_dt=0.01, hidden=(16,), value_hidden=(16,),
      **overrides)
  return skill_presets.build_experiment(config)


def test_one_iteration_is_pure_and_adds_the_bonus():
  exp = _tiny_experiment()
  state = jax.jit(exp.init)(jax.random.PRNGKey(0))
  step = jax.jit(exp.step)
  new, metrics = step(state)
  again, metrics_again = step(state)
  np.testing.assert_array_equal(metrics['proxy_return'],
                                metrics_again['proxy_return'])
  assert int(new.iteration) == 1 and float(new.env_steps) == 8 * 12
  assert float(metrics['bonus_return']) <= 0.0
  assert 0.0 <= float(metrics['mutual_information']) <= math.log(6) + 1e-6
  assert metrics['com_paths'].shape == (12 // 5 + 1, 8, 2)
  assert metrics['latents'].shape == (8,)
  moved = jax.tree.map(lambda a, b: bool(jnp.any(a != b)),
                       new.params.policy, state.params.policy)
  assert any(jax.tree.leaves(moved))
  for value in jax.tree.leaves(metrics):
    assert np.isfinite(np.asarray(value)).all()


def test_normalised_observations_leave_the_latent_raw():
  exp = _tiny_experiment(normalize_obs=True)
  state, _ = jax.jit(exp.step)(jax.jit(exp.init)(jax.random.PRNGKey(0)))
  stats = state.params.obs_stats
  np.testing.assert_array_equal(stats.mean[-6:], 0.0)
  np.testing.assert_allclose(stats.std[-6:], 1.0)
  assert np.abs(np.asarray(stats.mean[:-6])).max() > 0


def test_presets_carry_the_thesis_and_original_settings():
  snn = presets.PRESETS['snn_swimmer']()
  training = snn.training
  assert (training.num_skills, snn.networks.integration, training.mi_bonus,
          training.mesh_density) == (6, 'bilinear', 0.05, 5.0)
  assert (training.num_envs * 500, snn.iterations, training.gamma,
          snn.optimizer.trpo.max_kl, snn.networks.hidden) == (
              50_000, 500, 0.99, 0.01, (64, 64))
  assert presets.PRESETS['snn_concat_swimmer']().networks.integration == (
      'concat')
  assert presets.PRESETS['snn_no_mi_swimmer']().training.mi_bonus == 0.0
  single = presets.PRESETS['single_policy_swimmer']().training
  assert (single.num_skills, single.mi_bonus) == (1, 0.0)
  assert presets.PRESETS['snn_snake']().task == 'snake'
  for bad in (dict(task='point_2d'), dict(integration='sum'),
              dict(mi_bonus=-1.0), dict(num_skills=0)):
    with pytest.raises(ValueError):
      configs.replace_keys(snn, bad).validate()


def test_fig_2_12_skill_presets_pretrain_what_hippo_loads():
  """ch. 2.7: DIAYN's 6 skills on the wall-less Block robots (A.2's Block
  batch, 50 episodes of 1000 steps) and the SNN on the low-gear Ant, over
  the robot's own observation, as HiPPO's skills read it."""
  for robot in ('block_hopper', 'block_half_cheetah'):
    config = presets.PRESETS[f'diayn_{robot}']()
    assert config.method == 'diayn' and config.task == f'{robot}_no_walls'
    assert config.training.num_skills == 6
    assert config.training.num_envs == 50 and config.training.horizon == 0
    assert envs.get_config(config.task).episode_length == 1000
    env = skill_presets.make_env(config)
    assert env.observation_size == envs.make(robot).agent_obs_size
    diayn = skill_presets.diayn_config(config, dataclasses.replace(
        config.training, horizon=1000))
    assert (diayn.num_skills, diayn.num_envs, diayn.horizon) == (6, 50, 1000)
    assert diayn.discriminator_updates == config.diayn.discriminator_updates
    # Without DIAYN the Block robots are no CoM-speed pretraining task.
    with pytest.raises(ValueError, match="method 'diayn'"):
      configs.replace_keys(config, {'method': 'snn'}).validate()
  ant = presets.PRESETS['snn_low_gear_ant']()
  assert ant.task == 'low_gear_ant' and ant.method == 'snn'
  assert ant.training.num_skills == 6 and ant.training.mi_bonus == 0.05
  with pytest.raises(ValueError, match='unknown method'):
    configs.replace_keys(ant, {'method': 'vic'}).validate()
