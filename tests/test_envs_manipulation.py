"""goalGAIL's block pusher and Fetch tasks (ch. 4.5): goals and experts.

The scripted experts must succeed on the goal distribution in MuJoCo C
(default suite) and in MJX (`-m slow`: each MJX program takes 1-2 minutes
to compile and run on 2 shared CPU cores). Success is checked
from the final block and point positions with numpy, not with the env's
own success flag alone.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jp
import numpy as np
import pytest

import envs
from envs import experts, fetch
from mjx_scales import demos


@functools.cache
def _env(name: str, physics: str):
  return envs.make(name, physics=physics)


def _play_expert(env, goals, key=jax.random.PRNGKey(0)):
  """Runs the expert from tasks with `goals` [N, G]; (the flag `success`
  ever raised [N], achieved goals [T, N, G])."""
  expert = experts.expert_for(env)
  n = goals.shape[0]

  @jax.jit
  def run(goals, key):
    task_key, reset_key = jax.random.split(key)
    tasks = env.make_tasks(task_key, goals)
    state = jax.vmap(env.reset)(jax.random.split(reset_key, n), tasks)

    def body(carry, _):
      s, ever = carry
      s = jax.vmap(env.step)(s, expert.act_on_obs(s.obs))
      return (s, jp.maximum(ever, s.info['success'])), s.info['achieved_goal']

    (_, ever), achieved = jax.lax.scan(body, (state, jp.zeros(n)), None,
                                       length=env.config.episode_length)
    return ever, achieved

  return jax.device_get(run(goals, key))


def _reached(achieved, goals, pieces, eps):
  """[T, N] numpy: every 2- or 3-D piece of the goal within eps."""
  a = achieved.reshape(achieved.shape[:2] + (-1, pieces))
  g = goals.reshape(goals.shape[:1] + (-1, pieces))
  return np.all(np.linalg.norm(a - g[None], axis=-1) <= eps, axis=-1)


# -- block pusher -------------------------------------------------------------


def test_block_pusher_goals_are_feasible_and_success_needs_both():
  env = _env('block_pusher', 'c')
  goals = np.asarray(env.sample_goals(jax.random.PRNGKey(0), 512))
  assert goals.shape == (512, 4) and np.all(np.abs(goals) <= 1.0)
  # The point's target is off the block: per-axis gap >= 0.3 + 0.1.
  gap = np.max(np.abs(goals[:, 2:] - goals[:, :2]), axis=-1)
  assert gap.min() >= 0.4
  # Uniform: each coordinate's mean near 0, spread near 1/sqrt(3).
  assert np.all(np.abs(goals.mean(0)) < 0.1)
  assert np.all(np.abs(goals.std(0) - 3 ** -0.5) < 0.08)
  goal = jp.array([0.5, 0.5, -0.5, -0.5])
  reached = lambda a: float(env.goal_reached(jp.asarray(a), goal))  # noqa: E731
  assert reached([0.7, 0.5, -0.5, -0.3]) == 1.0  # 0.2 and 0.2 off
  assert reached([0.5, 0.5, -0.5, -0.85]) == 0.0  # point 0.35 off
  assert reached([0.5, 0.9, -0.5, -0.5]) == 0.0  # block 0.4 off
  # Euclidean 4-D distance 0.42 > 0.3, yet each pair is within 0.3.
  assert reached([0.8, 0.5, -0.5, -0.2]) == 1.0


@pytest.mark.parametrize('physics', [
    'c', pytest.param('mjx', marks=pytest.mark.slow)])
def test_block_pusher_expert_succeeds(physics):
  env = _env('block_pusher', physics)
  goals = env.sample_goals(jax.random.PRNGKey(1), 64 if physics == 'c' else 32)
  ever, achieved = _play_expert(env, goals)
  reached = _reached(achieved, np.asarray(goals), 2, env.goal_eps)
  np.testing.assert_array_equal(reached.any(0), ever > 0)
  print(f'block pusher expert ({physics}): {ever.mean():.3f}')
  assert ever.mean() >= 0.95


def test_block_pusher_demonstrations_through_the_rollout_engine():
  """demos.collect with the expert: the replay holds successful episodes."""
  env = _env('block_pusher', 'c')
  policy = demos.expert_policy(experts.expert_for(env).act_on_obs)
  goals = env.sample_goals(jax.random.PRNGKey(2), 8)
  collect = jax.jit(lambda g, k: demos.collect(
      env, policy, g, k, env.config.episode_length))
  buffer, success = collect(goals, jax.random.PRNGKey(3))
  assert float(np.mean(success)) >= 0.85
  assert buffer is not None


# -- Fetch --------------------------------------------------------------------


def test_fetch_goal_and_start_distributions():
  pick = _env('fetch_pick_place', 'c')
  goals = np.asarray(pick.sample_goals(jax.random.PRNGKey(0), 4000))
  assert np.all(np.abs(goals[:, :2]) <= 0.15)
  on_table = np.isclose(goals[:, 2], fetch.HALF)
  # Half on the table, half up to 0.45 m above it (uniform: mean 0.225).
  assert abs(on_table.mean() - 0.5) < 0.03
  lift = goals[~on_table, 2] - fetch.HALF
  assert lift.max() <= 0.45 and abs(lift.mean() - 0.225) < 0.015
  stack = _env('fetch_stack_two', 'c')
  goals = np.asarray(stack.sample_goals(jax.random.PRNGKey(0), 256))
  np.testing.assert_allclose(goals[:, 3:] - goals[:, :3],
                             np.tile([0, 0, 0.05], (256, 1)), atol=1e-6)
  np.testing.assert_allclose(goals[:, 2], fetch.HALF)
  assert np.all(np.asarray(stack.is_feasible_goal(jp.asarray(goals))))
  tasks = stack.make_tasks(jax.random.PRNGKey(1), jp.asarray(goals))
  qpos = np.asarray(tasks.qpos)
  xy = qpos[:, 5:].reshape(-1, 2, 7)[:, :, :2]
  # Blocks start in the 0.3 m square, 0.1 m from the gripper, each other
  # and the stack's place.
  assert np.all(np.abs(xy) <= 0.15)
  assert np.linalg.norm(xy, axis=-1).min() >= 0.1 - 1e-6
  assert np.linalg.norm(xy[:, 0] - xy[:, 1], axis=-1).min() >= 0.1 - 1e-6
  assert np.linalg.norm(xy - goals[:, None, :2], axis=-1).min() >= 0.1 - 1e-6


def test_fetch_action_is_a_cartesian_delta_and_a_gripper_opening():
  env = _env('fetch_pick_place', 'c')
  assert env.action_size == 4 and env.goal_size == 3
  state = env.reset(jax.random.PRNGKey(0))
  start = np.asarray(state.data.qpos[:3])
  for _ in range(6):  # up 0.05 m a step, fingers closing
    state = env.step(state, jp.array([0.0, 0.0, 1.0, -1.0]))
  moved = np.asarray(state.data.qpos[:3]) - start
  # The servo trails its target by under one step's 0.05 m.
  np.testing.assert_allclose(moved, [0.0, 0.0, 0.3], atol=0.05)
  assert np.all(np.asarray(state.data.qpos[3:5]) < 0.005)  # closed
  for _ in range(10):  # no action: it holds, and the fingers open
    state = env.step(state, jp.array([0.0, 0.0, 0.0, 1.0]))
  np.testing.assert_allclose(np.asarray(state.data.qpos[:3]) - start,
                             [0.0, 0.0, 0.3], atol=0.003)
  assert np.all(np.asarray(state.data.qpos[3:5]) > 0.045)


_FETCH_RUNS = {'fetch_pick_place': (16, 4), 'fetch_stack_two': (8, 2)}


def _fetch_expert(name, physics):
  env = _env(name, physics)
  num = _FETCH_RUNS[name][0 if physics == 'c' else 1]
  goals = env.eval_goals()[:num]
  if name == 'fetch_pick_place':  # in the air and on the table
    assert (goals[:, 2] > 0.1).any() and (goals[:, 2] < 0.03).any()
  ever, achieved = _play_expert(env, jp.asarray(goals))
  reached = _reached(achieved, goals, 3, env.goal_eps)
  np.testing.assert_array_equal(reached.any(0), ever > 0)
  print(f'{name} expert ({physics}): {ever.mean():.3f}')
  assert ever.mean() == 1.0


@pytest.mark.parametrize('name', sorted(_FETCH_RUNS))
def test_fetch_expert_succeeds_in_c(name):
  _fetch_expert(name, 'c')


@pytest.mark.slow
@pytest.mark.parametrize('name', sorted(_FETCH_RUNS))
def test_fetch_expert_succeeds_in_mjx(name):
  """The block-finger contacts hold the grasp in MJX too."""
  _fetch_expert(name, 'mjx')


@pytest.mark.slow
@pytest.mark.parametrize('name', sorted(_FETCH_RUNS))
def test_fetch_expert_episode_agrees_in_float64(name):
  """The expert's whole episode (grasp, lift, carry, place) in MJX and in
  MuJoCo C, float64: both succeed, and the blocks' paths stay within 1 cm.

  Not to 1e-6 as under random actions (test_physics_backends): the fingers
  hold the block through box-box contacts, which MJX computes with another
  algorithm than C's (a resting box on a box lands 2e-6 apart). Measured
  (2026-12-21, CPU): 1.4e-5 m apart over a pick and place, 1.9e-3 m over a
  stacking, where the top block's landing on the bottom one amplifies it.
  """
  prev = jax.config.read('jax_enable_x64')
  jax.config.update('jax_enable_x64', True)
  try:
    runs = {}
    for physics in ('c', 'mjx'):
      env = envs.make(name, physics=physics)
      goals = jp.asarray(env.eval_goals()[:2], jp.float64)
      runs[physics] = _play_expert(env, goals)
  finally:
    jax.config.update('jax_enable_x64', prev)
  (ever_c, achieved_c), (ever_m, achieved_m) = runs['c'], runs['mjx']
  assert achieved_c.dtype == np.float64
  np.testing.assert_array_equal(ever_c, 1.0)
  np.testing.assert_array_equal(ever_m, 1.0)
  err = np.abs(achieved_c - achieved_m).max()
  print(f'{name}: max |block_c - block_mjx| over the episode = {err:.2e}')
  assert err <= 0.01
