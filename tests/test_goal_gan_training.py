"""Goal GAN's outer iteration end to end: one program, vmapped seeds, no recompiles."""

import jax
import numpy as np
import pytest

from mjx_scales import sweep
from train import presets
from train.presets import goal as goal_presets

_TINY = dict(iterations=3, num_envs=16, num_goals=48, num_new_goals=32,
             gan_iterations=5, gan_pretrain_iterations=5, eval_every=1,
             policy_iterations=3)


def test_goal_gan_sweep_compiles_once_and_keeps_state_fixed():
  config = presets.PRESETS['goalgan_point2d'](**dict(_TINY, eval_every=2))
  exp = presets.build_experiment(config, 'goalgan_point2d')
  keys = jax.random.split(jax.random.PRNGKey(0), 2)
  # As the launcher runs a sweep: seeds on the named axis.
  state = jax.jit(sweep.vmap(exp.init))(keys)
  shapes = jax.tree.map(lambda x: (x.shape, x.dtype), state)
  step = jax.jit(sweep.vmap(exp.step))
  initial_eval = np.asarray(state.eval_success)
  state, metrics = step(state)
  # Not an eval iteration: each seed keeps its evaluation, and says when it
  # was measured.
  np.testing.assert_array_equal(state.eval_success, initial_eval)
  assert np.asarray(metrics['eval_iteration']).tolist() == [0, 0]
  state, metrics = step(state)
  assert np.asarray(metrics['eval_iteration']).tolist() == [2, 2]
  state, metrics = step(state)
  assert np.asarray(metrics['eval_iteration']).tolist() == [2, 2]
  # One XLA program serves every outer iteration: the state's shapes and
  # dtypes never change, so nothing retraces.
  assert step._cache_size() == 1
  assert jax.tree.map(lambda x: (x.shape, x.dtype), state) == shapes
  assert np.asarray(state.iteration).tolist() == [3, 3]
  goals = np.asarray(metrics['goals'])
  assert goals.shape == (2, 48, 2)
  low, high = goal_presets.make_env(config).goal_bounds()
  assert (goals >= low - 1e-6).all() and (goals <= high + 1e-6).all()
  # Seeds are independent programs' worth of randomness.
  assert not np.allclose(goals[0], goals[1])
  for key in ('coverage', 'curriculum/frac_goid', 'curriculum/d_loss'):
    assert np.isfinite(np.asarray(metrics[key])).all(), key


def _one_iteration(method):
  name = f'{method}_point2d'
  exp = presets.build_experiment(presets.PRESETS[name](**_TINY), name)
  state = jax.jit(exp.init)(jax.random.PRNGKey(1))
  state, metrics = jax.jit(exp.step)(state)
  assert np.isfinite(float(metrics['coverage'])), name
  assert int(state.iteration) == 1, name


# The two methods that need extra trainer inputs (a returns estimator at
# propose time; achieved goals at update time) run by default.
@pytest.mark.parametrize('method', ['rejection', 'sagg_riac'])
def test_goal_methods_with_extra_inputs_step(method):
  _one_iteration(method)


@pytest.mark.slow
@pytest.mark.parametrize('method', ['uniform', 'uniform_l2', 'gan_fit_all',
                                    'learning_progress',
                                    'goalgan_true_labels'])
def test_other_goal_methods_step(method):
  _one_iteration(method)


def test_queued_episodes_give_fast_goals_more_tries():
  """rllab's batch of steps: a goal reached at once is tried again and again,
  an unreachable one once per env that starts on it; cut episodes don't count."""
  from mjx_scales import curricula, curriculum_training
  config = presets.PRESETS['uniform_point2d'](num_envs=8, horizon=10,
                                             policy_iterations=2)
  env = goal_presets.make_env(config)
  # Four goals on the start (reached at step 0), four out of reach.
  goals = np.array([[0.0, 0.0]] * 4 + [[4.0, 0.5]] * 4, np.float32)
  curriculum = curricula.make_uniform(lambda key, num: jax.numpy.asarray(goals),
                                      num_goals=8)
  training = curriculum_training.CurriculumTrainingConfig(
      num_envs=8, horizon=10, policy_iterations=2, episodes_per_env=4,
      eval_every=100, bootstrap_points=8)
  nets = goal_presets.make_nets(config, env)
  init, step, *_ = curriculum_training.make_curriculum_trainer(
      env, nets, config.optimizer.make(nets), curriculum, training)
  state, metrics = jax.jit(step)(jax.jit(init)(jax.random.PRNGKey(0)))
  tries = np.asarray(metrics['goal_tries'])
  returns = np.asarray(metrics['goal_returns'])
  # 16 first episodes cycle over the 8 goals: 2 each. A far goal's queued
  # episodes are always cut by the horizon, so it keeps exactly those 2.
  np.testing.assert_array_equal(tries[4:], 2)
  assert (tries[:4] > 2).all()
  np.testing.assert_array_equal(returns, [1] * 4 + [0] * 4)
  assert float(metrics['episodes']) * 2 == tries.sum()


def test_learning_progress_compares_each_goal_with_its_own_first_try():
  from mjx_scales import curriculum_training
  from mjx_scales.curricula import labels
  # [P=3 policy iterations, G=5 goals].
  hits = np.array([[1., 0., 0., 0., 0.],
                   [2., 1., 0., 0., 2.],
                   [0., 2., 2., 0., 2.]])
  tries = np.array([[2., 0., 0., 0., 0.],
                    [2., 2., 0., 0., 2.],
                    [0., 2., 2., 0., 2.]])
  before, after = curriculum_training.progress_returns(hits, tries)
  # Goal 0: 1/2 in its first iteration, 2/2 after. Goal 1 was first tried in
  # iteration 1 (1/2), then 2/2. Goal 2, tried once, and goal 3, never, have
  # no progress to measure. Goal 4, first tried in iteration 1 and mastered
  # there and after, made none: counting its "before" as 0 would call it
  # progress.
  np.testing.assert_array_equal(before, [0.5, 0.5, 1.0, 0.0, 1.0])
  np.testing.assert_array_equal(after, [1.0, 1.0, 1.0, 0.0, 1.0])
  np.testing.assert_array_equal(
      labels.learning_progress_labels(before, after, 0.1), [1., 1., 0., 0., 0.])
