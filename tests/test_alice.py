"""Tests of the learning Alice (curricula.alice) and the synthetic Bob."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from mjx_scales import curricula, ppo, task_spaces
from mjx_scales.curricula import alice as alice_lib
from mjx_scales.curricula import synthetic_bob

NUM, HORIZON = 8, 12


@functools.lru_cache(maxsize=None)
def _setup(num=NUM, horizon=HORIZON, **kw):
  env = envs.make('point_2d')
  space = task_spaces.goal_space(env)
  cur = alice_lib.make_alice(env, space, num_points=num,
                             alice_horizon=horizon, hidden=(16, 16), **kw)
  jitted = (jax.jit(cur.init), jax.jit(cur.propose), jax.jit(cur.update))
  return env, space, cur, jitted


def _set_stop(state, stop_mean):
  """Alice with a deterministic stop coordinate `stop_mean` at every step."""
  policy = jax.tree.map(lambda x: x, state.params.policy)
  out = policy['params']['MLP_0']['Dense_2']
  out['kernel'] = out['kernel'].at[:, -1].set(0.0)
  out['bias'] = out['bias'].at[-1].set(stop_mean)
  policy['params']['log_std'] = jnp.full_like(policy['params']['log_std'],
                                              -20.0)
  return state.replace(params=state.params.replace(policy=policy))


# ------------------------------------------------------------ pure pieces


def test_stop_times_masks_and_reward_hand_made():
  horizon = 4
  # Episode 0 stops at step 0, 1 at step 2 (its later stop ignored), 2 never.
  signal = jnp.array([[3.0, 0.0, 0.0],
                      [0.0, 0.0, 0.0],
                      [0.0, 2.5, 0.0],
                      [0.0, 9.0, 1.0]])
  t_alice = alice_lib.stop_times(signal, threshold=2.0)
  np.testing.assert_array_equal(t_alice, [0, 2, 4])
  valid, last = alice_lib.episode_masks(t_alice, horizon)
  np.testing.assert_array_equal(valid.T, [[1, 0, 0, 0], [1, 1, 1, 0],
                                          [1, 1, 1, 1]])
  np.testing.assert_array_equal(last.T, [[1, 0, 0, 0], [0, 0, 1, 0],
                                         [0, 0, 0, 1]])
  episodes = alice_lib.AliceEpisodes(
      obs=jnp.zeros((horizon, 3, 2)), action=jnp.zeros((horizon, 3, 3)),
      log_prob=jnp.zeros((horizon, 3)), t_alice=t_alice,
      points=jnp.zeros((3, 2)))
  t_bob = jnp.array([5.0, 1.0, 10.0])
  traj = alice_lib.alice_trajectory(episodes, t_bob, reward_scale=0.5)
  # R_A = 0.5 * max(0, t_B - t_A) = [2.5, 0, 3], paid at the final decision.
  expected = np.zeros((horizon, 3))
  expected[0, 0], expected[3, 2] = 2.5, 3.0
  np.testing.assert_allclose(traj.reward, expected)
  np.testing.assert_array_equal(traj.done, last)
  np.testing.assert_array_equal(traj.valid, valid)


def test_synthetic_bob_time():
  goal = jnp.array([1.0, 0.0])
  points = jnp.array([[1.0, 0.0], [1.0, 0.3], [2.0, 0.0], [4.0, 0.0]])
  t_bob = synthetic_bob.bob_time(points, goal, radius=1.5, speed=0.1,
                                 max_time=100.0)
  np.testing.assert_allclose(t_bob, [0.0, 3.0, 10.0, 100.0], atol=1e-5)
  np.testing.assert_array_equal(
      synthetic_bob.bob_success(points, goal, 1.5), [1, 1, 1, 0])
  # A radius traced under jit (it grows inside a compiled loop).
  t_jit = jax.jit(synthetic_bob.bob_time, static_argnums=(3, 4))(
      points, goal, jnp.float32(5.0), 0.1, 100.0)
  np.testing.assert_allclose(t_jit, [0.0, 3.0, 10.0, 30.0], atol=1e-4)


# ------------------------------------------------------- the curriculum


def test_shapes_jit_and_fixed_state():
  env, space, cur, (init, propose, update) = _setup()
  state = init(jax.random.PRNGKey(0), jnp.zeros((4, 2)))
  points, state2 = propose(state, jax.random.PRNGKey(1))
  assert points.shape == (NUM, space.point_size)
  assert state2.episodes.obs.shape[:2] == (HORIZON, NUM)
  assert state2.episodes.action.shape == (HORIZON, NUM, env.action_size + 1)
  # Fixed shapes: propose's state can replace init's in a scan carry.
  same = jax.tree.map(lambda a, b: a.shape == b.shape and a.dtype == b.dtype,
                      state, state2)
  assert all(jax.tree.leaves(same))
  # The trainer passes its policy's view; Alice ignores it.
  shapes = jax.eval_shape(
      functools.partial(cur.propose,
                        policy=curricula.PolicyView(params=())),
      state, jax.random.PRNGKey(1))
  assert shapes[0].shape == points.shape
  t_bob = jnp.full((NUM,), 7.0, jnp.float32)
  state3, metrics = update(state2, jax.random.PRNGKey(2), points,
                           curricula.Feedback(jnp.zeros((NUM,)),
                                              episode_steps=t_bob))
  for name in ('alice/reward', 'alice/t_alice', 'alice/t_bob',
               'alice/zero_reward_fraction'):
    assert metrics[name].shape == () and np.isfinite(metrics[name])
  assert float(metrics['alice/t_bob']) == pytest.approx(7.0)
  assert jax.tree.structure(state3) == jax.tree.structure(state)
  assert all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree.leaves(state3))
  # Alice learned something: her policy moved.
  moved = jax.tree.map(lambda a, b: bool(jnp.any(a != b)),
                       state2.params.policy, state3.params.policy)
  assert any(jax.tree.leaves(moved))


def test_points_are_states_alice_reached():
  env, space, _, (init, propose, _) = _setup()
  state = init(jax.random.PRNGKey(0), jnp.zeros((4, 2)))
  # Stop coordinate ~ N(0, 1), threshold 2: t_A varies within 12 steps.
  points, state = propose(state, jax.random.PRNGKey(5))
  episodes = jax.device_get(state.episodes)
  t_alice = episodes.t_alice
  assert len(set(t_alice.tolist())) > 1, t_alice
  np.testing.assert_array_equal(
      t_alice, alice_lib.stop_times(episodes.action[..., -1], 2.0))

  # Replay every recorded env action, unmasked, from Alice's home state:
  # her point must be where episode b stood after its first t_A[b] moves.
  @jax.jit
  def replay(actions):
    tasks = space.home_tasks(jax.random.PRNGKey(0), NUM)
    start = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), NUM),
                                tasks)

    def body(s, action):
      s = jax.vmap(env.step)(s, action)
      return s, jax.vmap(space.point_of)(s.data)

    _, after = jax.lax.scan(body, start, actions)
    return jnp.concatenate([jax.vmap(space.point_of)(start.data)[None],
                            after])

  positions = np.asarray(replay(jnp.asarray(episodes.action[..., :-1])))
  reached = positions[t_alice, np.arange(NUM)]
  np.testing.assert_allclose(points, reached, atol=1e-5)
  moved = np.linalg.norm(np.asarray(points), axis=-1) > 0
  np.testing.assert_array_equal(moved, t_alice > 0)


@pytest.mark.parametrize('stop_mean,expected_t', [(10.0, 0), (-10.0, HORIZON)])
def test_stop_at_once_or_never(stop_mean, expected_t):
  env, space, _, (init, propose, update) = _setup()
  state = _set_stop(init(jax.random.PRNGKey(0), jnp.zeros((4, 2))),
                    stop_mean)
  points, state = propose(state, jax.random.PRNGKey(1))
  np.testing.assert_array_equal(state.episodes.t_alice, expected_t)
  valid, last = alice_lib.episode_masks(state.episodes.t_alice, HORIZON)
  assert float(valid.sum()) == NUM * min(expected_t + 1, HORIZON)
  if expected_t == 0:
    # STOP replaces a move: she proposes her start.
    np.testing.assert_allclose(points, jnp.broadcast_to(
        jax.jit(env.achieved_goal_of_start)(), points.shape), atol=1e-6)
  t_bob = jnp.arange(NUM, dtype=jnp.float32) * 3.0
  _, metrics = update(state, jax.random.PRNGKey(2), points,
                      curricula.Feedback(jnp.zeros((NUM,)),
                                         episode_steps=t_bob))
  expected_r = np.maximum(0.0, np.asarray(t_bob) - expected_t).mean()
  assert float(metrics['alice/reward']) == pytest.approx(expected_r)
  assert float(metrics['alice/zero_reward_fraction']) == pytest.approx(
      np.mean(np.asarray(t_bob) - expected_t <= 0))


@pytest.mark.optimized
def test_alice_learns_against_synthetic_bob():
  """Bob knows r_B = 0.3 around the start: Alice learns to go beyond it."""
  num, horizon, max_time = 64, 40, 40.0
  env = envs.make('point_2d')
  space = task_spaces.goal_space(env)
  cur = alice_lib.make_alice(
      env, space, num_points=num, alice_horizon=horizon, hidden=(32, 32),
      ppo_config=ppo.PPOConfig(learning_rate=3e-3, epochs=10),
      reward_scale=1.0 / max_time, stop_threshold=1.5,
      obs_fn=lambda s: jnp.concatenate([s.data.qpos, s.data.qvel]))
  goal = jnp.asarray(jax.jit(env.achieved_goal_of_start)())

  def outer(carry, key):
    k1, k2 = jax.random.split(key)
    pts, carry = cur.propose(carry, k1)
    t_b = synthetic_bob.bob_time(pts, goal, 0.3, 0.1, max_time)
    carry, m = cur.update(carry, k2, pts,
                          curricula.Feedback(jnp.zeros((num,)),
                                             episode_steps=t_b))
    return carry, (m['alice/reward'], m['alice/zero_reward_fraction'])

  @jax.jit
  def train(key):
    state = cur.init(key, jnp.zeros((1, 2)))
    _, out = jax.lax.scan(outer, state, jax.random.split(key, 20))
    return out

  rewards, zeros = jax.device_get(train(jax.random.PRNGKey(0)))
  first, final = rewards[:3].mean(), rewards[-3:].mean()
  assert final > first + 0.1 and final > 2 * first, rewards
  assert zeros[-3:].mean() < zeros[:3].mean(), zeros
