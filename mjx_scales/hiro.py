"""HIRO (Nachum et al. 2018): two off-policy levels with goal relabelling.

One of the prior hierarchical methods HiPPO is compared with (thesis ch. 2.7,
Fig. 2.11, and Fig. A.7 with and without ground-truth (x, y)). Every
`goal_period` steps the high level proposes a goal g, a desired change of the
observation's `goal_dims`; in between the goal moves with the state,
g' = s[dims] + g - s'[dims], so that it keeps naming the same target. The
low level is a goal-conditioned policy rewarded -||s[dims] + g - s'[dims]||;
the high level collects the env's reward over its period. Both levels learn
off-policy from their own replays, with DDPG (`mjx_scales.ddpg`; the
original uses TD3).

The off-policy correction: the low level that a stored high-level
transition saw is not today's, so before each high-level update the goal of
each sampled transition is relabelled to the candidate that makes the stored
low-level actions most likely under today's low level (a Gaussian: the
smallest sum of squared action errors). The candidates are the goal itself,
the change the period actually achieved, and `candidates` draws around that
change. Along a period a goal g_0 becomes g_i = s_0[dims] + g_0 - s_i[dims],
so each candidate's whole goal sequence is one subtraction.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jp
from flax import struct

from mjx_scales import ddpg, networks, normalizer, replay, rollout
from mjx_scales import task_training
from mjx_scales.trainer import Trainer


class GoalSpace(NamedTuple):
  """Where the goals live: observation entries `dims`, and the half-width of
  the high level's goals in each (its tanh output is scaled by it)."""

  dims: tuple[int, ...]
  scale: tuple[float, ...]

  def check(self) -> None:
    if len(self.dims) != len(self.scale) or not self.dims:
      raise ValueError('a goal space needs one scale per goal dimension')
    if min(self.scale) <= 0:
      raise ValueError('goal scales must be positive')


@dataclasses.dataclass(frozen=True)
class HIROConfig:
  """HIRO's settings (the original's Ant tasks where the thesis is silent)."""

  goal_period: int = 10  # c: steps between the high level's goals.
  # Low-level gradient steps per outer iteration (0: one per step of an
  # episode); the high level takes one every goal_period of them.
  updates: int = 0
  batch_size: int = 100
  low_capacity: int = 200_000  # transitions
  high_capacity: int = 20_000  # periods
  # Gaussian exploration on the low level's actions ([-1, 1] units) and on
  # the high level's goals (in units of the goal scale).
  low_noise: float = 0.1
  high_noise: float = 0.1
  correction: bool = True
  candidates: int = 8
  high_reward_scale: float = 0.1
  low: ddpg.DDPGConfig = ddpg.DDPGConfig(
      actor_learning_rate=1e-4, critic_learning_rate=1e-3, gamma=0.99,
      target_rate=0.005, action_l2=0.0, clip_return=1e6, min_return=-1e6)
  high: ddpg.DDPGConfig = ddpg.DDPGConfig(
      actor_learning_rate=1e-4, critic_learning_rate=1e-3, gamma=0.99,
      target_rate=0.005, action_l2=0.0, clip_return=1e6, min_return=-1e6)

  def validate(self) -> None:
    for name in ('goal_period', 'batch_size', 'low_capacity',
                 'high_capacity', 'candidates'):
      if getattr(self, name) <= 0:
        raise ValueError(f'{name} must be a positive integer, got '
                         f'{getattr(self, name)}')
    if self.updates < 0 or self.low_noise < 0 or self.high_noise < 0:
      raise ValueError('updates and the exploration noises must be >= 0')


class HIRONets(NamedTuple):
  low: ddpg.DDPGNets  # (obs, goal) -> action
  high: ddpg.DDPGNets  # obs -> goal over goal_range


def make_nets(obs_size: int, action_size: int, goal_size: int,
              hidden=(300, 300), act: str = 'relu') -> HIRONets:
  """The original's 300 x 300 ReLU actors and critics for both levels."""
  level = lambda inputs, outputs: ddpg.DDPGNets(
      networks.deterministic_policy(inputs, outputs, hidden, act),
      networks.q_network(inputs, outputs, hidden, act))
  return HIRONets(level(obs_size + goal_size, action_size),
                  level(obs_size, goal_size))


@struct.dataclass
class HIROParams:
  low: ddpg.DDPGParams
  high: ddpg.DDPGParams


@struct.dataclass
class HighTransitions:
  """One stored period of the high level.

  obs [O], action [d] (the goal over goal_range), reward, next_obs [O],
  terminal: the high level's transition. segment_obs [c, O], segment_action
  [c, A], segment_valid [c]: the low level's steps, for the correction.
  """

  obs: jax.Array
  action: jax.Array
  reward: jax.Array
  next_obs: jax.Array
  terminal: jax.Array
  segment_obs: jax.Array
  segment_action: jax.Array
  segment_valid: jax.Array


@struct.dataclass
class HIROState:
  params: HIROParams
  low_opt: Any
  high_opt: Any
  low_replay: replay.TransitionReplay
  high_replay: replay.TransitionReplay
  key: jax.Array
  iteration: jax.Array  # shape=(), int32
  env_steps: jax.Array  # shape=(), float32


def _scale(goals: GoalSpace) -> jax.Array:
  return jp.asarray(goals.scale, jp.float32)


def _position(goals: GoalSpace, obs: jax.Array) -> jax.Array:
  return obs[..., jp.asarray(goals.dims)]


def low_input(goals: GoalSpace, obs: jax.Array, goal: jax.Array):
  """What the low level sees: the observation and the goal over its scale."""
  return jp.concatenate([obs, goal / _scale(goals)], -1)


def hiro_policy(nets: HIRONets, config: HIROConfig, goals: GoalSpace,
                explore: bool) -> rollout.Policy:
  """Both levels acting; params are `HIROParams`. extras: 'goal' [d] (the
  goal the step's action pursued) and 'decision' (1 where the high level
  proposed it)."""
  scale = _scale(goals)

  def init_carry(key, batch):
    del key
    d = len(goals.dims)
    return (jp.zeros((batch, d)), jp.zeros((batch,), jp.int32),
            jp.zeros((batch, d)))

  def step(params: HIROParams, carry, obs, key):
    goal, left, previous = carry
    high_key, low_key = jax.random.split(key)
    position = _position(goals, obs)
    proposed = ddpg.act(nets.high, params.high, obs)
    if explore:
      proposed = proposed + config.high_noise * jax.random.normal(
          high_key, proposed.shape)
    proposed = jp.clip(proposed, -1.0, 1.0) * scale
    decide = left <= 0
    goal = jp.where(decide[:, None], proposed, previous + goal - position)
    action = ddpg.act(nets.low, params.low, low_input(goals, obs, goal))
    if explore:
      action = action + config.low_noise * jax.random.normal(low_key,
                                                             action.shape)
    action = jp.clip(action, -1.0, 1.0)
    left = jp.where(decide, config.goal_period, left) - 1
    return action, (goal, left, position), {
        'goal': goal, 'decision': decide.astype(obs.dtype)}

  return rollout.Policy(init_carry, step)


def transitions(config: HIROConfig, goals: GoalSpace,
                traj: rollout.Trajectory, final_obs: jax.Array):
  """The low level's transitions [T * B] and the high level's periods
  [T / c * B], each with its valid mask."""
  next_obs = jp.concatenate([traj.obs[1:], final_obs[None]], 0)
  goal = traj.extras['goal']
  position, next_position = (_position(goals, traj.obs),
                             _position(goals, next_obs))
  next_goal = position + goal - next_position
  flat = lambda x: x.reshape((-1,) + x.shape[2:])
  low = replay.Transitions(
      obs=flat(low_input(goals, traj.obs, goal)), action=flat(traj.action),
      reward=flat(-jp.linalg.norm(position + goal - next_position, axis=-1)),
      next_obs=flat(low_input(goals, next_obs, next_goal)),
      terminal=flat(traj.done))
  c = config.goal_period
  periods = lambda x: x.reshape((x.shape[0] // c, c) + x.shape[1:])
  # [P, c, B, ...] -> one row per (period, env), its steps second.
  by_period = lambda x: jp.swapaxes(periods(x), 1, 2).reshape(
      (-1, c) + x.shape[2:])
  seg_obs, seg_valid = by_period(traj.obs), by_period(traj.valid)
  seg_next = by_period(next_obs)
  # The period's end: its last valid step's next observation.
  last = jp.maximum(jp.sum(seg_valid, 1).astype(jp.int32) - 1, 0)
  end_obs = jp.take_along_axis(seg_next, last[:, None, None], 1)[:, 0]
  high = HighTransitions(
      obs=seg_obs[:, 0], action=by_period(goal)[:, 0] / _scale(goals),
      reward=config.high_reward_scale * jp.sum(by_period(traj.reward), 1),
      next_obs=end_obs, terminal=jp.max(by_period(traj.done), 1),
      segment_obs=seg_obs, segment_action=by_period(traj.action),
      segment_valid=seg_valid)
  return (low, flat(traj.valid)), (high, seg_valid[:, 0])


def relabel(nets: HIRONets, config: HIROConfig, goals: GoalSpace,
            low_params: ddpg.DDPGParams, batch: HighTransitions,
            key: jax.Array) -> HighTransitions:
  """The off-policy correction: each period's goal becomes the candidate
  under which today's low level best explains its stored actions."""
  scale = _scale(goals)
  start = _position(goals, batch.obs)  # [N, d]
  achieved = _position(goals, batch.next_obs) - start
  noise = 0.5 * scale * jax.random.normal(
      key, (config.candidates,) + achieved.shape)
  candidates = jp.concatenate([
      batch.action[None] * scale, achieved[None], achieved[None] + noise], 0)
  candidates = jp.clip(candidates, -scale, scale)  # [K, N, d]
  along = start[:, None] - _position(goals, batch.segment_obs)  # [N, c, d]

  def action_error(goal0):  # [N, d] -> [N]
    goal_path = goal0[:, None] + along
    actions = ddpg.act(nets.low, low_params, low_input(
        goals, batch.segment_obs, goal_path))
    error = jp.sum(jp.square(actions - batch.segment_action), -1)
    return jp.sum(error * batch.segment_valid, -1)

  errors = jax.vmap(action_error)(candidates)  # [K, N]
  best = jp.take_along_axis(candidates, jp.argmin(errors, 0)[None, :, None],
                            0)[0]
  return batch.replace(action=best / scale)


def _empty_high(config: HIROConfig, goal_size: int, obs_size: int,
                action_size: int):
  n, c, d = config.high_capacity, config.goal_period, goal_size
  zeros = lambda *shape: jp.zeros((n,) + shape)
  data = HighTransitions(zeros(obs_size), zeros(d), zeros(), zeros(obs_size),
                         zeros(), zeros(c, obs_size), zeros(c, action_size),
                         zeros(c))
  return replay.TransitionReplay(data, jp.zeros((), jp.int32),
                                 jp.zeros((), jp.int32))


def make_hiro_trainer(env, nets: HIRONets, config: HIROConfig,
                      goals: GoalSpace, num_envs: int,
                      horizon: int) -> Trainer:
  """The `Trainer` of HIRO on the env's own tasks: each outer iteration plays
  `num_envs` episodes of `horizon` steps (a multiple of goal_period)
  exploring, stores both levels' transitions, then takes `updates`
  low-level and `updates // goal_period` high-level DDPG steps. evaluate:
  the mean return of fresh episodes (noise off, or on)."""
  config.validate()
  goals.check()
  if horizon % config.goal_period:
    raise ValueError(f'horizon {horizon} must be a multiple of goal_period '
                     f'{config.goal_period}')
  obs_size, action_size = env.observation_size, env.action_size
  d = len(goals.dims)
  updates = config.updates or horizon
  low_opt, high_opt = ddpg.make_ddpg(nets.low, config.low), ddpg.make_ddpg(
      nets.high, config.high)
  explore = hiro_policy(nets, config, goals, explore=True)

  def init_level(level, size, key):
    return ddpg.init_params(level, size, key).replace(
        obs_stats=normalizer.identity(size))

  def init(key: jax.Array) -> HIROState:
    key, low_key, high_key = jax.random.split(key, 3)
    params = HIROParams(init_level(nets.low, obs_size + d, low_key),
                        init_level(nets.high, obs_size, high_key))
    return HIROState(
        params, low_opt.init(params.low), high_opt.init(params.high),
        replay.init_transitions(config.low_capacity, obs_size + d,
                                action_size),
        _empty_high(config, d, obs_size, action_size), key,
        jp.zeros((), jp.int32), jp.zeros(()))

  def step(state: HIROState):
    key, task_key, run_key, low_key, high_key = jax.random.split(state.key, 5)
    tasks = jax.vmap(env.sample_task)(jax.random.split(task_key, num_envs))
    traj, final, _ = rollout.run_episodes(env, explore, state.params, tasks,
                                          run_key, horizon)
    (low, low_valid), (high, high_valid) = transitions(config, goals, traj,
                                                       final.obs)
    low_replay = replay.add_transitions(state.low_replay, low, low_valid)
    high_replay = replay.add_transitions(state.high_replay, high, high_valid)

    def low_update(carry, key):
      params, opt = carry
      sample_key, update_key = jax.random.split(key)
      batch = replay.sample_transitions(low_replay, sample_key,
                                        config.batch_size)
      params, opt, metrics = low_opt.update(params, opt, batch, update_key)
      return (ddpg.update_targets(params, config.low.target_rate), opt), \
          metrics

    def high_update(carry, key):
      params, opt, low_params = carry
      sample_key, relabel_key, update_key = jax.random.split(key, 3)
      batch = replay.sample_transitions(high_replay, sample_key,
                                        config.batch_size)
      if config.correction:
        batch = relabel(nets, config, goals, low_params, batch, relabel_key)
      params, opt, metrics = high_opt.update(
          params, opt, replay.Transitions(batch.obs, batch.action,
                                          batch.reward, batch.next_obs,
                                          batch.terminal), update_key)
      return (ddpg.update_targets(params, config.high.target_rate), opt,
              low_params), metrics

    (low_params, low_opt_state), low_metrics = jax.lax.scan(
        low_update, (state.params.low, state.low_opt),
        jax.random.split(low_key, updates))
    (high_params, high_opt_state, _), high_metrics = jax.lax.scan(
        high_update, (state.params.high, state.high_opt, low_params),
        jax.random.split(high_key, max(updates // config.goal_period, 1)))
    env_steps = state.env_steps + num_envs * horizon
    iteration = state.iteration + 1
    metrics = {f'low_{k}': jp.mean(v) for k, v in low_metrics.items()}
    metrics.update({f'high_{k}': jp.mean(v) for k, v in high_metrics.items()})
    metrics.update({
        'return': jp.mean(rollout.episode_return(traj)),
        'episode_steps': jp.mean(jp.sum(traj.valid, 0)),
        'low_reward': jp.sum(low.reward * low_valid) / jp.maximum(
            jp.sum(low_valid), 1.0),
        'env_steps': env_steps, 'iteration': iteration})
    return HIROState(HIROParams(low_params, high_params), low_opt_state,
                     high_opt_state, low_replay, high_replay, key, iteration,
                     env_steps), metrics

  evaluate = task_training.make_return_evaluator(
      env, {True: hiro_policy(nets, config, goals, explore=False),
            False: explore}, horizon)
  return Trainer(init=init, step=step, evaluate=evaluate,
                 env_steps_per_iteration=num_envs * horizon,
                 task_metric='return')
