"""The trainer contract (mjx_scales/trainer.py): a method's Trainer runs
without the launcher, and every preset's Experiment is built from one."""

import contextlib
import io
import math

import jax
import jax.numpy as jp
import numpy as np
import pytest

import envs
import tiny
from mjx_scales import curricula, curriculum_training, networks, ppo
from mjx_scales import trainer as trainer_lib
from mjx_scales import optimizers


def test_the_optimiser_contract_sits_beside_the_trainer():
  assert trainer_lib.PolicyOptimizer is optimizers.PolicyOptimizer
  assert trainer_lib.Trainer._fields == (
      'init', 'step', 'evaluate', 'env_steps_per_iteration', 'task_metric',
      'env_batch')


def test_a_goal_trainer_runs_in_a_notebook_without_the_launcher():
  """The point mass's Goal-GAN loop with uniform goals, from library pieces
  only: jit init and step, run 2 outer iterations, measure afresh."""
  env = envs.make('point_2d')
  nets = networks.ActorCritic(
      networks.gaussian_policy(env.observation_size, env.action_size,
                               (16, 16)),
      networks.value_net(env.observation_size, (16, 16)))
  low, high = env.goal_bounds()
  curriculum = curricula.make_uniform(
      lambda key, num: jax.random.uniform(key, (num, env.goal_size),
                                          minval=jp.asarray(low),
                                          maxval=jp.asarray(high)),
      num_goals=8)
  config = curriculum_training.CurriculumTrainingConfig(
      num_envs=8, horizon=20, policy_iterations=2, eval_every=1,
      bootstrap_points=8)
  trainer = curriculum_training.make_curriculum_trainer(
      env, nets, ppo.make_ppo(nets, ppo.PPOConfig(num_minibatches=2)),
      curriculum, config)
  assert isinstance(trainer, trainer_lib.Trainer)
  assert trainer.task_metric == 'coverage'
  # 2 policy iterations of 8 envs x 20 steps.
  assert trainer.env_steps_per_iteration == 2 * 8 * 20

  state = jax.jit(trainer.init)(jax.random.PRNGKey(0))
  step = jax.jit(trainer.step)
  for _ in range(2):
    state, metrics = step(state)
  value = float(metrics[trainer.task_metric])
  assert math.isfinite(value) and 0.0 <= value <= 1.0
  assert int(metrics['iteration']) == 2
  assert float(metrics['env_steps']) == 2 * trainer.env_steps_per_iteration
  assert float(state.env_steps) == 2 * trainer.env_steps_per_iteration

  per_point = jax.jit(trainer.evaluate, static_argnums=(2, 3))(
      state, jax.random.PRNGKey(1), 2, True)
  per_point = np.asarray(per_point)
  assert per_point.shape == (len(env.eval_goals()),)
  assert np.isfinite(per_point).all()
  assert ((per_point >= 0.0) & (per_point <= 1.0)).all()


def _registry():
  with contextlib.redirect_stdout(io.StringIO()):
    from train import presets  # pylint: disable=import-outside-toplevel
  return presets


def _family(config) -> str:
  from tests.golden import harness  # pylint: disable=import-outside-toplevel
  mro = [c.__name__ for c in type(config).__mro__]
  return next(base for base, _ in harness._FAMILIES if base in mro)  # pylint: disable=protected-access


def _check_exposes_a_trainer(exp) -> None:
  trainer = exp.trainer
  assert isinstance(trainer, trainer_lib.Trainer), exp.name
  assert callable(trainer.init) and callable(trainer.step), exp.name
  assert trainer.evaluate is None or callable(trainer.evaluate), exp.name
  assert isinstance(trainer.env_steps_per_iteration, int), exp.name
  assert trainer.env_steps_per_iteration >= 0, exp.name
  assert isinstance(trainer.task_metric, str) and trainer.task_metric
  # The Experiment's own fields are the Trainer's, not copies.
  assert exp.init is trainer.init and exp.step is trainer.step
  assert exp.evaluate is trainer.evaluate
  assert exp.env_steps_per_iteration == trainer.env_steps_per_iteration
  assert exp.task_metric == trainer.task_metric


# Building a preset makes its env's MjModel and, for some, draws test
# points in a small jitted program: 0.1 s (skills) to 15 s (the key and ring
# start tasks) each. Building all of them took 1 min 36 s in one run and
# 4.5 min in another (CPU, 2 cores shared with other work, 2026-12-21), so
# the default suite builds one preset per family and the slow suite every
# preset. Manager presets load a pretraining run's skills:
# the slow test makes one small run per skill source.
_ONE_PER_FAMILY = ('point_ppo', 'uniform_gmaze', 'her_four_rooms',
                   'bc_four_rooms', 'snn_swimmer', 'ppo_swimmer_gather',
                   'hippo_swimmer_gather', 'mb_perfect_peg')


@pytest.mark.parametrize('name', _ONE_PER_FAMILY)
def test_a_preset_of_each_family_is_built_from_a_trainer(name):
  presets = _registry()
  config = presets.PRESETS[name]()
  with contextlib.redirect_stdout(io.StringIO()):
    exp = presets.build_experiment(config, name)
  _check_exposes_a_trainer(exp)
  # Everything but skill pretraining (mutual information) evaluates afresh.
  assert (exp.evaluate is None) == (_family(config) == 'SkillExperiment')


@pytest.mark.slow
def test_every_preset_is_built_from_a_trainer(tmp_path):
  from tests.golden import harness  # pylint: disable=import-outside-toplevel
  presets = _registry()
  skill_runs = {}
  for name in sorted(presets.PRESETS):
    config = presets.PRESETS[name]()
    if _family(config) == 'HierExperiment':
      skill, flags = harness._skill_source(name)  # pylint: disable=protected-access
      key = (skill, tuple(flags))
      if key not in skill_runs:
        skill_runs[key] = tmp_path / f'skills_{len(skill_runs)}'
        harness._launch([skill, *harness.flags(harness.small_overrides(  # pylint: disable=protected-access
            skill)), *flags, '--iterations', '1', '--checkpoint-every',
                         '1', '--run-dir', str(skill_runs[key])])
      from train import configs  # pylint: disable=import-outside-toplevel
      config = configs.replace_keys(config, {'skill_run': str(skill_runs[key])})
    with contextlib.redirect_stdout(io.StringIO()):
      exp = presets.build_experiment(config, name)
    _check_exposes_a_trainer(exp)
    assert (exp.evaluate is None) == (_family(config) == 'SkillExperiment'), name


def test_a_hyperparameter_sweep_is_one_trainer_with_each_value_s_run():
  """sweep.over_values: the learning rates 1e-3 and 3e-2 in one vmapped
  program give each rate's own run (the same key), not one run twice."""
  from mjx_scales import sweep  # pylint: disable=import-outside-toplevel
  rates = jp.array([1e-3, 3e-2])
  swept = sweep.over_values(tiny.point_trainer, rates,
                            ('lr=1e-3', 'lr=3e-2'))
  assert swept.task_metric == 'coverage/lr=1e-3'
  assert swept.env_steps_per_iteration == 2 * 2 * 8 * 15
  state = jax.jit(swept.init)(jax.random.PRNGKey(0))
  step = jax.jit(swept.step)
  # Two iterations: the second runs from states the rates made differ.
  for _ in range(2):
    state, metrics = step(state)
  alone = {}
  for k, rate in enumerate((1e-3, 3e-2)):
    trainer = tiny.point_trainer(rate)
    single = jax.jit(trainer.init)(jax.random.PRNGKey(0))
    single_step = jax.jit(trainer.step)
    for _ in range(2):
      single, single_metrics = single_step(single)
    alone[k] = single_metrics
    # A traced rate rounds unlike a constant one, and 16 Adam steps
    # amplify it: the KL (a difference of log-probabilities) most.
    for name, rtol in (('value_loss', 1e-3), ('approx_kl', 5e-2),
                       ('coverage', 1e-6), ('env_steps', 0.0)):
      np.testing.assert_allclose(
          float(metrics[f'{name}/lr={("1e-3", "3e-2")[k]}']),
          float(single_metrics[name]), rtol=rtol, atol=1e-7, err_msg=name)
  # The two rates trained differently.
  assert float(alone[1]['approx_kl']) > 3 * float(alone[0]['approx_kl'])
  per_point = jax.jit(swept.evaluate, static_argnums=(2, 3))(
      state, jax.random.PRNGKey(1), 1, True)
  assert per_point.shape == (2 * len(envs.make('point_2d').eval_goals()),)
  with pytest.raises(ValueError, match='one distinct label per value'):
    sweep.over_values(tiny.point_trainer, rates, ('a',))
