"""Tests of hindsight replay and DDPG: relabelling, the replay ring, targets."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
import tolerances
from mjx_scales import ddpg, networks, normalizer, replay


def _reset_obs(env, goal, qpos, qvel):
  task = envs.Task(goal=goal, qpos=qpos, qvel=qvel)
  return jax.jit(env.reset)(jax.random.PRNGKey(0), task).obs


@pytest.mark.parametrize('name', ['point_2d', 'point_four_rooms', 'ant_free',
                                  'arm_key'])
def test_obs_with_goal_is_the_observation_under_that_goal(name):
  env = envs.make(name)
  key_a, key_b, key_s = jax.random.split(jax.random.PRNGKey(1), 3)
  goal_a = env.sample_goals(key_a, 1)[0]
  # Any goal will do (the arm's tasks all share one).
  goal_b = goal_a + jax.random.uniform(key_b, goal_a.shape, minval=0.1,
                                       maxval=0.5)
  qpos, qvel = env.sample_start(key_s)
  # A moving start, so velocity-dependent entries are not trivially zero.
  qvel = qvel + 0.3
  obs_a = _reset_obs(env, goal_a, qpos, qvel)
  obs_b = _reset_obs(env, goal_b, qpos, qvel)
  assert not np.allclose(obs_a, obs_b)
  np.testing.assert_allclose(env.obs_with_goal(obs_a, goal_b), obs_b,
                             atol=1e-5)
  # Batched, as the replay calls it.
  both = env.obs_with_goal(jnp.stack([obs_a, obs_b]),
                           jnp.stack([goal_b, goal_a]))
  np.testing.assert_allclose(both, jnp.stack([obs_b, obs_a]), atol=1e-5)


def test_goal_reached_is_the_env_success_test():
  env = envs.make('point_2d')
  goal = jnp.array([1.0, 0.5])
  eps = env.goal_eps
  achieved = jnp.array([[1.0 + 0.99 * eps, 0.5], [1.0 + 1.01 * eps, 0.5],
                        [1.0, 0.5]])
  np.testing.assert_array_equal(env.goal_reached(achieved, goal), [1, 0, 1])


def _line_buffer(capacity=4, horizon=6, lengths=(6, 3)):
  """Episodes on a 1-D line: achieved[e, t] = 10 e + t + 1 (all distinct);
  obs = [t, goal], so relabelling is visible in the last entry."""
  buffer = replay.init(capacity, horizon, 2, 1, 1)
  num = len(lengths)
  t = jnp.arange(horizon, dtype=jnp.float32)
  achieved = (10.0 * jnp.arange(num)[:, None] + t[None] + 1.0)[..., None]
  goal = jnp.full((num, 1), -100.0)
  obs = jnp.stack([jnp.broadcast_to(t, (num, horizon)),
                   jnp.broadcast_to(goal, (num, horizon))], -1)
  next_obs = obs.at[..., 0].add(1.0)
  action = jnp.ones((num, horizon, 1))
  return replay.add(buffer, obs, action, next_obs, achieved, goal,
                    jnp.asarray(lengths, jnp.int32))


def _relabel(obs, goal):
  return jnp.concatenate([obs[..., :-1], goal], -1)


def _reached(achieved, goal):
  return (jnp.abs(achieved - goal)[..., 0] < 0.5).astype(jnp.float32)


def test_replay_ring_overwrites_the_oldest_episodes():
  buffer = _line_buffer(capacity=3, lengths=(6, 3))
  assert int(buffer.num_episodes) == 2 and int(buffer.cursor) == 2
  more = replay.add(buffer, buffer.obs[:2] + 1000.0, buffer.action[:2],
                    buffer.next_obs[:2], buffer.achieved[:2],
                    buffer.goal[:2], jnp.array([2, 5], jnp.int32))
  # Slot 2 was free, then slot 0 (the oldest) is overwritten.
  np.testing.assert_array_equal(more.length, [5, 3, 2])
  assert int(more.cursor) == 1
  np.testing.assert_allclose(more.obs[2], buffer.obs[0] + 1000.0)
  np.testing.assert_allclose(more.obs[0], buffer.obs[1] + 1000.0)
  np.testing.assert_allclose(more.obs[1], buffer.obs[1])
  with pytest.raises(ValueError, match='adding 4 episodes'):
    replay.add(buffer, *(jnp.zeros((4,) + x.shape[1:]) for x in (
        buffer.obs, buffer.action, buffer.next_obs, buffer.achieved,
        buffer.goal)), jnp.ones((4,), jnp.int32))


def test_her_sample_without_relabelling_keeps_goals_and_valid_steps():
  buffer = _line_buffer()
  batch = replay.sample(buffer, jax.random.PRNGKey(0), 4096, 0.0, _reached,
                        _relabel)
  np.testing.assert_allclose(batch.obs[:, 1], -100.0)
  np.testing.assert_allclose(batch.next_obs[:, 1], -100.0)
  np.testing.assert_allclose(batch.reward, 0.0)
  step = np.asarray(batch.obs[:, 0])
  # Episode 1 has 3 valid steps of 6; the empty slots are never drawn.
  assert step.max() == 5 and set(np.unique(step)) == set(range(6))
  # next_obs is the same step's successor.
  np.testing.assert_allclose(batch.next_obs[:, 0] - batch.obs[:, 0], 1.0)


def test_her_future_goals_come_later_in_the_same_episode():
  buffer = _line_buffer()
  batch = replay.sample(buffer, jax.random.PRNGKey(1), 8192, 1.0, _reached,
                        _relabel)
  step = np.asarray(batch.obs[:, 0]).astype(int)
  goal = np.asarray(batch.obs[:, 1])
  episode = (goal - 1) // 10
  future = goal - 10 * episode - 1  # the index whose achieved goal it is
  lengths = np.array([6, 3])[episode.astype(int)]
  assert np.all(future >= step) and np.all(future < lengths)
  np.testing.assert_allclose(batch.next_obs[:, 1], goal)
  # Reward 1 (and terminal) exactly when the future step is this step; for
  # a uniform future, P = E[1 / (L - t)] over the drawn steps.
  np.testing.assert_array_equal(batch.reward, (future == step))
  np.testing.assert_array_equal(batch.terminal, batch.reward)
  expected = np.mean(1.0 / (lengths - step))
  assert abs(float(np.mean(batch.reward)) - expected) < 0.02
  # Both episodes are drawn, about equally.
  assert 0.45 < np.mean(episode == 0) < 0.55


def _tiny_ddpg(obs_size=3, action_size=2):
  nets = ddpg.DDPGNets(networks.deterministic_policy(obs_size, action_size,
                                                     (16,)),
                       networks.q_network(obs_size, action_size, (16,)))
  params = ddpg.init_params(nets, obs_size, jax.random.PRNGKey(0))
  # Raw observations, so the test can apply the nets directly.
  return nets, params.replace(obs_stats=normalizer.identity(obs_size))


def _batch(num=64, obs_size=3, action_size=2, seed=0):
  keys = jax.random.split(jax.random.PRNGKey(seed), 4)
  terminal = (jax.random.uniform(keys[3], (num,)) < 0.5).astype(jnp.float32)
  return replay.Transitions(
      obs=jax.random.normal(keys[0], (num, obs_size)),
      action=jax.random.uniform(keys[1], (num, action_size), minval=-1,
                                maxval=1),
      reward=terminal, next_obs=jax.random.normal(keys[2], (num, obs_size)),
      terminal=terminal)


def test_ddpg_targets_stop_at_the_goal_and_are_clipped():
  nets, params = _tiny_ddpg()
  batch = _batch()
  config = ddpg.DDPGConfig(gamma=0.9, clip_return=1.0)
  target = ddpg.critic_targets(nets, params, batch, config)
  next_q = nets.critic.apply(params.target_critic, batch.next_obs,
                             nets.actor.apply(params.target_actor,
                                              batch.next_obs))
  done = np.asarray(batch.terminal) > 0
  np.testing.assert_allclose(target[done], 1.0)
  np.testing.assert_allclose(target[~done],
                             np.clip(0.9 * np.asarray(next_q)[~done], 0, 1),
                             rtol=1e-5)
  actions = nets.actor.apply(params.actor, batch.obs)
  assert np.all(np.abs(actions) <= 1.0)


def test_ddpg_steps_fit_the_critic_and_raise_the_actors_q():
  nets, params = _tiny_ddpg()
  batch = _batch()
  config = ddpg.DDPGConfig(actor_learning_rate=1e-3,
                           critic_learning_rate=1e-3, gamma=0.0,
                           action_l2=0.0)
  opt = ddpg.make_ddpg(nets, config)
  state = opt.init(params)
  update = jax.jit(opt.update)
  q_of_actor = lambda actor, critic: float(jnp.mean(nets.critic.apply(
      critic, batch.obs, nets.actor.apply(actor, batch.obs))))
  _, _, first = update(params, state, batch, jax.random.PRNGKey(0))
  for _ in range(300):
    params, state, metrics = update(params, state, batch,
                                    jax.random.PRNGKey(0))
  # gamma 0: the critic regresses the reward alone.
  assert float(metrics['critic_loss']) < 0.2 * float(first['critic_loss'])
  actor_before = params.actor
  for _ in range(50):
    params, state, _ = update(params, state, batch, jax.random.PRNGKey(0))
  # Judged by the same (fitted) critic, the actor's actions are worth more.
  assert (q_of_actor(params.actor, params.critic)
          > q_of_actor(actor_before, params.critic) + 1e-3)


def test_target_nets_move_by_the_polyak_rate():
  nets, params = _tiny_ddpg()
  online = jax.tree.map(lambda x: x + 1.0, params.actor)
  params = params.replace(actor=online)
  moved = ddpg.update_targets(params, 0.25)
  delta = jax.tree.map(lambda t, o: t - o, moved.target_actor,
                       params.target_actor)
  for leaf in jax.tree.leaves(delta):
    np.testing.assert_allclose(leaf, 0.25, rtol=1e-5)
  jax.tree.map(np.testing.assert_allclose, moved.actor, online)


# ------------------------------------------------------------- the HER epoch

# The smallest her_four_rooms that still plays, relabels and trains.
_TINY_HER = dict(iterations=2, num_envs=4, horizon=30, cycles=2,
                 updates_per_cycle=3, batch_size=32, replay_episodes=6,
                 num_eval_goals=8, hidden=(16, 16))


def test_her_sweep_compiles_once_fills_the_ring_and_keeps_state_fixed():
  # With the SAC learner (GUAPO's); DDPG's HER epoch runs end to end in the
  # BC+HER and goalGAIL tests below.
  from mjx_scales import sweep
  from train import presets
  config = presets.PRESETS['her_four_rooms'](**_TINY_HER, learner='sac')
  exp = presets.build_experiment(config, 'her_four_rooms')
  keys = jax.random.split(jax.random.PRNGKey(0), 2)
  state = jax.jit(sweep.vmap(exp.init))(keys)
  shapes = jax.tree.map(lambda x: (x.shape, x.dtype), state)
  assert np.asarray(state.replay.num_episodes).tolist() == [0, 0]
  step = jax.jit(sweep.vmap(exp.step))
  state, metrics = step(state)
  # 2 cycles x 4 episodes into 6 slots: the ring is full and wrapped.
  assert np.asarray(metrics['replay_episodes']).tolist() == [6, 6]
  assert np.asarray(state.replay.cursor).tolist() == [2, 2]
  state, metrics = step(state)
  assert step._cache_size() == 1
  assert jax.tree.map(lambda x: (x.shape, x.dtype), state) == shapes
  assert np.asarray(metrics['env_steps']).tolist() == [480, 480]
  assert exp.env_steps_per_iteration == 240
  assert np.asarray(metrics['eval_success']).shape == (2, 8)
  for key in ('coverage', 'critic_loss', 'actor_loss', 'q_mean',
              'temperature', 'entropy'):
    assert np.isfinite(np.asarray(metrics[key])).all(), key
  # Seeds differ; the targets trail the online critics.
  flat = lambda tree, seed: np.concatenate(
      [np.ravel(x[seed]) for x in jax.tree.leaves(tree)])
  assert not np.allclose(flat(state.params.actor, 0),
                         flat(state.params.actor, 1))
  assert not np.allclose(flat(state.params.critics, 0),
                         flat(state.params.target_critics, 0))


def test_her_rejects_a_dense_reward_and_a_goal_free_task():
  from mjx_scales import her_training
  from train import presets
  from train.presets import her as her_presets
  config = presets.PRESETS['her_four_rooms'](**_TINY_HER)
  learner = None  # checked before the learner is used
  with pytest.raises(ValueError, match='reward=indicator'):
    her_training.make_her_trainer(envs.make('point_2d', reward='l2'),
                                  learner, her_presets.training_config(
                                      config, 30))
  with pytest.raises(ValueError, match='goal-conditioned'):
    her_training.make_her_trainer(_GoalFree(), learner,
                                  her_presets.training_config(config, 30))
  with pytest.raises(ValueError, match='future_p'):
    presets.PRESETS['her_four_rooms'](future_p=1.5).validate()


class _GoalFree:
  goal_size = 0


@pytest.mark.slow
def test_ddpg_her_learns_to_reach_goals_in_a_small_maze():
  """Sparse reward, no curriculum: hindsight alone has to find the signal."""
  from mjx_scales import her_training
  # The four-rooms point (position control) in the small U-maze.
  env = envs.make('point_four_rooms', layout='u_maze', goal_center=(2.0, 2.0),
                  goal_half=5.0, goal_eps=0.5, episode_length=50)
  obs_size, action_size = env.observation_size, env.action_size
  nets = ddpg.DDPGNets(networks.deterministic_policy(obs_size, action_size),
                       networks.q_network(obs_size, action_size))
  learner = her_training.ddpg_learner(
      nets, ddpg.DDPGConfig(actor_learning_rate=1e-3,
                            critic_learning_rate=1e-3, gamma=0.98,
                            action_l2=0.01), obs_size, random_eps=0.3)
  config = her_training.HERTrainingConfig(
      num_envs=8, horizon=50, cycles=10, updates_per_cycle=40,
      replay_episodes=1000)
  init, step, *_ = her_training.make_her_trainer(env, learner, config)
  state = jax.jit(init)(jax.random.PRNGKey(0))
  start = float(jnp.mean(state.eval_success))
  step = jax.jit(step)
  curve = []
  for _ in range(16):
    state, metrics = step(state)
    curve.append(round(float(metrics['coverage']), 3))
  print('coverage', start, curve)
  coverage = float(metrics['coverage'])
  assert coverage > start + 0.12 and coverage > 0.32, (start, coverage)


# ------------------------------------------------------------------------ SAC


def test_sac_log_prob_is_the_tanh_change_of_variables():
  from mjx_scales import sac
  dist = {'mean': jnp.array([[0.3, -2.0], [4.0, 0.0]]),
          'log_std': jnp.array([[-0.5, 0.2], [0.0, -1.0]])}
  action, log_prob = sac.sample_action(dist, jax.random.PRNGKey(3))
  std = jnp.exp(dist['log_std'])
  pre = jnp.arctanh(jnp.clip(action, -1 + 1e-7, 1 - 1e-7))
  gauss = jax.scipy.stats.norm.logpdf(pre, dist['mean'], std).sum(-1)
  jacobian = jnp.log(1.0 - jnp.tanh(pre) ** 2).sum(-1)
  # Row 1's first action saturates tanh in float32: compare row 0 exactly.
  np.testing.assert_allclose(log_prob[0], (gauss - jacobian)[0], rtol=1e-4)
  assert np.all(np.abs(action) < 1.0) and np.isfinite(log_prob).all()


def test_sac_fits_its_twin_critics_and_tunes_the_temperature_down():
  from mjx_scales import sac
  obs_size, action_size = 3, 2
  nets = sac.SACNets(sac.tanh_gaussian_policy(obs_size, action_size, (16,)),
                     networks.q_network(obs_size, action_size, (16,)))
  config = sac.SACConfig(learning_rate=3e-3, gamma=0.0,
                         target_entropy=10.0 * -action_size)
  params = sac.init_params(nets, obs_size, jax.random.PRNGKey(0), config)
  params = params.replace(obs_stats=normalizer.identity(obs_size))
  leaves = jax.tree.leaves(params.critics)
  assert all(leaf.shape[0] == 2 for leaf in leaves)
  assert not all(np.allclose(leaf[0], leaf[1]) for leaf in leaves)
  opt = sac.make_sac(nets, config, action_size)
  state = opt.init(params)
  update = jax.jit(opt.update)
  batch = _batch()
  _, _, first = update(params, state, batch, jax.random.PRNGKey(0))
  for i in range(200):
    params, state, metrics = update(params, state, batch,
                                    jax.random.PRNGKey(i))
  # gamma 0: both critics regress the reward alone.
  assert float(metrics['critic_loss']) < 0.2 * float(first['critic_loss'])
  # The entropy is far above a target of -20, so the temperature falls.
  assert float(metrics['temperature']) < 0.7 * float(first['temperature'])
  np.testing.assert_allclose(float(metrics['target_mean']),
                             float(jnp.mean(batch.reward)), rtol=1e-5)


def test_sac_targets_are_clipped_to_the_return_bounds():
  from mjx_scales import sac
  obs_size, action_size = 3, 2
  nets = sac.SACNets(sac.tanh_gaussian_policy(obs_size, action_size, (16,)),
                     networks.q_network(obs_size, action_size, (16,)))
  params = sac.init_params(nets, obs_size, jax.random.PRNGKey(0))
  batch = _batch()
  # No terminal: every target bootstraps, so none ties at the reward.
  batch = batch.replace(terminal=jnp.zeros_like(batch.terminal))
  key = jax.random.PRNGKey(1)
  free = np.asarray(sac.critic_targets(nets, params, batch, key,
                                       sac.SACConfig(gamma=0.9)))
  low, high = np.quantile(free, [0.25, 0.75])
  clipped = np.asarray(sac.critic_targets(
      nets, params, batch, key,
      sac.SACConfig(gamma=0.9, min_return=float(low),
                    clip_return=float(high))))
  # The same sampled next actions, so clipping is all that differs.
  np.testing.assert_allclose(clipped, np.clip(free, low, high), rtol=1e-6)
  assert (free < low).any() and (free > high).any()


# ------------------------------------------- demonstrations and BC (ch. 4.4)


def test_planner_steps_one_cell_closer_on_a_shortest_path():
  from envs import maze as maze_lib
  from envs import planner
  maze = maze_lib.four_rooms()
  table = planner.next_cell_table(maze)
  h, w = maze.walls.shape
  free = np.flatnonzero(~maze.walls.ravel())
  rng = np.random.default_rng(0)
  for goal in rng.choice(free, 12, replace=False):
    dist = maze.path_lengths(maze.cell_center(goal // w, goal % w)).ravel()
    for cell in rng.choice(free, 40, replace=False):
      step = table[cell, goal]
      if cell == goal:
        assert step == cell
      else:
        assert np.isclose(dist[step], dist[cell] - maze.scale), (cell, goal)
        # A 4-neighbour.
        assert abs(step // w - cell // w) + abs(step % w - cell % w) == 1


def test_planner_demonstrations_reach_their_goals_and_relabel_forward():
  from envs import planner
  from mjx_scales import demos
  env = envs.make('point_four_rooms')
  expert = planner.planner_for(env)
  goals = env.sample_goals(jax.random.PRNGKey(0), 16)
  collect = jax.jit(lambda g, k: demos.collect(
      env, demos.expert_policy(expert.act_on_obs), g, k, 300))
  buffer, success = collect(goals, jax.random.PRNGKey(1))
  # The shortest path from the start is at most ~40 cells of 5 steps each.
  np.testing.assert_array_equal(success, 1.0)
  assert int(buffer.length.max()) < 300 and int(buffer.length.min()) > 0
  batch = replay.sample(buffer, jax.random.PRNGKey(2), 512, 1.0,
                        env.goal_reached, env.obs_with_goal)
  # Expert relabelling keeps the expert's action for the new goal, and the
  # goal is a state the demonstration reached.
  stored = np.asarray(buffer.achieved).reshape(-1, 2)
  goal = np.asarray(batch.obs[:, -2:])
  assert np.all(np.min(np.abs(goal[:, None] - stored[None]).sum(-1), 1)
                < 1e-5)
  assert np.all(np.abs(np.asarray(batch.action)) <= 1.0)
  with pytest.raises(ValueError, match='no maze planner'):
    planner.planner_for(envs.make('point_2d'))


def test_behavioural_cloning_pulls_the_actor_onto_expert_actions():
  nets, params = _tiny_ddpg()
  config = ddpg.DDPGConfig(actor_learning_rate=1e-2,
                           critic_learning_rate=1e-3)
  opt = ddpg.make_ddpg(nets, config)
  state = opt.init(params)
  batch, expert = _batch(seed=0), _batch(seed=1)
  update = jax.jit(opt.update)
  _, _, first = update(params, state, batch, jax.random.PRNGKey(0), expert,
                       100.0)
  for _ in range(200):
    params, state, metrics = update(params, state, batch,
                                    jax.random.PRNGKey(0), expert, 100.0)
  assert float(metrics['bc_loss']) < 0.5 * float(first['bc_loss'])
  # Weight 0: the same step as without an expert batch.
  plain = opt.update(params, state, batch, jax.random.PRNGKey(0))
  zero = opt.update(params, state, batch, jax.random.PRNGKey(0), expert, 0.0)
  # Two programs (with and without the zero-weighted term): the weights
  # round at their own scale, and the Adam step (at most the learning rate)
  # carries the gradient's rounding over the actor's forward and backward
  # passes, twice the forward chain of the (16,) MLP on obs + action.
  grad_ops = 2 * tolerances.mlp_ops(3 + 2, (16,))
  for p, z in zip(jax.tree.leaves(plain[0].actor),
                  jax.tree.leaves(zero[0].actor)):
    tol = (tolerances.atol(float(jnp.max(jnp.abs(p))), 1)
           + tolerances.atol(config.actor_learning_rate, grad_ops))
    np.testing.assert_allclose(p, z, atol=tol)


def test_q_filter_clones_only_expert_actions_the_critic_prefers():
  nets, params = _tiny_ddpg()
  expert = _batch(seed=1)
  obs, action = expert.obs, expert.action
  keep = np.asarray(ddpg.q_filter(nets, params.actor, params.critic, obs,
                                  action))
  own = nets.critic.apply(params.critic, obs,
                          nets.actor.apply(params.actor, obs))
  prefer = np.asarray(nets.critic.apply(params.critic, obs, action) > own)
  np.testing.assert_array_equal(keep, prefer)
  assert 0 < keep.sum() < keep.size  # both kinds of row in the batch
  distance = np.sum(np.square(np.asarray(
      nets.actor.apply(params.actor, obs)) - np.asarray(action)), -1)
  batch = _batch(seed=0)
  for flag, want in ((False, distance.mean()), (True, (distance * keep).mean())):
    _, aux = ddpg.actor_loss(nets, params.actor, params.critic, batch.obs,
                             ddpg.DDPGConfig(q_filter=flag), obs, action, 1.0)
    # A mean of 64 squared distances (no cancellation): a chain of 64 sums.
    np.testing.assert_allclose(float(aux['bc_loss']), want,
                               rtol=tolerances.rtol(len(distance) + 2))
    np.testing.assert_allclose(float(aux['bc_kept']),
                               keep.mean() if flag else 1.0, rtol=1e-6)

def test_bc_her_keeps_its_demos_in_the_state_and_anneals_the_weight():
  from train import presets
  config = presets.PRESETS['bc_her_four_rooms'](**_TINY_HER, num_demos=3)
  exp = presets.build_experiment(config, 'bc_her_four_rooms')
  state = jax.jit(exp.init)(jax.random.PRNGKey(0))
  # Demonstrations get the task's 300 steps, whatever the training horizon.
  assert state.demos.capacity == 3 and int(state.demos.num_episodes) == 3
  assert state.demos.obs.shape[1] == 300
  step = jax.jit(exp.step)
  state, metrics = step(state)
  state, metrics = step(state)
  assert step._cache_size() == 1
  np.testing.assert_allclose(float(metrics['bc_weight']), 0.95)
  np.testing.assert_allclose(float(state.bc_weight), 0.95 ** 2)
  assert np.isfinite(float(metrics['bc_loss']))
  with pytest.raises(ValueError, match='DDPG learner only'):
    presets.PRESETS['bc_her_four_rooms'](learner='sac').validate()



def test_pure_bc_clones_the_planner_without_env_steps():
  """Figs. 4.1 / 4.4's BC: Eq. 4.1 alone, on relabelled demonstrations."""
  from envs import planner
  from mjx_scales import behavior_cloning, demos
  env = envs.make('point_four_rooms', layout='u_maze', goal_center=(2.0, 2.0),
                  goal_half=5.0, goal_eps=0.5, episode_length=50)
  expert = demos.expert_policy(planner.planner_for(env).act_on_obs)

  def make_demos(key):
    goal_key, run_key = jax.random.split(key)
    return demos.collect(env, expert, env.sample_goals(goal_key, 10),
                         run_key, 50)[0]

  config = behavior_cloning.BCConfig(horizon=50, updates_per_iteration=300,
                                     learning_rate=3e-3, num_eval_goals=32)
  actor = networks.deterministic_policy(env.observation_size,
                                        env.action_size, (64, 64))
  init, step, *_ = behavior_cloning.make_bc_trainer(env, actor, config,
                                                    make_demos)
  state = jax.jit(init)(jax.random.PRNGKey(0))
  start = float(jnp.mean(state.eval_success))
  demo_obs = np.asarray(state.demos.obs)
  step = jax.jit(step)
  losses = []
  for _ in range(3):
    state, metrics = step(state)
    losses.append(float(metrics['bc_loss']))
  assert step._cache_size() == 1
  assert float(metrics['env_steps']) == 0.0
  np.testing.assert_array_equal(np.asarray(state.demos.obs), demo_obs)
  assert losses[-1] < 0.5 * losses[0], losses
  coverage = float(metrics['coverage'])
  print('coverage', start, coverage, losses)
  assert coverage > start + 0.2 and coverage > 0.5, (start, coverage)
  from train import presets
  with pytest.raises(ValueError, match='num_demos > 0'):
    presets.PRESETS['bc_four_rooms'](num_demos=0).validate()


# ------------------------------------------------------ goalGAIL (Alg. 7)


def test_discriminator_tells_expert_from_agent_and_floors_log_d():
  from mjx_scales import discriminator
  config = discriminator.DiscriminatorConfig(hidden=(32, 32),
                                             learning_rate=3e-3,
                                             min_log_d=-3.0)
  init, update, log_d = discriminator.make_discriminator(4, config)
  state = init(jax.random.PRNGKey(0))
  agent_key, expert_key = jax.random.split(jax.random.PRNGKey(1))
  agent = jax.random.normal(agent_key, (96, 4)) - 2.0
  expert = jax.random.normal(expert_key, (96, 4)) + 2.0
  update = jax.jit(update)
  for i in range(300):
    state, metrics = update(state, agent, expert, jax.random.PRNGKey(i))
  # The gradient penalty keeps D from saturating: well apart, not at 0/1.
  assert float(metrics['d_expert']) > 0.7 > 0.3 > float(metrics['d_agent'])
  scores = log_d(state.params, jnp.concatenate([agent, expert]))
  assert float(jnp.mean(scores[96:])) > float(jnp.mean(scores[:96]))
  assert float(jnp.min(scores)) >= -3.0
  # State-only features read (s, s'); the action variant (s, a).
  batch = _batch(num=5)
  assert discriminator.features(batch, True).shape == (5, 6)
  assert discriminator.features(batch, False).shape == (5, 5)


def test_goalgail_trains_its_discriminator_inside_the_epoch():
  from train import presets
  tiny = dict(_TINY_HER, num_demos=3, discriminator_updates=2)
  config = presets.PRESETS['goalgail_four_rooms'](**tiny)
  exp = presets.build_experiment(config, 'goalgail_four_rooms')
  state = jax.jit(exp.init)(jax.random.PRNGKey(0))
  before = state.discriminator.params
  step = jax.jit(exp.step)
  state, metrics = step(state)
  state, metrics = step(state)
  assert step._cache_size() == 1
  np.testing.assert_allclose(float(metrics['gail_weight']), 0.095)
  for key in ('d_loss', 'd_penalty', 'd_agent', 'd_expert', 'critic_loss'):
    assert np.isfinite(float(metrics[key])), key
  moved = jax.tree.map(lambda a, b: float(jnp.abs(a - b).max()), before,
                       state.discriminator.params)
  assert max(jax.tree.leaves(moved)) > 0
  assert 'bc_weight' not in metrics  # Algorithm 7 clones nothing
  with pytest.raises(ValueError, match='needs demonstrations'):
    presets.PRESETS['goalgail_four_rooms'](num_demos=0).validate()
  assert presets.PRESETS['gail_four_rooms']().training.future_p == 0.0


def test_her_presets_keep_goalgails_settings_from_reference_facts():
  from mjx_scales import discriminator
  from train import presets
  her = presets.PRESETS['her_four_rooms']()
  training = her.training
  assert (her.task, training.cycles, training.updates_per_cycle,
          training.batch_size, her.networks.hidden, training.future_p,
          her.optimizer.action_noise, her.optimizer.ddpg.target_rate) == (
              'point_four_rooms', 50, 200, 256, (256, 256), 0.8, 0.15, 0.05)
  assert her.demos.num_demos == 0 and training.gail_weight == 0
  assert training.bc_weight == 0
  for name in ('bc_her_four_rooms', 'goalgail_four_rooms', 'gail_four_rooms'):
    config = presets.PRESETS[name]()
    assert config.demos.num_demos == 20, name
    assert config.training.expert_batch == 96, name
    assert config.optimizer.bc.batch_size == 96, name
  goalgail = presets.PRESETS['goalgail_four_rooms']()
  assert goalgail.training.gail_weight == 0.1
  assert goalgail.discriminator.use_next_state
  assert goalgail.training.discriminator_updates == 100
  disc = discriminator.DiscriminatorConfig()
  assert (disc.hidden, disc.activation, disc.gradient_penalty,
          disc.input_noise) == ((256, 256), 'tanh', 10.0, 0.15)
