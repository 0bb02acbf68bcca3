"""HIRO: goals move with the state between the high level's proposals, the
off-policy correction picks the goal that explains the stored low-level
actions, and the trainer fills both replays and learns."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

import envs
from mjx_scales import hiro, rollout

B, C, T = 4, 5, 40
GOALS = hiro.GoalSpace(dims=(0, 1), scale=(2.0, 2.0))


@functools.cache
def _setup():
  env = envs.make('point_2d')  # obs: position (0, 1), velocity, goal
  config = hiro.HIROConfig(goal_period=C, updates=10, batch_size=16,
                           low_capacity=1000, high_capacity=200,
                           high_noise=0.3, low_noise=0.3)
  nets = hiro.make_nets(env.observation_size, env.action_size, 2,
                        hidden=(16,))
  trainer = hiro.make_hiro_trainer(env, nets, config, GOALS, B, T)
  return env, config, nets, trainer


def _rollout(params, explore=True, seed=2):
  env, config, nets, _ = _setup()
  tasks = jax.vmap(env.sample_task)(jax.random.split(jax.random.PRNGKey(1), B))
  policy = hiro.hiro_policy(nets, config, GOALS, explore=explore)
  run = jax.jit(lambda p, t, k: rollout.run_episodes(env, policy, p, t, k, T))
  return run(params, tasks, jax.random.PRNGKey(seed))


def test_goals_move_with_the_state_between_proposals():
  _, _, _, trainer = _setup()
  state = jax.jit(trainer.init)(jax.random.PRNGKey(0))
  traj, _, _ = _rollout(state.params)
  decision = np.asarray(traj.extras['decision'])
  np.testing.assert_array_equal(decision[::C], 1.0)
  assert decision.sum() == B * T // C
  goal = np.asarray(traj.extras['goal'])
  position = np.asarray(traj.obs[..., :2])
  for t in range(1, T):
    if t % C:
      np.testing.assert_allclose(goal[t], position[t - 1] + goal[t - 1]
                                 - position[t], atol=1e-5)
  assert np.abs(goal[::C]).max() <= 2.0 + 1e-6


def test_the_correction_recovers_the_goal_that_made_the_actions():
  env, config, nets, trainer = _setup()
  state = jax.jit(trainer.init)(jax.random.PRNGKey(0))
  # A greedy low level: its actions are exactly mu_lo(s, g) for the goals
  # the periods pursued, so those goals explain them with zero error.
  traj, final, _ = _rollout(state.params, explore=False)
  _, (high, valid) = hiro.transitions(config, GOALS, traj, final.obs)
  assert high.obs.shape[0] == B * T // C and float(valid.min()) == 1.0
  true = high.action
  wrong = high.replace(action=-true + 0.5)
  error = lambda batch: jax.vmap(
      lambda g, o, so, sa, sv: jnp.sum(jnp.sum(jnp.square(
          hiro.ddpg.act(nets.low, state.params.low, hiro.low_input(
              GOALS, so, g * 2.0 + o[:2] - so[:, :2])) - sa), -1) * sv))(
                  batch.action, batch.obs, batch.segment_obs,
                  batch.segment_action, batch.segment_valid)
  fixed = jax.jit(lambda b, k: hiro.relabel(nets, config, GOALS,
                                            state.params.low, b, k))(
                                                wrong, jax.random.PRNGKey(3))
  assert (np.asarray(error(fixed)) <= np.asarray(error(wrong)) + 1e-6).all()
  assert float(jnp.mean(error(fixed))) < 0.5 * float(jnp.mean(error(wrong)))
  # Given the true goal among the candidates, it is kept.
  kept = hiro.relabel(nets, config, GOALS, state.params.low, high,
                      jax.random.PRNGKey(3))
  np.testing.assert_allclose(kept.action, true, atol=1e-6)


def test_the_hiro_trainer_fills_both_replays_and_learns():
  _, config, _, trainer = _setup()
  state = jax.jit(trainer.init)(jax.random.PRNGKey(0))
  step = jax.jit(trainer.step)
  new, metrics = step(state)
  assert int(new.low_replay.size) == B * T
  assert int(new.high_replay.size) == B * T // C
  for name in ('low_critic_loss', 'high_critic_loss', 'low_actor_loss',
               'high_actor_loss', 'return', 'low_reward'):
    assert np.isfinite(float(metrics[name])), name
  assert float(metrics['low_reward']) < 0.0  # -||s + g - s'||
  moved = lambda a, b: any(jax.tree.leaves(jax.tree.map(
      lambda x, y: bool(jnp.any(x != y)), a, b)))
  assert moved(state.params.low.actor, new.params.low.actor)
  assert moved(state.params.high.actor, new.params.high.actor)
  assert trainer.env_steps_per_iteration == B * T
  # Without the correction the same step trains on the stored goals.
  plain = hiro.make_hiro_trainer(_setup()[0], _setup()[2],
                                 dataclasses.replace(config, correction=False),
                                 GOALS, B, T)
  _, plain_metrics = jax.jit(plain.step)(state)
  assert float(plain_metrics['high_critic_loss']) != float(
      metrics['high_critic_loss'])
  per_point = jax.jit(trainer.evaluate, static_argnums=(2, 3))(
      new, jax.random.PRNGKey(1), 2, True)
  assert per_point.shape == (1,) and np.isfinite(per_point).all()
