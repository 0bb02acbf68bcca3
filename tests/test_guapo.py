"""Tests of GUAPO: the peg task, Eq. 4.4's region, the hybrid policy, the loop."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest

import envs
from envs import base, peg_insertion
from mjx_scales import guapo, networks, replay, sac
from train import presets
from train.presets import guapo as guapo_presets

GOAL = np.array([0.05, -0.03, peg_insertion.BOX_TOP])


@functools.cache
def _env(perception_std=0.03, physics='auto'):
  return envs.make('peg_insertion', perception_std=perception_std,
                   physics=physics)


def _task(env, goal=GOAL):
  return base.Task(goal=jp.asarray(goal, jp.float32),
                   qpos=jp.asarray(peg_insertion.START_TIP, jp.float32),
                   qvel=jp.zeros(3))


@functools.cache
def _scripted_rollout(steps=120):
  """The scripted insertion with a perfect estimate, in MJX."""
  env = _env(0.0, physics='mjx')

  @jax.jit
  def run(key):
    state = env.reset(key, _task(env))

    def body(s, _):
      action = env.insertion_action(env.obs_part(s.obs, 'tip'),
                                    env.obs_part(s.obs, 'estimate'))
      s = env.step(s, action)
      return s, (s.data.qpos, s.info['success'], s.obs)

    return jax.lax.scan(body, state, None, length=steps)[1]

  return jax.device_get(run(jax.random.PRNGKey(0)))


def test_scripted_insertion_succeeds_and_mjx_matches_mujoco_c():
  env = _env(0.0)
  qpos, success, obs = _scripted_rollout()
  first = int(np.argmax(success > 0))
  assert success.any() and 60 < first < 110, first  # 75 cm at 1 cm a step
  assert env.in_goal_set(qpos[first], GOAL)
  # Algorithm 8 plays on: the script keeps the peg in, earning every step.
  assert success[first:].all()
  # The same controls in MuJoCo C, through the contact with the hole.
  m = env.mj_model
  d = mujoco.MjData(m)
  d.qpos[:] = peg_insertion.START_TIP
  d.mocap_pos[0] = GOAL - np.array([0, 0, peg_insertion.BOX_TOP])
  mujoco.mj_forward(m, d)
  worst = 0.0
  for t in range(len(qpos)):
    tip = d.qpos.copy()
    action = np.asarray(env.insertion_action(jp.asarray(tip),
                                             jp.asarray(GOAL)))
    d.ctrl[:] = np.clip(tip + env.config.max_step * action,
                        m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])
    for _ in range(env.config.n_substeps):
      mujoco.mj_step(m, d)
    worst = max(worst, np.abs(d.qpos - qpos[t]).max())
  assert worst < 1e-4, worst


def test_depth_sensor_sees_the_hole_below_the_peg():
  env = _env(0.0)
  qpos, success, obs = _scripted_rollout()
  first = int(np.argmax(success > 0))
  n = env.config.depth_grid
  # Hovering above the hole (before the descent): the rays over the hole
  # read deeper than those over the box top.
  hover = int(np.argmax(np.abs(qpos[:, :2] - GOAL[:2]).max(-1) < 0.003))
  depth = env.obs_part(obs[hover], 'depth').reshape(n, n)
  centre = depth[n // 2, n // 2]
  assert centre > depth[0, 0] + 0.05
  np.testing.assert_allclose(depth[0, 0], qpos[hover, 2] - GOAL[2],
                             atol=1e-4)
  # Inserted: the walls are above the tip (negative), the table below.
  inside = env.obs_part(obs[first], 'depth').reshape(n, n)
  assert inside[0, 0] < 0 and inside[n // 2, n // 2] > 0


def test_perception_estimate_is_noisy_only_horizontally():
  env = _env(0.03)
  keys = jax.random.split(jax.random.PRNGKey(3), 400)
  states = jax.jit(jax.vmap(lambda k: env.reset(k, _task(env))))(keys)
  estimate = np.asarray(env.obs_part(states.obs, 'estimate'))
  error = estimate - GOAL
  np.testing.assert_allclose(error[:, 2], 0.0, atol=1e-6)
  np.testing.assert_allclose(error[:, :2].std(0), 0.03, rtol=0.15)
  assert np.abs(error[:, :2].mean(0)).max() < 0.006
  # The box follows the goal (mocap), its top at the opening.
  np.testing.assert_allclose(np.asarray(states.data.mocap_pos[0, 0]),
                             GOAL - [0, 0, peg_insertion.BOX_TOP], atol=1e-6)


# ------------------------------------------------------- Eq. 4.4 and Eq. 4.5

def test_membership_probability_is_eq_4_4():
  region = guapo.Region(radius=0.03, height=0.04, depth=0.1)
  rng = np.random.default_rng(0)
  hypotheses = rng.normal(size=(64, 3)) * [0.03, 0.03, 0.0] + GOAL
  points = GOAL + rng.uniform(-0.1, 0.1, size=(50, 3))
  p = np.asarray(guapo.membership_probability(
      region, jp.asarray(points), jp.asarray(hypotheses)[None]))
  horizontal = np.linalg.norm(points[:, None, :2] - hypotheses[None, :, :2],
                              axis=-1)
  dz = points[:, None, 2] - hypotheses[None, :, 2]
  inside = (horizontal <= 0.03) & (dz <= 0.04) & (dz >= -0.1)
  np.testing.assert_allclose(p, inside.mean(-1), atol=1e-6)
  assert 0 < p.max() and p.min() == 0
  # One certain hypothesis: the indicator of S_u itself.
  certain = np.asarray(guapo.membership_probability(
      region, jp.asarray(points), jp.asarray(GOAL)[None, None]))
  np.testing.assert_array_equal(certain, guapo.region_contains(
      region, jp.asarray(points), jp.asarray(GOAL)))


def _policy_setup(method, **overrides):
  env = _env(0.03)
  config = presets.PRESETS['guapo_peg'](method=method, hidden=(8,),
                                        horizon=10, **overrides)
  training = config.training
  task = guapo_presets.guapo_task(env, config)
  size = guapo.rl_input_size(task, env.observation_size, training)
  nets = sac.SACNets(sac.tanh_gaussian_policy(size, 3, (8,)),
                     networks.q_network(size, 3, (8,)))
  params = sac.init_params(nets, size, jax.random.PRNGKey(0))
  return env, task, nets, params, training


@pytest.mark.parametrize('method', guapo.METHODS)
def test_hybrid_policy_switches_on_the_estimated_region(method):
  env, task, nets, params, training = _policy_setup(method)
  policy, rl_input = guapo.make_policy(task, nets, training,
                                       deterministic=True)
  # Two robots: one far from the estimate, one just above it.
  obs = np.zeros((2, env.observation_size), np.float32)
  tips = np.array([peg_insertion.START_TIP, GOAL + [0.005, 0, 0.02]])
  obs[:, env.obs_slices['tip']] = tips
  obs[:, env.obs_slices['estimate']] = GOAL
  obs = jp.asarray(obs)
  belief = guapo.Belief(jp.zeros(2, bool), jp.zeros((2, 3)))
  action, _, extras = policy.step((params, belief), (), obs,
                                  jax.random.PRNGKey(1))
  inside = np.asarray(extras['in_estimated_region'])
  np.testing.assert_array_equal(inside, [0, 1])
  rl = np.asarray(sac.act(nets, params, rl_input(obs), None, True))
  approach = np.asarray(env.approach_action(tips, GOAL, 0.03))
  script = np.asarray(env.insertion_action(jp.asarray(tips),
                                           jp.asarray(GOAL)))
  expected = {'guapo': np.where(inside[:, None] > 0, rl, approach),
              'sac': rl, 'residual': np.clip(script + rl, -1, 1),
              'model_based': script}[method]
  np.testing.assert_allclose(np.asarray(action), expected, atol=1e-6)
  # GUAPO's pi_RL sees only the wrist sensor and the velocity.
  local = 3 + env.config.depth_grid ** 2
  assert rl_input(obs).shape[-1] == local + (3 if method in ('sac',
                                                             'residual')
                                             else 0)


def test_mb_rand_noise_is_part_of_the_policy_in_trials_too():
  env, task, nets, params, training = _policy_setup('model_based',
                                                    model_based_noise=1.0)
  policy, _ = guapo.make_policy(task, nets, training, deterministic=True)
  obs = np.zeros((64, env.observation_size), np.float32)
  obs[:, env.obs_slices['tip']] = peg_insertion.START_TIP
  obs[:, env.obs_slices['estimate']] = GOAL
  belief = guapo.Belief(jp.zeros(64, bool), jp.zeros((64, 3)))
  action = np.asarray(policy.step((params, belief), (), jp.asarray(obs),
                                  jax.random.PRNGKey(0))[0])
  script = np.asarray(env.insertion_action(
      jp.asarray(obs[:, env.obs_slices['tip']]), jp.asarray(GOAL)))
  assert np.abs(action - script).mean() > 0.2
  assert np.abs(action).max() <= 1.0


def test_a_located_goal_replaces_the_estimate_and_its_uncertainty():
  env, task, nets, params, training = _policy_setup('guapo')
  policy, _ = guapo.make_policy(task, nets, training, deterministic=True)
  obs = np.zeros((1, env.observation_size), np.float32)
  # 4.5 cm beside the estimate: inside hat S_u while the goal is uncertain,
  # outside S_u of the located goal.
  obs[0, env.obs_slices['tip']] = GOAL + [0.045, 0, 0.02]
  obs[0, env.obs_slices['estimate']] = GOAL
  unsure = guapo.Belief(jp.zeros(1, bool), jp.zeros((1, 3)))
  sure = guapo.Belief(jp.ones(1, bool), jp.asarray(GOAL[None], jp.float32))
  outs = [np.asarray(policy.step((params, b), (), jp.asarray(obs),
                                 jax.random.PRNGKey(0))[2][
                                     'in_estimated_region'])
          for b in (unsure, sure)]
  assert outs[0][0] == 1 and outs[1][0] == 0


# ------------------------------------------------------------------ replay

def test_transition_ring_writes_masked_rows_in_order_and_wraps():
  buf = replay.init_transitions(5, 2, 1)
  rows = lambda v: replay.Transitions(
      obs=jp.stack([v, v], -1), action=v[:, None], reward=v,
      next_obs=jp.stack([v, v], -1), terminal=0 * v)
  buf = replay.add_transitions(buf, rows(jp.arange(1.0, 5.0)),
                               jp.array([1, 0, 1, 1]))
  np.testing.assert_array_equal(buf.data.reward, [1, 3, 4, 0, 0])
  assert int(buf.size) == 3 and int(buf.cursor) == 3
  buf = replay.add_transitions(buf, rows(jp.arange(5.0, 9.0)),
                               jp.ones(4))
  np.testing.assert_array_equal(buf.data.reward, [7, 8, 4, 5, 6])
  assert int(buf.size) == 5 and int(buf.cursor) == 2
  drawn = replay.sample_transitions(buf, jax.random.PRNGKey(0), 200)
  assert set(np.asarray(drawn.reward).tolist()) == {4, 5, 6, 7, 8}
  with pytest.raises(ValueError, match='adding 6'):
    replay.add_transitions(buf, rows(jp.arange(6.0)), jp.ones(6))


# ------------------------------------------------------------- the loop

_TINY = dict(iterations=2, num_envs=2, horizon=40, updates_per_iteration=3,
             batch_size=16, replay_capacity=200, hidden=(16,),
             eval_episodes=1)


def test_guapo_iteration_compiles_once_and_learns_from_every_transition():
  from mjx_scales import sweep
  exp = presets.build_experiment(presets.PRESETS['guapo_peg'](**_TINY),
                                 'guapo_peg')
  keys = jax.random.split(jax.random.PRNGKey(0), 2)
  state = jax.jit(sweep.vmap(exp.init))(keys)
  shapes = jax.tree.map(lambda x: (x.shape, x.dtype), state)
  step = jax.jit(sweep.vmap(exp.step))
  state, metrics = step(state)
  state, metrics = step(state)
  assert step._cache_size() == 1
  assert jax.tree.map(lambda x: (x.shape, x.dtype), state) == shapes
  # Two robots x 40 steps x 2 iterations, MB and RL steps alike (episodes
  # run their whole length).
  np.testing.assert_array_equal(metrics['replay_size'], [160, 160])
  np.testing.assert_array_equal(metrics['env_steps'], [160, 160])
  for key in ('success', 'steps', 'critic_loss', 'q_mean', 'rl_fraction'):
    assert np.isfinite(np.asarray(metrics[key])).all(), key
  # Each seed draws its own holes.
  goals = np.asarray(state.goals)
  assert not np.allclose(goals[0], goals[1])
  assert (np.abs(goals[..., :2]) <= peg_insertion.GOAL_HALF_RANGE).all()


def test_the_reward_localises_the_goal_for_later_episodes():
  # A region too small to enter and an approach into the hole: pi_MB
  # inserts the peg by itself, and the reward reveals the hole.
  config = presets.PRESETS['guapo_peg'](
      **dict(_TINY, horizon=120, replay_capacity=300), region_radius=1e-4, region_height=0.0,
      approach_height=-0.05, perception_std=0.0)
  exp = presets.build_experiment(config, 'guapo_peg')
  state = jax.jit(exp.init)(jax.random.PRNGKey(0))
  assert not np.asarray(state.belief.localized).any()
  state, metrics = jax.jit(exp.step)(state)
  assert float(metrics['train_success']) == 1.0
  assert np.asarray(state.belief.localized).all()
  located = np.asarray(state.belief.located)
  goals = np.asarray(state.goals)
  assert np.abs(located[:, :2] - goals[:, :2]).max() < peg_insertion.HOLE_HALF
  np.testing.assert_allclose(located[:, 2], goals[:, 2], atol=1e-6)


def test_scripted_baselines_follow_table_4_1_in_order():
  # Perfect perception inserts every time; DOPE-like noise mostly misses.
  results = {}
  for name in ('mb_perfect_peg', 'mb_dope_peg'):
    config = presets.PRESETS[name](num_envs=4, horizon=150,
                                    eval_episodes=2)
    exp = presets.build_experiment(config, name)
    state = jax.jit(exp.init)(jax.random.PRNGKey(0))
    results[name] = float(state.last_eval['success'])
  assert results['mb_perfect_peg'] == 1.0
  assert results['mb_dope_peg'] < 0.5


def test_bad_guapo_configs_fail_in_one_line_before_building():
  with pytest.raises(ValueError, match='unknown GUAPO method'):
    presets.PRESETS['guapo_peg'](method='ppo').validate()
  with pytest.raises(ValueError, match='replay_capacity'):
    presets.PRESETS['guapo_peg'](replay_capacity=100).validate()
  with pytest.raises(ValueError, match='threshold'):
    presets.PRESETS['guapo_peg'](threshold=1.0).validate()


def test_table_4_1_reads_the_last_trials_of_each_run(tmp_path):
  import json
  from train.tables import guapo_table
  run = tmp_path / 'run'
  run.mkdir()
  (run / 'config.json').write_text(json.dumps({'preset': 'guapo_peg',
                                               'config': {}}))
  rows = [dict(iteration=i, seed=s, eval_iteration=i, success=v,
               steps=90.0 + s, in_region=1.0, in_estimated_region=1.0,
               localized=v) for i, v in ((1, 0.0), (2, 1.0)) for s in (0, 1)]
  (run / 'metrics.jsonl').write_text(
      '\n'.join(json.dumps(r) for r in rows) + '\n')
  text = guapo_table.table([str(run)])
  assert 'guapo_peg (it 2, 2 seeds)' in text
  assert '| success rate | 1 |' in text
  assert '| steps to insert | 90.5 |' in text
  empty = tmp_path / 'empty'
  empty.mkdir()
  (empty / 'config.json').write_text('{}')
  (empty / 'metrics.jsonl').write_text('')
  with pytest.raises(ValueError, match='no metrics yet'):
    guapo_table.table([str(empty)])


def test_presets_keep_the_thesis_values():
  # Ch. 4.7: 20 Hz, episodes of 1000 steps, a start about 75 cm from the
  # goal, DOPE's 2.5-3.5 cm error; Table 4.1's Perfect baselines see no
  # error and the MB-Rand ones add random actions.
  config = envs.get_config('peg_insertion')
  assert config.ctrl_dt == 0.05 and config.episode_length == 1000
  start = np.asarray(peg_insertion.START_TIP)
  assert abs(np.linalg.norm(start - [0, 0, peg_insertion.BOX_TOP]) - 0.75) < 0.01
  guapo_peg = presets.PRESETS['guapo_peg']()
  assert 0.025 <= guapo_peg.env.perception_std <= 0.035
  assert guapo_peg.training.method == 'guapo' and guapo_peg.training.close_loop
  for name, std, noise in (('mb_perfect_peg', 0.0, 0.0),
                           ('mb_dope_peg', 0.03, 0.0),
                           ('mb_rand_perfect_peg', 0.0, 1.0),
                           ('mb_rand_dope_peg', 0.03, 1.0)):
    cfg = presets.PRESETS[name]()
    assert (cfg.training.method, cfg.env.perception_std,
            cfg.training.model_based_noise) == ('model_based', std, noise), name
  assert not presets.PRESETS['guapo_open_loop_peg']().training.close_loop
  assert presets.PRESETS['sac_peg']().training.method == 'sac'
  assert presets.PRESETS['residual_peg']().training.method == 'residual'
