"""ActionRepeat: k control steps of the inner env per action, rewards summed,
and an episode that ends inside the k steps stays as it ended."""

from __future__ import annotations

import jax
import jax.numpy as jp
import numpy as np
import pytest

import envs
from envs import wrappers


def _same(a, b):
  # One compiled scan against separately compiled steps: float32 rounding.
  return all(jax.tree.leaves(jax.tree.map(
      lambda x, y: bool(np.allclose(np.asarray(x), np.asarray(y), rtol=1e-5,
                                    atol=1e-6)), a, b)))


def test_an_action_is_held_for_k_steps_and_the_rewards_summed():
  env = envs.make('point_2d', reward='l2')
  repeated = wrappers.ActionRepeat(env, 3)
  task = env.sample_task(jax.random.PRNGKey(0))
  state = env.reset(jax.random.PRNGKey(1), task)
  action = jp.array([0.7, -0.4])
  inner, total = state, 0.0
  for _ in range(3):
    inner = env.step(inner, action)
    total += float(inner.reward)
  outer = repeated.step(state, action)
  assert _same(outer.pipeline_state, inner.pipeline_state)
  np.testing.assert_allclose(float(outer.reward), total, rtol=1e-6)
  assert float(outer.reward) != pytest.approx(float(inner.reward))
  # The horizon counts decisions, so an episode simulates the same time.
  assert repeated.config.episode_length == -(-env.config.episode_length // 3)
  assert repeated.dt == pytest.approx(3 * env.dt)
  assert repeated.observation_size == env.observation_size
  assert repeated.action_size == env.action_size


def test_an_episode_ending_inside_the_repeat_stops_there():
  env = envs.make('point_2d')
  repeated = wrappers.ActionRepeat(env, 8)
  state = env.reset(jax.random.PRNGKey(1))
  # The goal where the point stands: the first inner step succeeds, ends
  # the episode and pays 1 (the indicator); the other 7 add nothing.
  task = state.info['task'].replace(goal=env.achieved_goal(
      state.pipeline_state))
  state = env.reset(jax.random.PRNGKey(1), task)
  first = env.step(state, jp.zeros(2))
  assert float(first.done) == 1.0
  outer = repeated.step(state, jp.zeros(2))
  assert float(outer.done) == 1.0
  assert float(outer.reward) == float(first.reward) == 1.0
  assert _same(outer.pipeline_state, first.pipeline_state)


def test_action_repeat_refuses_a_non_positive_count():
  with pytest.raises(ValueError, match='positive integer'):
    wrappers.ActionRepeat(envs.make('point_2d'), 0)


def test_with_position_appends_the_centre_of_mass():
  env = envs.make('swimmer_gather')
  wrapped = wrappers.WithPosition(env)
  assert wrapped.observation_size == env.observation_size + 2
  state = wrapped.reset(jax.random.PRNGKey(0))
  inner = env.reset(jax.random.PRNGKey(0))
  np.testing.assert_array_equal(state.obs[:-2], inner.obs)
  action = jp.full(env.action_size, 0.8)
  for _ in range(3):
    state, inner = wrapped.step(state, action), env.step(inner, action)
  assert _same(state.obs[:-2], inner.obs)
  assert _same(state.obs[-2:], env.com(inner.pipeline_state))
  with pytest.raises(ValueError, match='centre of mass'):
    wrappers.WithPosition(envs.make('point_2d'))


def test_agent_observation_keeps_the_robots_own_entries():
  inner = envs.make('block_hopper')
  env = wrappers.AgentObservation(inner)
  assert env.observation_size == inner.agent_obs_size == 14
  key = jax.random.PRNGKey(0)
  task = inner.sample_task(key)
  full = inner.reset(key, task)
  own = env.reset(key, task)
  np.testing.assert_array_equal(own.obs, full.obs[:14])
  action = jp.full((inner.action_size,), 0.3)
  np.testing.assert_array_equal(env.step(own, action).obs,
                                inner.step(full, action).obs[:14])
