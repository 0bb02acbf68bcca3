"""Presets hold the thesis's values: a drift in any of them fails here."""

import inspect

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from mjx_scales.curricula import goal_gan, lsgan
from mjx_scales import curricula
from train import presets, registry
from train.presets import goal as goal_presets
from train.presets import start as start_presets


@pytest.mark.parametrize('n', range(2, 7))
def test_point_nd_goal_gan_matches_appendix_a3(n):
  config = presets.PRESETS[f'goalgan_point{n}d']()
  training, curriculum = config.training, config.curriculum
  nets, optimizer = config.networks, config.optimizer
  assert config.task == f'point_{n}d'
  # TRPO, step 0.01
  assert optimizer.algo == 'trpo' and optimizer.trpo.max_kl == 0.01
  assert (training.gamma, training.gae_lambda) == (0.998, 0.995)  # A.3
  assert training.policy_iterations == 5  # 5 policy iterations per outer one
  assert training.num_envs == 100  # "each of which consists of 100 episodes"
  assert nets.hidden == (32, 32) and nets.activation == 'tanh'
  # rllab's GaussianMLPPolicy (docs/reference-facts.md)
  assert nets.init_std == 1.0
  assert curriculum.gan_iterations == 200
  assert curriculum.gan_generator_target == 0.0  # Eq. 3.5: c = 0
  assert (curriculum.num_goals, curriculum.num_new_goals) == (300, 200)
  assert (curriculum.r_min, curriculum.r_max) == (0.1, 0.9)
  assert config.iterations == 200  # Fig. 3.7: after 200 outer iterations
  assert curriculum.method == 'goal_gan'
  assert training.label_source == 'training'
  # A.3's "at most four attempts" per goal; N = 5 and 6 also depart from
  # A.3's unit goal noise on measurement (docs/results.md, G9): the
  # original implementation's 0.5.
  assert training.episodes_per_env == 4
  assert curriculum.goal_noise == (0.5 if n >= 5 else 1.0)


@pytest.mark.parametrize('n', range(2, 7))
def test_point_nd_task_matches_chapter_3_5(n):
  env = envs.make(f'point_{n}d')
  assert env.config.episode_length == 400  # A.3
  assert env.config.ctrl_dt == 0.02
  assert env.goal_eps == pytest.approx(0.3 * np.sqrt(n / 2))
  low, high = env.goal_bounds()
  np.testing.assert_array_equal(high, 5.0 * np.ones(n))
  feasible_high = np.array([5.0, 1.0] + [0.3] * (n - 2))
  np.testing.assert_allclose(env.mj_model.jnt_range[:, 1], feasible_high)


def test_goal_gan_networks_and_loss_match_a3():
  defaults = inspect.signature(goal_gan.make_goal_gan).parameters
  assert defaults['noise_dim'].default == 4
  assert tuple(defaults['generator_hidden'].default) == (128, 128)
  assert tuple(defaults['discriminator_hidden'].default) == (256, 256)
  fields = lsgan.GanConfig.__dataclass_fields__
  assert (fields['a'].default, fields['b'].default, fields['c'].default) == (
      -1.0, 1.0, 0.0)  # Eq. 3.5


def test_ant_tasks_match_chapter_3_5():
  for name, eps in (('ant_free', 0.5), ('ant_u_maze', 0.5)):
    env = envs.make(name)
    assert env.goal_eps == eps and env.config.episode_length == 500
    assert env.observation_size == 41 + 5  # A.3 state + goal terms
  low, high = envs.make('ant_free').goal_bounds()
  np.testing.assert_array_equal(low, [-5, -5])
  np.testing.assert_array_equal(high, [5, 5])


def test_multipath_gives_each_goal_up_to_four_attempts():
  # A.3: "the success rate of most goals is computed as an average of at
  # most four attempts"; measured better (docs/experiment_log.md, 2026-12-14).
  for method in ('goalgan', 'uniform', 'sagg_riac'):
    config = presets.PRESETS[f'{method}_multipath']()
    assert config.training.episodes_per_env == 4
    assert config.training.num_envs == 100
    assert not config.networks.learn_std  # docs/reference-facts.md: fixed std


def test_every_preset_validates_and_cites_the_thesis():
  for name, entry in presets.PRESETS.items():
    required = registry.required_fields(entry)
    if required:  # e.g. a manager's skill run: named in one clear line
      with pytest.raises(ValueError, match=required[0]):
        entry().validate()
    else:
      entry().validate()
    assert entry.thesis_ref and ('ch.' in entry.thesis_ref), name


def test_inconsistent_goal_budget_is_rejected_before_building():
  config = presets.PRESETS['goalgan_point2d'](num_envs=10)
  with pytest.raises(ValueError, match='num_envs \\* policy_iterations'):
    config.validate()


@pytest.mark.parametrize('target', [0.0, 1.0])
def test_generator_target_reaches_the_gan(target):
  # Eq. 3.5's c is 0 by default; the original code trained G towards 1.
  config = presets.PRESETS['goalgan_point2d'](gan_generator_target=target,
                                                gan_pretrain_iterations=1)
  env = goal_presets.make_env(config)
  curriculum = config.curriculum.build(env, horizon=100)
  state = curriculum.init(jax.random.PRNGKey(0), np.zeros((8, 2), np.float32))
  assert state.gan.config.c == target


@pytest.mark.parametrize('replay_filter,inserts', [('not_low', True),
                                                    ('goid', False)])
def test_replay_filter_reaches_the_goal_gan(replay_filter, inserts):
  """Mastered goals (R = 1) join the default replay, not a GOID-only one;
  the point mass's curriculum also logs its goals' feasible share."""
  config = presets.PRESETS['goalgan_point2d'](replay_filter=replay_filter,
                                                gan_pretrain_iterations=1,
                                                gan_iterations=1)
  env = goal_presets.make_env(config)
  curriculum = config.curriculum.build(env, horizon=100)
  state = curriculum.init(jax.random.PRNGKey(0), np.zeros((8, 2), np.float32))
  goals = np.stack([np.linspace(-4.5, 4.5, 300), np.zeros(300)], -1)
  _, metrics = curriculum.update(
      state, jax.random.PRNGKey(1), jnp.asarray(goals, jnp.float32),
      curricula.Feedback(jnp.ones(300)))
  # At most one goal per eps = 0.3 of the 9 m line joins (about 30).
  assert (int(metrics['replay_inserted']) > 0) == inserts
  assert float(metrics['frac_feasible']) == 1.0
  with pytest.raises(ValueError, match='replay_filter'):
    presets.PRESETS['goalgan_point2d'](replay_filter='nope').validate()


def test_start_presets_bound_the_policy_mean_and_goal_presets_do_not():
  for name, entry in presets.PRESETS.items():
    if not isinstance(entry.config if hasattr(entry, 'config') else None,
                      goal_presets.GoalExperiment):
      continue  # off-policy presets have no Gaussian mean to bound
    want = 1.0 if isinstance(entry.config,
                             start_presets.StartExperiment) else 0.0
    optimizer = entry.config.optimizer
    assert optimizer.trpo.mean_bound_coef == want, name
    assert optimizer.ppo.mean_bound_coef == want, name
  # Runs older than the field ran without the penalty: the base default.
  assert start_presets.BASE.optimizer.trpo.mean_bound_coef == 0.0


def test_a_tasks_gan_settings_reach_only_the_methods_with_a_gan():
  # N = 5 and 6's goal noise is a GAN setting: Uniform's config (and so
  # compare's grouping of its runs) must not carry it.
  for name, cls in presets.PRESETS.items():
    if not name.endswith(('_point5d', '_point6d')):
      continue
    config = cls()
    want = (0.5 if config.curriculum.method in goal_presets.GAN_CURRICULA
            else 1.0)
    assert config.curriculum.goal_noise == want, name


def test_the_distance_penalty_is_added_to_the_indicator_not_swapped_for_it():
  # Fig. A.17: reward = 1[d <= eps] - d, on the arm's own distance.
  assert presets.PRESETS['brownian_distance_key']().env.reward == (
      'indicator_l2')
  assert presets.PRESETS['brownian_key']().env.reward == 'indicator'
  env = envs.make('point_2d', reward='indicator_l2')
  plain = envs.make('point_2d')
  key = jax.random.PRNGKey(0)
  for goal in ([0.05, 0.0], [2.0, -1.0]):  # one inside eps, one outside
    task = plain.sample_task(key).replace(goal=jnp.asarray(goal))
    step = lambda e: jax.jit(e.step)(jax.jit(e.reset)(key, task),
                                     jnp.zeros(2))
    shaped, indicator = step(env), step(plain)
    pos = np.asarray(shaped.pipeline_state.qpos[:2])
    distance = float(np.linalg.norm(pos - np.asarray(goal)))
    np.testing.assert_allclose(float(shaped.reward),
                               float(indicator.reward) - distance, rtol=1e-5)
    assert float(indicator.reward) == (distance <= env.goal_eps)
