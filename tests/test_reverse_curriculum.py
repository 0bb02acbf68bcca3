"""Reverse curriculum (Algorithm 5, Procedure 6): SampleNearby, select, replay,
and the start-conditioned outer iteration as one compiled program."""

import functools

import jax
import jax.numpy as jp
import numpy as np
import pytest

import envs
from envs import point_maze
from mjx_scales import curricula, sweep
from mjx_scales.curricula import brownian
from train import presets, runner
from train.plots import start_plots
from train.presets import goal as goal_presets

import tiny


@functools.lru_cache(maxsize=None)
def _gmaze():
  return envs.make('point_g_maze')


def _seeds(env, rows, num=8):
  seeds = jp.zeros((num, 2)).at[:len(rows)].set(jp.asarray(rows))
  valid = jp.zeros((num,), bool).at[:len(rows)].set(True)
  return seeds, valid


def test_sample_nearby_keeps_only_feasible_states_near_valid_seeds():
  env = _gmaze()
  nearby = jax.jit(brownian.make_sample_nearby(
      env, horizon=20, num_rollouts=40, rounds=4), static_argnums=3)
  goal = np.asarray(env.goal_state_qpos())
  # Only the goal state is a valid seed; the invalid row sits far away.
  seeds, valid = _seeds(env, [goal])
  seeds = seeds.at[1].set(jp.array([-4.0, 4.0]))
  starts, ok = nearby(jax.random.PRNGKey(0), seeds, valid, 100)
  starts = np.asarray(starts)
  assert starts.shape == (100, 2) and bool(np.all(ok))
  assert np.asarray(env.maze.is_free(starts, 0.09)).all()
  # Actions are clipped to [-1, 1], i.e. at most max_speed * ctrl_dt per axis
  # per step; 4 chained waves of 20 steps bound how far a state can get.
  reach = 4 * 20 * env.config.max_speed * env.config.ctrl_dt * np.sqrt(2)
  assert np.linalg.norm(starts - goal, axis=1).max() <= reach + 1e-3
  assert np.linalg.norm(starts - goal, axis=1).max() > 0.05  # it moved
  # Distinct subsample while the pool is big enough.
  assert len(np.unique(starts.round(6), axis=0)) == 100
  again, _ = nearby(jax.random.PRNGKey(0), seeds, valid, 100)
  np.testing.assert_array_equal(starts, np.asarray(again))


def test_sample_nearby_cuts_rollouts_that_leave_the_start_region():

  class HalfMaze(point_maze.PointMaze):

    def brownian_ok(self, data):
      return data.qpos[1] > 3.9

  env = HalfMaze(layout='g_maze', goal_half=7.0, goal_center=(0.0, 0.0))
  nearby = brownian.make_sample_nearby(env, horizon=30, num_rollouts=32,
                                       rounds=2)
  seeds, valid = _seeds(env, [env.goal_state_qpos()])
  starts, ok = jax.jit(nearby, static_argnums=3)(
      jax.random.PRNGKey(3), seeds, valid, 200)
  assert bool(np.all(ok))
  assert (np.asarray(starts)[:, 1] > 3.9 - 1e-6).all()


def test_no_valid_seed_gives_invalid_starts():
  env = _gmaze()
  nearby = brownian.make_sample_nearby(env, horizon=5, num_rollouts=4,
                                       rounds=2)
  seeds = jp.zeros((4, 2))
  _, ok = nearby(jax.random.PRNGKey(0), seeds, jp.zeros((4,), bool), 10)
  assert not np.asarray(ok).any()


def _fake_nearby(key, seeds, seed_valid, num_out):
  """Returns the valid seeds, cycled: makes select's effect observable."""
  del key
  order = jp.argsort(~seed_valid)
  count = jp.maximum(jp.sum(seed_valid.astype(jp.int32)), 1)
  rows = order[jp.arange(num_out) % count]
  return seeds[rows], seed_valid[rows]


def test_select_good_starts_seed_the_next_expansion_and_fill_the_replay():
  cur = brownian.make_brownian(_fake_nearby, num_new=4, num_old=2,
                               replay_capacity=16)
  goal = jp.array([4.0, 4.0])
  state = cur.init(jax.random.PRNGKey(0), jp.broadcast_to(goal, (3, 2)))
  starts, state = cur.propose(state, jax.random.PRNGKey(1))
  assert starts.shape == (6, 2)
  np.testing.assert_allclose(starts, np.broadcast_to(goal, (6, 2)))
  starts = jp.arange(12.0).reshape(6, 2)
  returns = jp.array([0.0, 0.5, 1.0, 0.2, 0.05, 0.95])
  state, metrics = cur.update(state, jax.random.PRNGKey(2), starts,
                            curricula.Feedback(returns))
  good = np.array([False, True, False, True, False, False])
  np.testing.assert_array_equal(np.asarray(state.seed_valid), good)
  assert float(metrics['frac_good_new']) == pytest.approx(0.5)
  assert float(metrics['frac_good_old']) == 0.0
  # The goal state plus the two good starts.
  assert int(state.replay.size) == 3
  new, _ = cur.propose(state, jax.random.PRNGKey(3))
  expected = {tuple(r) for r in np.asarray(starts)[good]}
  assert {tuple(r) for r in np.asarray(new[:4])} == expected
  assert int(state.escape_level) == 0
  # Nothing good, mostly mastered: expand the mastered ones, escaping.
  state2, metrics = cur.update(state, jax.random.PRNGKey(4), starts,
                               curricula.Feedback(
                                   jp.array([1.0, 0.0, 0.0, 1.0, 0.0, 0.95])))
  np.testing.assert_array_equal(np.asarray(state2.seed_valid),
                                [True, False, False, True, False, True])
  assert float(metrics['escape']) == 1.0
  assert int(state2.escape_level) == 0  # no longer expansion configured
  # Nothing good, mostly out of reach: reseed from the replay of old goods.
  state3, metrics3 = cur.update(state, jax.random.PRNGKey(5), starts,
                                curricula.Feedback(jp.zeros(6)))
  assert float(metrics3['escape']) == 0.0
  assert bool(np.all(state3.seed_valid))
  stored = {tuple(r) for r in np.asarray(state.replay.goals[:3])}
  assert {tuple(r) for r in np.asarray(state3.seeds)} <= stored


def test_escape_climbs_to_longer_expansions_and_resets():
  def constant(value):
    def nearby(key, seeds, seed_valid, num_out):
      del key, seeds, seed_valid
      return jp.full((num_out, 2), value), jp.ones((num_out,), bool)
    return nearby

  cur = brownian.make_brownian(_fake_nearby,
                               escape_nearby=(constant(9.0), constant(99.0)),
                               num_new=4, num_old=2)
  propose = jax.jit(cur.propose)
  state = cur.init(jax.random.PRNGKey(0), jp.zeros((1, 2)))
  firsts = []
  for returns in (jp.ones(6), jp.ones(6), jp.ones(6), jp.full(6, 0.5)):
    state, _ = cur.update(state, jax.random.PRNGKey(1), jp.ones((6, 2)),
                          curricula.Feedback(returns))
    new, _ = propose(state, jax.random.PRNGKey(2))
    firsts.append(float(new[0, 0]))
  # All mastered three times: 10 T_B, then 100 T_B (capped); a good start
  # brings back plain SampleNearby.
  assert firsts == [9.0, 99.0, 99.0, 1.0]
  # In a named seed sweep, each seed still gets its own level's expansion.
  levels = [state.replace(escape_level=jp.array(k, jp.int32))
            for k in (2, 0)]
  stacked = jax.tree.map(lambda *x: jp.stack(x), *levels)
  new, _ = jax.jit(sweep.vmap(cur.propose))(
      stacked, jax.random.split(jax.random.PRNGKey(2), 2))
  assert new[:, 0, 0].tolist() == [99.0, 1.0]


def test_brownian_from_all_starts_selects_everything():
  cur = brownian.make_brownian(_fake_nearby, num_new=4, num_old=2,
                               select='all')
  state = cur.init(jax.random.PRNGKey(0), jp.zeros((1, 2)))
  starts = jp.arange(12.0).reshape(6, 2)
  state, metrics = cur.update(state, jax.random.PRNGKey(2), starts,
                              curricula.Feedback(
                                  jp.array([0.0, 0.5, 1.0, 0.2, 0.05, 0.95])))
  assert bool(np.all(state.seed_valid))
  assert float(metrics['frac_good_new']) == pytest.approx(0.5)
  with pytest.raises(ValueError, match='select'):
    brownian.make_brownian(_fake_nearby, select='best')


_TINY = dict(tiny.BROWNIAN_GMAZE, iterations=2)


def test_start_sweep_compiles_once_and_plots(tmp_path):
  # No escape expansions (test_escape_climbs_to_longer_expansions_and_resets
  # covers them). The launcher's programs, as the evaluate and benchmark
  # tests compile them.
  config = presets.PRESETS['brownian_gmaze'](**_TINY)
  exp = presets.build_experiment(config, 'brownian_gmaze')
  assert exp.task_metric == 'success_rho0'
  init, step = runner.programs(exp, tiny.SEEDS)
  keys = jax.random.split(jax.random.PRNGKey(0), tiny.SEEDS)
  state = jax.jit(init)(keys)
  shapes = jax.tree.map(lambda x: (x.shape, x.dtype), state)
  step = jax.jit(step)
  history = []
  for _ in range(2):
    state, metrics = step(state)
    history.append({k: float(v[0]) for k, v in metrics.items()
                    if np.ndim(v) == 1})
  assert step._cache_size() == 1
  assert jax.tree.map(lambda x: (x.shape, x.dtype), state) == shapes
  # Start presets train on raw observations (normalize_obs=False).
  stats = state.params.obs_stats  # [seeds, ...]: still the identity.
  np.testing.assert_array_equal(stats.mean, 0.0)
  np.testing.assert_array_equal(stats.m2, 1.0)
  np.testing.assert_array_equal(stats.count, 1.0)
  starts = np.asarray(metrics['starts'])
  assert starts.shape == (2, 24, 2)
  env = goal_presets.make_env(config)
  assert np.asarray(env.maze.is_free(starts.reshape(-1, 2), 0.09)).all()
  for key in ('success_rho0', 'curriculum/frac_good_new',
              'curriculum/replay_size'):
    assert np.isfinite(np.asarray(metrics[key])).all(), key
  # One seed's arrays, as the launcher hands them over per seed.
  # The launcher reads and drops the finiteness flags before plotting.
  exp.plot(str(tmp_path), history, {k: np.asarray(v)[0] for k, v in
                                    metrics.items() if k != runner.FINITE})
  names = {p.name for p in tmp_path.iterdir()}
  assert {'success_rho0.png', 'good_starts.png', 'starts_00002.png',
          'rho0_00002.png'} <= names


# Each compiles a whole outer iteration (about a minute on 2 cores); the
# Brownian sweep above covers the start-space trainer by default.
@pytest.mark.slow
@pytest.mark.parametrize('method', ['uniform', 'oracle'])
def test_start_baselines_step(method):
  name = f'{method}_gmaze'
  config = presets.PRESETS[name](**_TINY, oracle_candidates=48)
  exp = presets.build_experiment(config, name)
  state = jax.jit(exp.init)(jax.random.PRNGKey(1))
  state, metrics = jax.jit(exp.step)(state)
  starts = np.asarray(metrics['starts'])
  assert np.asarray(goal_presets.make_env(config).maze.is_free(starts, 0.09)).all()
  assert np.isfinite(float(metrics['success_rho0']))


def test_start_presets_follow_appendix_a4():
  config = presets.PRESETS['brownian_gmaze']()
  curriculum = config.curriculum
  assert (curriculum.num_new_starts, curriculum.num_old_starts) == (200, 100)
  assert curriculum.brownian_horizon * curriculum.brownian_rollouts == 10000
  assert curriculum.brownian_horizon == 50 and curriculum.brownian_std == 1.0
  assert (curriculum.r_min, curriculum.r_max, config.training.gamma) == (
      0.1, 0.9, 0.998)
  assert config.networks.hidden == (64, 64)
  assert config.networks.value_hidden == (32, 32)
  assert config.optimizer.trpo.max_kl == 0.01
  assert config.optimizer.algo == 'trpo'
  assert presets.PRESETS['brownian_all_gmaze']().curriculum.method == (
      'brownian_all')
  env = envs.make('point_g_maze')
  np.testing.assert_allclose(env.default_goal(), [4.0, 4.0])
  assert env.goal_eps == 0.3 and env.config.episode_length == 500
  ant = envs.make('ant_maze_rc')
  np.testing.assert_allclose(ant.default_goal(), [0.0, 4.0])
  assert ant.goal_eps == 0.5 and ant.config.episode_length == 2000


def test_start_config_errors_are_one_line():
  with pytest.raises(ValueError, match='every start gets an episode'):
    presets.build_experiment(
        presets.PRESETS['brownian_gmaze'](num_envs=10, policy_iterations=1),
        'x')
  with pytest.raises(ValueError, match='multiple of'):
    presets.PRESETS['brownian_gmaze'](brownian_rounds=3).validate()


def test_goal_plots_draw_maze_walls(tmp_path):
  # Regression: maze walls are an array property, not a method.
  env = _gmaze()
  start_plots.plot_starts(str(tmp_path / 's.png'), env,
                          np.zeros((3, 2)), np.array([0.0, 0.5, 1.0]),
                          np.array([4.0, 4.0]), 1)
  assert (tmp_path / 's.png').stat().st_size > 0


@pytest.mark.slow
@pytest.mark.parametrize('name', ['self_play_gmaze', 'self_play_point2d'])
def test_self_play_presets_step(name):
  # Alice's PPO inside the outer iteration: minutes to compile on 2 cores.
  overrides = dict(_TINY) if 'gmaze' in name else dict(
      iterations=2, num_envs=16, num_goals=32, num_new_goals=32,
      policy_iterations=2,
      eval_every=1, horizon=60)
  exp = presets.build_experiment(
      presets.PRESETS[name](**overrides, alice_horizon=20), name)
  state = jax.jit(exp.init)(jax.random.PRNGKey(1))
  state, metrics = jax.jit(exp.step)(state)
  assert np.isfinite(float(metrics[exp.task_metric]))
  assert np.isfinite(float(metrics['curriculum/alice/reward']))
  assert 0.0 <= float(metrics['curriculum/alice/t_bob']) <= 60.0
