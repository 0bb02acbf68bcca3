"""FreshTaskAutoReset against Brax's own auto-reset, on the point env."""

import jax
import jax.numpy as jp
import numpy as np
import pytest
from brax.envs.wrappers import training as brax_training

import envs
from envs import fresh_reset

BATCH = 4
EPISODE = 2
STEPS = 8  # four episodes per slot


@pytest.fixture(scope='module')
def env():
  return envs.make('point_2d')


def _goals_at_resets(stack, key):
  """Each slot's goal on each episode: [episodes, BATCH, goal_size], and
  its start position per episode."""
  reset, step = jax.jit(stack.reset), jax.jit(stack.step)
  state = reset(jax.random.split(key, BATCH))
  goals, qpos = [state.info['task'].goal], [state.pipeline_state.qpos]
  action = jp.zeros((BATCH, stack.action_size))
  for t in range(1, STEPS + 1):
    state = step(state, action)
    if t % EPISODE == 0 and t < STEPS:
      np.testing.assert_array_equal(state.done, 1.0)
      goals.append(state.info['task'].goal)
      qpos.append(state.pipeline_state.qpos)
  return np.stack(goals), np.stack(qpos)


def test_brax_auto_reset_replays_the_first_goal(env):
  goals, _ = _goals_at_resets(
      brax_training.wrap(env, episode_length=EPISODE, action_repeat=1),
      jax.random.PRNGKey(0))
  assert (goals == goals[0]).all()


def test_every_reset_draws_a_fresh_goal(env):
  stack = brax_training.EpisodeWrapper(brax_training.VmapWrapper(env),
                                       EPISODE, 1)
  stack = fresh_reset.FreshTaskAutoReset(stack,
                                         fresh_reset.uniform_tasks(env))
  goals, qpos = _goals_at_resets(stack, jax.random.PRNGKey(0))
  flat = goals.reshape(-1, goals.shape[-1])
  # 16 goals from a continuous distribution: all different.
  assert len({tuple(g) for g in flat.round(6)}) == flat.shape[0]
  assert np.asarray(env.is_feasible_goal(jp.asarray(flat))).all()
  # Each episode starts at the env's start state, not where the last ended.
  np.testing.assert_allclose(qpos, np.broadcast_to(
      np.asarray(env.sample_start(jax.random.PRNGKey(1))[0]), qpos.shape))


def test_resets_draw_from_a_curriculums_proposals(env):
  proposals = jp.array([[0.5, 0.5], [-0.5, 0.25], [0.0, -0.5]])
  stack = brax_training.EpisodeWrapper(brax_training.VmapWrapper(env),
                                       EPISODE, 1)
  stack = fresh_reset.FreshTaskAutoReset(
      stack, fresh_reset.proposed_goals(env, proposals))
  goals, _ = _goals_at_resets(stack, jax.random.PRNGKey(3))
  rows = {tuple(g) for g in goals.reshape(-1, 2).tolist()}
  assert rows <= {tuple(p) for p in proposals.tolist()}
  assert len(rows) == 3  # 16 draws of 3: each one comes up
  # A slot's goal is not frozen: some slot changes goal between episodes.
  assert (goals[1:] != goals[:1]).any()
