"""goalGAIL on Fig. 4.2's robot tasks: the presets, their demonstrations and
expert relabelling on the block pusher's 4-D goal, one first iteration and
Fig. 4.6's discriminator map drawn from that run's folder."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from mjx_scales import discriminator, normalizer, replay
from train import configs, presets
from train.presets import her as her_presets

TASKS = {'block_pusher': 'b', 'fetch_pick_place': 'c', 'fetch_stack_two': 'd'}
METHODS = ('her', 'bc_her', 'gail', 'goalgail', 'bc', 'bc_no_relabel')


@pytest.mark.parametrize('task', sorted(TASKS))
def test_robot_presets_follow_chapter_4_5(task):
  horizon = envs.registry.get_config(task).episode_length
  for method in METHODS:
    name = f'{method}_{task}'
    cls = presets.PRESETS[name]
    config = cls()
    config.validate()
    training = config.training
    assert config.task == task, name
    assert 'ch.' in cls.thesis_ref, name
    # Each curve of Figs. 4.3-4.4 is its task's panel.
    assert f'4.{"4" if "bc" in method else "3"}{TASKS[task]}' in (
        cls.thesis_ref), (name, cls.thesis_ref)
    # "All the results use 20 demonstrations" (ch. 4.5).
    assert config.demos.num_demos == (0 if method == 'her' else 20), name
    # The task's own episode length, and a replay of 1e6 transitions.
    assert training.horizon == 0 and config.optimizer.bc.horizon == 0
    assert 1_000_000 <= training.replay_episodes * horizon < (
        1_000_000 + horizon)
    if config.optimizer.learner == 'ddpg':
      assert (training.updates_per_cycle, training.discriminator_updates) == (
          40, 20), name
    else:  # pure BC: 10 x 10k Adam steps, as in the four rooms
      steps = her_presets.bc_config(config, horizon).updates_per_iteration
      assert steps == training.cycles * training.updates_per_cycle
      assert steps * config.iterations == 100_000
  gg = presets.PRESETS[f'goalgail_{task}']()
  assert (gg.training.gail_weight == 0.1 and gg.discriminator.use_next_state
          and gg.training.future_p == 0.8)
  assert presets.PRESETS[f'gail_{task}']().training.future_p == 0.0
  assert presets.PRESETS[f'bc_her_{task}']().training.bc_weight == 1.0
  no_relabel = presets.PRESETS[f'bc_no_relabel_{task}']()
  assert not no_relabel.training.expert_relabel
  assert not no_relabel.optimizer.bc.expert_relabel
  assert presets.PRESETS[f'bc_{task}']().optimizer.bc.expert_relabel
  assert f'bc_her_q_filter_{task}' not in presets.PRESETS


@pytest.mark.parametrize('task', ['fetch_pick_place', 'fetch_stack_two'])
def test_fetch_goalgail_builds(task):
  config = presets.PRESETS[f'goalgail_{task}'](physics='c')
  exp = presets.build_experiment(config, f'goalgail_{task}')
  assert exp.num_iterations == config.iterations
  env = exp.acting.env
  # 50 cycles of 2 episodes of the task's own length.
  assert exp.env_steps_per_iteration == 50 * 2 * env.config.episode_length
  assert exp.acting.horizon == env.config.episode_length


def test_block_pusher_demos_succeed_and_relabel_the_4d_goal():
  config = presets.PRESETS['goalgail_block_pusher'](num_demos=6,
                                                     physics='c')
  env = envs.make('block_pusher', reward='indicator', physics='c')
  buffer = jax.jit(her_presets.make_demo_maker(config, env))(
      jax.random.PRNGKey(0))
  length = np.asarray(buffer.length)
  achieved = np.asarray(buffer.achieved)
  goals = np.asarray(buffer.goal)
  assert goals.shape == (6, 4) and achieved.shape[-1] == 4
  # The expert reaches every goal; the episode ends there (Eq. 3.1).
  last = achieved[np.arange(6), length - 1]
  np.testing.assert_array_equal(np.asarray(env.goal_reached(last, goals)), 1)
  assert np.all(length < env.config.episode_length)
  # Expert relabelling: each goal is a whole 4-D achieved goal (block xy,
  # then point xy) of a later step of its own demonstration.
  batch = replay.sample(buffer, jax.random.PRNGKey(1), 512, 1.0,
                        env.goal_reached, env.obs_with_goal)
  relabelled = np.asarray(batch.obs[:, -4:])
  stored = achieved[length[:, None] > np.arange(achieved.shape[1])]
  gap = np.abs(relabelled[:, None] - stored[None]).max(-1).min(-1)
  assert gap.max() < 1e-5
  np.testing.assert_array_equal(np.asarray(batch.next_obs[:, -4:]),
                                relabelled)
  # The point's part is not the block's: a 2-D goal written twice would be.
  assert np.mean(np.abs(relabelled[:, :2] - relabelled[:, 2:]).max(-1)
                 > 0.3) > 0.9
  # The reward is the indicator of the step's achieved goal reaching it.
  reward = np.asarray(batch.reward)
  assert set(np.unique(reward)) <= {0.0, 1.0} and 0 < reward.mean() < 1


def test_goalgail_block_pusher_first_iteration_and_discriminator_map(
    tmp_path):
  from tests.golden import harness
  from train import cli, evaluate
  from train.plots import pictures
  name = 'goalgail_block_pusher'
  run = tmp_path / 'run'
  code = cli.main([name, *harness.flags(harness.small_overrides(name)),
                   '--physics', 'c', '--iterations', '1', '--plot-every',
                   '0', '--run-dir', str(run)])
  assert code == 0
  (row,) = [json.loads(line) for line in
            (run / 'metrics.jsonl').read_text().splitlines() if line]
  assert row['iteration'] == 1 and 0.0 <= row['coverage'] <= 1.0
  for key in ('d_loss', 'd_expert', 'd_agent', 'critic_loss'):
    assert np.isfinite(row[key]), key
  np.testing.assert_allclose(row['gail_weight'], 0.1)
  # Fig. 4.6 from the run folder: the point's and the block's planes.
  out = tmp_path / 'plots'
  assert pictures.main([str(run), '--out', str(out)]) == 0
  (png,) = out.glob('discriminator_*.png')
  assert png.stat().st_size > 10_000
  _, exp, _, state = evaluate.load_acting(run, None, 0, 'draw')
  env = exp.acting.env
  point, block = pictures.discriminator_planes(env)
  goal = np.array([0.5, 0.5, -0.5, -0.5], np.float32)
  for plane in (point, block):
    xs, ys, log_d, start = pictures.discriminator_map(
        env, exp.config, state, goal, plane, resolution=24)
    assert log_d.shape == (24, 24)
    other = start[plane.other_index:plane.other_index + 2]
    grid = np.stack(np.meshgrid(xs, ys), -1)
    inside = np.abs(grid - other).max(-1) < plane.clearance
    # Blank where the bodies would overlap, D varies over the rest.
    assert inside.any() and np.all(np.isnan(log_d[inside]))
    assert np.all(np.isfinite(log_d[~inside]))
    assert np.std(log_d[~inside]) > 0
    # One cell by hand: that body at (xs[c], ys[r]), the rest at the start,
    # at rest, under `goal`; D reads (s, s' = s) normalised as in training.
    r, c = np.argwhere(~inside)[len(np.argwhere(~inside)) // 3]
    qpos = start.copy()
    qpos[plane.qpos_index:plane.qpos_index + 2] = xs[c], ys[r]
    task = env.make_start_tasks(jnp.asarray(qpos[None], jnp.float32),
                                goal=jnp.asarray(goal[None]))
    obs = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), 1),
                              task).obs
    obs = normalizer.normalize(state.params.obs_stats, obs)
    disc_config = her_presets.discriminator_config(exp.config)
    _, _, log_d_fn = discriminator.make_discriminator(
        discriminator.feature_size(env.observation_size, env.action_size,
                                   True), disc_config)
    by_hand = log_d_fn(state.discriminator.params,
                       jnp.concatenate([obs, obs], -1))
    np.testing.assert_allclose(log_d[r, c], float(by_hand[0]), rtol=1e-5,
                               atol=1e-6)
  # The sweep moves the body it names: point at qpos 0-1, block at 2-3.
  assert (point.qpos_index, block.qpos_index) == (0, 2)
  assert (point.goal_index, block.goal_index) == (2, 0)


def test_fig_4_4_relabelling_ablations_exist_on_every_task():
  for task in ('four_rooms', 'block_pusher', 'fetch_pick_place',
               'fetch_stack_two'):
    for method in ('bc_her', 'goalgail', 'bc'):
      with_relabel = presets.PRESETS[f'{method}_{task}']()
      without = presets.PRESETS[f'{method}_no_relabel_{task}']()
      assert (with_relabel.training.expert_relabel
              and not without.training.expert_relabel)
      # The ablation changes nothing else.
      assert configs.replace_keys(without, {'expert_relabel': True}) == (
          with_relabel), (method, task)


_SMALL_HER = dict(num_envs=2, horizon=20, cycles=2, updates_per_cycle=3,
                  batch_size=16, replay_episodes=8, num_eval_goals=8,
                  expert_batch=8, discriminator_updates=2)


@pytest.mark.parametrize('method', ['goalgail', 'bc'])
def test_fig_4_5_noise_levels_train_as_one_program(method):
  config = presets.PRESETS[f'{method}_noisy_expert_four_rooms'](**(
          _SMALL_HER if method == 'goalgail' else dict(
              updates_per_cycle=3, cycles=2, expert_batch=8,
              num_eval_goals=8)))
  levels = list(zip(config.demos.noise_sweep, config.demos.random_eps_sweep))
  assert levels[0] == (0.0, 0.0) and len(levels) == 4
  exp = presets.build_experiment(config)
  labels = her_presets.noise_sweep_labels(config)
  assert exp.task_metric == f'coverage/{labels[0]}'
  state = jax.jit(exp.init)(jax.random.PRNGKey(0))
  # Every level draws its demonstrations from the same key; the noisier
  # the expert, the further its actions from the clean expert's.
  actions = np.asarray(state.demos.action)
  assert actions.shape[0] == len(levels)
  gaps = [float(np.abs(actions[k] - actions[0]).mean())
          for k in range(len(levels))]
  assert gaps[0] == 0.0 and all(a < b for a, b in zip(gaps, gaps[1:]))
  _, metrics = jax.jit(exp.step)(state)
  for label in labels:
    assert 0.0 <= float(metrics[f'coverage/{label}']) <= 1.0
  with pytest.raises(ValueError, match='one entry per run'):
    configs.replace_keys(config, {'demo_random_eps_sweep': (0.0,)}).validate()
