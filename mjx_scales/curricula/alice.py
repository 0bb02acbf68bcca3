"""Asymmetric self-play with a learning Alice, as a Curriculum (A.3, A.4).

Sukhbaatar et al. (2018), "repeat" self-play: Alice starts where the task
space says a proposer starts (`space.home_tasks`: the env's default start for
goals, the goal state s_g for starts), acts until she emits STOP or reaches
`alice_horizon`, and her final state, `space.point_of(final data)`, is the
point Bob trains on. After Bob's episodes the trainer reports t_B, the steps
his episodes on each point ran (his horizon when he failed), and Alice gets

  R_A = scale * max(0, t_B - t_A)       (Sukhbaatar et al., Eq. 2)

at her STOP step, then one PPO update on the episodes she proposed from.

Alice is a Gaussian MLP (her params and optimiser state live in the
curriculum state):
  action = [env action (A), stop (1)]; she stops at the first step whose stop
    coordinate exceeds `stop_threshold`. The STOP step does not move the env
    (STOP replaces a move, as Alice's discrete STOP action does in the paper),
    so t_A = the number of moves she made, in [0, alice_horizon].
  obs = [env obs, start point s_0, t / alice_horizon]: repeat self-play gives
    Alice her own start (Sukhbaatar et al., Sec. 2), and the time fraction
    lets a memoryless policy learn when to stop.
The env's termination and reward are ignored for her: only STOP or the
horizon end her episode.

Its update reads Bob's episode lengths (`Feedback.episode_steps`); the
trainer must train Bob on exactly the points `propose` returned.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
from flax import struct

from mjx_scales import agent, networks, ppo, rollout
from mjx_scales.curricula import labels as labels_lib
from mjx_scales.curricula.base import Curriculum, Feedback, NO_POLICY, require
from mjx_scales.curricula.self_play import alice_reward

# Alice's PPO (the thesis gives none): 10 epochs of 4 minibatches, the
# settings the self-play presets were measured with.
ALICE_PPO = ppo.PPOConfig(epochs=10)


@struct.dataclass
class AliceEpisodes:
  """What `update` needs of the episodes `propose` ran (time-major).

  Attributes:
    obs: [T, B, O_A] Alice's observations.
    action: [T, B, A + 1] her actions (last coordinate: stop).
    log_prob: [T, B] under the policy that acted.
    t_alice: [B] int32 moves made before STOP (alice_horizon if none).
    points: [B, d] her final states in the task space.
  """

  obs: jax.Array
  action: jax.Array
  log_prob: jax.Array
  t_alice: jax.Array
  points: jax.Array


@struct.dataclass
class AliceState:
  params: agent.AgentParams
  opt_state: Any
  episodes: AliceEpisodes


def stop_times(stop_signal: jax.Array, threshold: float) -> jax.Array:
  """[B] t_A: index of the first step whose stop coordinate > threshold.

  Args:
    stop_signal: [T, B] the stop coordinate of Alice's actions.
    threshold: STOP fires where the coordinate exceeds it.

  Returns:
    [B] int32 in [0, T]; T where she never stopped (the horizon stops her).
  """
  horizon = stop_signal.shape[0]
  fired = stop_signal > threshold
  first = jnp.argmax(fired, axis=0)
  return jnp.where(jnp.any(fired, axis=0), first, horizon).astype(jnp.int32)


def episode_masks(t_alice: jax.Array, horizon: int):
  """(valid [T, B], last [T, B]) of Alice's episodes.

  Her decisions at steps 0..t_A count (the STOP decision included); at the
  horizon the last is step T - 1. `last` is 1 at her final decision, where
  the episode ends and her reward is paid.
  """
  last_index = jnp.minimum(t_alice, horizon - 1)
  steps = jnp.arange(horizon)[:, None]
  valid = (steps <= last_index[None]).astype(jnp.float32)
  last = (steps == last_index[None]).astype(jnp.float32)
  return valid, last


def alice_trajectory(episodes: AliceEpisodes, t_bob: jax.Array,
                     reward_scale: float) -> rollout.Trajectory:
  """Alice's episodes with R_A paid at her last decision, for GAE."""
  horizon = episodes.obs.shape[0]
  valid, last = episode_masks(episodes.t_alice, horizon)
  reward = last * alice_reward(episodes.t_alice, t_bob, reward_scale)[None]
  return rollout.Trajectory(obs=episodes.obs, action=episodes.action,
                            reward=reward, done=last, valid=valid,
                            extras={'log_prob': episodes.log_prob},
                            metrics={})


def make_alice(env, space, *, num_points: int, alice_horizon: int,
               hidden: Sequence[int] = (64, 64),
               ppo_config: ppo.PPOConfig | None = None,
               reward_scale: float = 1.0, stop_threshold: float = 2.0,
               init_std: float = 1.0, out_scale: float = 0.1,
               gamma: float = 0.99, gae_lambda: float = 0.95,
               obs_fn: Callable[[Any], jax.Array] | None = None) -> Curriculum:
  """Builds the self-play curriculum with Alice trained by PPO.

  Args:
    env: an `envs.MjxTaskEnv`; Alice acts in it.
    space: a `task_spaces.TaskSpace` (her start and what her points mean).
    num_points: Alice episodes (= proposed points) per outer iteration.
    alice_horizon: T_A, her step budget.
    hidden: her policy and value MLPs.
    ppo_config: her PPO settings (default `ALICE_PPO`).
    reward_scale: gamma of Eq. 2 (e.g. 1 / Bob's horizon keeps R_A in [0, 1],
      which the value net fits faster).
    stop_threshold: STOP fires where the stop coordinate exceeds it; with
      the initial N(0, init_std) actions 2.0 stops after ~40 steps on
      average.
    init_std, out_scale: her initial action noise and output-layer gain
      (small gain: initial mean actions, stop included, near 0).
    gamma, gae_lambda: her GAE (rewards come only at STOP).
    obs_fn: env State -> [O] what Alice sees of the env (default `state.obs`;
      e.g. drop the env's goal, meaningless to her in goal space).

  Returns:
    A Curriculum: init(key, bootstrap) ignores bootstrap; propose(state,
    key) -> (points [num_points, d], state); update(state, key, points,
    feedback) -> (state, metrics) reads `feedback.episode_steps`
    [num_points].
  """
  ppo_config = ppo_config or ALICE_PPO
  obs_fn = obs_fn or (lambda state: state.obs)
  action_size = env.action_size + 1
  d = space.point_size

  def home(key):
    task_key, reset_key = jax.random.split(key)
    tasks = space.home_tasks(task_key, num_points)
    return jax.vmap(env.reset)(jax.random.split(reset_key, num_points), tasks)

  env_obs_size = jax.eval_shape(
      lambda k: jax.vmap(obs_fn)(home(k)), jax.random.PRNGKey(0)).shape[-1]
  obs_size = env_obs_size + d + 1
  nets = networks.ActorCritic(
      networks.gaussian_policy(obs_size, action_size, hidden,
                               init_std=init_std, out_scale=out_scale),
      networks.value_net(obs_size, hidden))
  optimizer = ppo.make_ppo(nets, ppo_config)
  policy = agent.make_policy(nets)

  def observe(env_state, start, t):
    frac = jnp.full((num_points, 1), t / alice_horizon, jnp.float32)
    return jnp.concatenate([jax.vmap(obs_fn)(env_state), start, frac], -1)

  def run(params, key):
    """Alice's episodes from home: a masked scan, no env termination."""
    home_key, scan_key = jax.random.split(key)
    state = home(home_key)
    start = jax.vmap(space.point_of)(state.data)

    def body(carry, inputs):
      env_state, alive = carry
      t, step_key = inputs
      obs = observe(env_state, start, t)
      action, _, extras = policy.step(params, (), obs, step_key)
      stop = action[:, -1] > stop_threshold
      move = alive & ~stop
      stepped = jax.vmap(env.step)(env_state, action[:, :-1])
      # Stopped episodes keep their state: the scan still computes their
      # steps (static shapes) but discards them.
      env_state = jax.tree.map(
          lambda new, old: jnp.where(
              move.reshape(move.shape + (1,) * (new.ndim - 1)), new, old),
          stepped, env_state)
      return (env_state, move), (obs, action, extras['log_prob'])

    alive = jnp.ones((num_points,), bool)
    (final, _), (obs, action, log_prob) = jax.lax.scan(
        body, (state, alive),
        (jnp.arange(alice_horizon), jax.random.split(scan_key, alice_horizon)))
    t_alice = stop_times(action[..., -1], stop_threshold)
    points = jax.vmap(space.point_of)(final.data)
    return AliceEpisodes(obs, action, log_prob, t_alice, points)

  def init(key, bootstrap):
    del bootstrap
    params = agent.init_params(nets, obs_size, key)
    episodes = jax.tree.map(
        lambda s: jnp.zeros(s.shape, s.dtype),
        jax.eval_shape(run, params, jax.random.PRNGKey(0)))
    return AliceState(params, optimizer.init(params), episodes)

  def propose(state: AliceState, key, policy=NO_POLICY):
    del policy  # Alice has her own policy.
    episodes = run(state.params, key)
    return episodes.points, state.replace(episodes=episodes)

  def update(state: AliceState, key, points, feedback: Feedback):
    del points  # The stored episodes hold them (the trainer trains on them).
    returns = feedback.returns
    episode_steps = require(feedback.episode_steps, 'episode_steps',
                            'asymmetric self-play')
    episodes = state.episodes
    t_bob = episode_steps.astype(jnp.float32)
    traj = alice_trajectory(episodes, t_bob, reward_scale)
    # Every episode ends within the scan (STOP or horizon): no bootstrap.
    zeros = jnp.zeros((num_points,))
    batch = agent.make_batch(nets, state.params, traj,
                             jnp.zeros((num_points, obs_size)), zeros, gamma,
                             gae_lambda, False)
    params, opt_state, opt_metrics = optimizer.update(
        state.params, state.opt_state, batch, key)
    params = agent.update_obs_stats(params, batch)
    r_alice = alice_reward(episodes.t_alice, t_bob, reward_scale)
    metrics = dict(labels_lib.difficulty_metrics(returns))
    metrics.update({f'alice/{k}': v for k, v in opt_metrics.items()})
    metrics.update({
        'alice/reward': jnp.mean(r_alice),
        'alice/t_alice': jnp.mean(episodes.t_alice.astype(jnp.float32)),
        'alice/t_bob': jnp.mean(t_bob),
        'alice/zero_reward_fraction': jnp.mean(
            (r_alice <= 0).astype(jnp.float32)),
        'alice/stopped_fraction': jnp.mean(
            (episodes.t_alice < alice_horizon).astype(jnp.float32)),
        'alice/action_std': jnp.mean(jnp.exp(
            params.policy['params']['log_std'])),
    })
    return state.replace(params=params, opt_state=opt_state), metrics

  return Curriculum(init=init, propose=propose, update=update)
