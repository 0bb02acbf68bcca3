"""GUAPO (thesis ch. 4.6, Eqs. 4.4-4.5, Algorithm 8) and Table 4.1's baselines.

A perception system estimates the point of interest g (the hole) with some
uncertainty. Eq. 4.4 turns that into p(s in S_u) through n equally weighted
hypotheses S_u(g_i), and hat S_u = {s : p(s in S_u) > eps} over-approximates
the region where the model cannot be trusted. Outside it the model-based
policy funnels the robot in; inside it an off-policy RL policy acts on
local observations only (Eq. 4.5). Once the reward is seen the goal is
known, and hat S_u collapses to S_u of that state ("closing the MB-RL
loop"). Every transition, whichever policy took it, trains the learner.

The baselines share the loop: SAC alone, a residual policy (the scripted
model-based policy plus a learned correction everywhere) and the scripted
policy itself, with or without random actions (MB-Perfect, MB-DOPE,
MB-Rand-*: the env's perception noise sets Perfect or DOPE).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jp
from flax import struct

from mjx_scales import normalizer, replay, rollout, sac, sweep
from mjx_scales.curriculum_training import last_eval_iteration
from mjx_scales.trainer import Trainer, on_params

METHODS = ('guapo', 'sac', 'residual', 'model_based')


@dataclasses.dataclass(frozen=True)
class Region:
  """S_u(g): a vertical cylinder about g where contacts may happen."""

  radius: float = 0.03  # from g's vertical axis
  height: float = 0.04  # above g
  depth: float = 0.15  # below g


def region_contains(region: Region, point: jax.Array,
                    centre: jax.Array) -> jax.Array:
  """[...] whether `point` [..., 3] lies in S_u(centre [..., 3])."""
  horizontal = jp.sqrt(jp.sum(jp.square(point[..., :2] - centre[..., :2]),
                              -1))
  dz = point[..., 2] - centre[..., 2]
  return ((horizontal <= region.radius) & (dz <= region.height)
          & (dz >= -region.depth))


def membership_probability(region: Region, point: jax.Array,
                           hypotheses: jax.Array) -> jax.Array:
  """Eq. 4.4 with equal weights: sum_i 1[s in S_u(g_i)] / n.

  point [..., 3]; hypotheses [..., n, 3] the g_i.
  """
  return jp.mean(region_contains(region, point[..., None, :], hypotheses),
                 -1)


class GUAPOTask(NamedTuple):
  """What GUAPO needs of a task, all functions of observations [..., O].

  point: the robot's position (its kinematics: certain);
  estimate: the perception system's estimate of g;
  local_obs: what pi_RL sees inside hat S_u (the wrist sensor, velocity);
  approach(point, g): pi_MB, towards S_u(g);
  script(point, g): the whole task under the model (the MB baselines and
    the residual policy's base);
  locate(point, g_estimate): g, from a state that earned the reward;
  std: [3] the perception's standard deviation per axis.
  """

  point: Callable[[jax.Array], jax.Array]
  estimate: Callable[[jax.Array], jax.Array]
  local_obs: Callable[[jax.Array], jax.Array]
  approach: Callable[[jax.Array, jax.Array], jax.Array]
  script: Callable[[jax.Array, jax.Array], jax.Array]
  locate: Callable[[jax.Array, jax.Array], jax.Array]
  std: jax.Array


@dataclasses.dataclass(frozen=True)
class GUAPOConfig:
  method: str = 'guapo'
  # Robots (env slots), each with its own hole, playing
  # episodes_per_iteration episodes each per iteration (Fig. 4.9: one
  # robot, two episodes).
  num_envs: int = 2
  episodes_per_iteration: int = 1
  horizon: int = 1000
  # Gradient steps per iteration: one per env step collected, SAC's usual
  # ratio (the thesis is silent).
  updates_per_iteration: int = 2000
  batch_size: int = 256
  replay_capacity: int = 200_000
  region: Region = Region()
  threshold: float = 0.1  # eps: hat S_u = {s : p(s in S_u) > eps}
  num_hypotheses: int = 64
  close_loop: bool = True
  # MB-Rand: Gaussian noise of this std added to the scripted actions.
  model_based_noise: float = 0.0
  eval_every: int = 1
  eval_episodes: int = 5  # greedy trials per env slot
  normalize_observations: bool = True

  @property
  def learns(self) -> bool:
    return self.method != 'model_based'

  @property
  def rl_sees_estimate(self) -> bool:
    # GUAPO's pi_RL is local (Fig. 4.8b); SAC and the residual policy act
    # everywhere, so they are given the estimate relative to the robot.
    return self.method in ('sac', 'residual')


def validate(config: GUAPOConfig) -> None:
  if config.method not in METHODS:
    raise ValueError(f'unknown GUAPO method {config.method!r}; choose from '
                     f'{", ".join(METHODS)}')
  for name in ('num_envs', 'episodes_per_iteration', 'horizon',
               'updates_per_iteration', 'batch_size', 'replay_capacity',
               'num_hypotheses', 'eval_every', 'eval_episodes'):
    if getattr(config, name) <= 0:
      raise ValueError(f'{name} must be a positive integer, got '
                       f'{getattr(config, name)}')
  if not 0.0 <= config.threshold < 1.0:
    raise ValueError(f'threshold must be in [0, 1), got {config.threshold}')
  if config.model_based_noise < 0:
    raise ValueError('model_based_noise must be >= 0')
  r = config.region
  if not (r.radius > 0 and r.height >= 0 and r.depth >= 0):
    raise ValueError(f'invalid uncertain region {r}')
  if config.learns and (config.num_envs * config.horizon
                        > config.replay_capacity):
    raise ValueError(f'replay_capacity ({config.replay_capacity}) must hold '
                     f'one episode batch ({config.num_envs} x '
                     f'{config.horizon} steps)')


@struct.dataclass
class Belief:
  """Per env slot: whether its goal has been located, and where."""

  localized: jax.Array  # [B] bool
  located: jax.Array  # [B, 3]


@struct.dataclass
class GUAPOTrainState:
  params: sac.SACParams
  opt_state: Any
  replay: replay.TransitionReplay
  goals: jax.Array  # [B, 3] each slot's goal, fixed for the run
  belief: Belief
  key: jax.Array
  iteration: jax.Array
  env_steps: jax.Array
  last_eval: dict  # the latest greedy trials' statistics


def rl_input_size(task: GUAPOTask, obs_size: int,
                  config: GUAPOConfig) -> int:
  local = jax.eval_shape(task.local_obs, jax.ShapeDtypeStruct(
      (obs_size,), jp.float32)).shape[-1]
  return local + (3 if config.rl_sees_estimate else 0)


def make_policy(task: GUAPOTask, nets: sac.SACNets, config: GUAPOConfig,
                deterministic: bool) -> tuple[rollout.Policy, Callable]:
  """(the acting policy of `config.method`, obs -> pi_RL's input); the
  policy's params are (SACParams, Belief).

  Extras: 'learner_action' (what the learner stores: the executed action,
  or the residual policy's own part), 'rl_active' and
  'in_estimated_region' (s in hat S_u).
  """
  noise = jax.random.normal(jax.random.PRNGKey(0),
                            (config.num_hypotheses, 3))

  def rl_input(obs):
    local = task.local_obs(obs)
    if not config.rl_sees_estimate:
      return local
    return jp.concatenate([local, task.estimate(obs) - task.point(obs)], -1)

  def step(params, obs, key):
    rl_params, belief = params
    rl_key, noise_key = jax.random.split(key)
    point = task.point(obs)
    estimate = task.estimate(obs)
    std = jp.broadcast_to(task.std, estimate.shape)
    if config.method == 'guapo' and config.close_loop:
      located = belief.localized[:, None]
      estimate = jp.where(located, belief.located, estimate)
      std = jp.where(located, 0.0, std)
    hypotheses = estimate[:, None] + std[:, None] * noise
    inside = membership_probability(config.region, point,
                                    hypotheses) > config.threshold
    rl_action = sac.act(nets, rl_params, rl_input(obs), rl_key,
                        deterministic)
    ones = jp.ones(inside.shape, jp.float32)
    if config.method == 'guapo':
      action = jp.where(inside[:, None], rl_action,
                        task.approach(point, estimate))
      learner_action, active = action, inside.astype(jp.float32)
    elif config.method == 'sac':
      action, learner_action, active = rl_action, rl_action, ones
    elif config.method == 'residual':
      action = jp.clip(task.script(point, estimate) + rl_action, -1.0, 1.0)
      learner_action, active = rl_action, ones
    else:
      action = task.script(point, estimate)
      # MB-Rand's noise is the policy itself, in trials too.
      if config.model_based_noise:
        action += config.model_based_noise * jax.random.normal(
            noise_key, action.shape)
      action = jp.clip(action, -1.0, 1.0)
      learner_action, active = action, 0.0 * ones
    return action, {'learner_action': learner_action, 'rl_active': active,
                    'in_estimated_region': inside.astype(jp.float32)}

  return rollout.stateless(step), rl_input


def _first_success(traj: rollout.Trajectory) -> jax.Array:
  """[B] int32 the step index of each episode's first success (0 if none)."""
  return jp.argmax(traj.metrics['success'] > 0, 0)


def _first_success_point(traj: rollout.Trajectory) -> jax.Array:
  """[B, 3] the achieved point at each episode's first success."""
  return jp.take_along_axis(traj.metrics['achieved_goal'],
                            _first_success(traj)[None, :, None], 0)[0]


def episode_outcomes(traj: rollout.Trajectory, goals: jax.Array,
                     region: Region) -> dict:
  """Per episode [B] of a batch [T, B] on goals [B, 3]: whether it
  inserted, in how many steps, whether it entered S_u and hat S_u, and its
  steps taken by pi_RL and in all."""
  valid = traj.valid > 0
  return {
      'success': rollout.episode_success(traj),
      'steps': _first_success(traj) + 1.0,
      'in_region': jp.any(valid & region_contains(
          region, traj.metrics['achieved_goal'], goals[None]), 0),
      'in_estimated_region': jp.any(
          valid & (traj.extras['in_estimated_region'] > 0), 0),
      'rl_steps': jp.sum(traj.extras['rl_active'] * traj.valid, 0),
      'valid_steps': jp.sum(traj.valid, 0),
  }


def table_4_1(outcomes: dict) -> dict:
  """Table 4.1's rows over episodes (`episode_outcomes`, any leading
  shape): steps to insert are over the episodes that did (0 when none)."""
  success = outcomes['success']
  rate = lambda x: jp.mean(x.astype(jp.float32))
  return {
      'success': jp.mean(success),
      'steps': jp.sum(outcomes['steps'] * success)
               / jp.maximum(jp.sum(success), 1.0),
      'in_region': rate(outcomes['in_region']),
      'in_estimated_region': rate(outcomes['in_estimated_region']),
      'rl_fraction': jp.sum(outcomes['rl_steps'])
                     / jp.maximum(jp.sum(outcomes['valid_steps']), 1.0),
  }


def steps_per_iteration(config: GUAPOConfig) -> int:
  return config.num_envs * config.episodes_per_iteration * config.horizon


def make_guapo_trainer(env, task: GUAPOTask, nets: sac.SACNets,
                       sac_config: sac.SACConfig, config: GUAPOConfig
                       ) -> Trainer:
  """The `Trainer` of GUAPO, as the other trainers'.

  init(key) -> GUAPOTrainState (goals drawn, empty replay, first trials);
  step(state) -> (state, metrics): one iteration (episodes, belief update,
    SAC updates, greedy trials every eval_every), jittable;
  evaluate(state, key, episodes, deterministic) -> [K] greedy success on
    the env's eval_goals(), each a hole never localized (the trials are
    greedy: `deterministic` is ignored);
  env_steps_per_iteration: `steps_per_iteration`; task_metric: success.
  """
  validate(config)
  explore, rl_input = make_policy(task, nets, config, deterministic=False)
  greedy, _ = make_policy(task, nets, config, deterministic=True)
  obs_size = env.observation_size
  in_size = rl_input_size(task, obs_size, config)
  optimizer = sac.make_sac(nets, sac_config, env.action_size)
  capacity = config.replay_capacity if config.learns else 1
  num = config.num_envs

  def episodes(policy, params, belief, goals, key):
    task_key, run_key = jax.random.split(key)
    tasks = env.make_tasks(task_key, goals)
    return rollout.run_episodes(env, policy, (params, belief), tasks,
                                run_key, config.horizon)

  def trial_outcomes(params, belief, goals, key, count):
    """[count, B] outcomes of greedy trials, no belief update."""

    def one(_, k):
      traj, _, _ = episodes(greedy, params, belief, goals, k)
      return None, episode_outcomes(traj, goals, config.region)

    return jax.lax.scan(one, None, jax.random.split(key, count))[1]

  def trials(params, belief, goals, key, count):
    return table_4_1(trial_outcomes(params, belief, goals, key, count))

  def init(key: jax.Array) -> GUAPOTrainState:
    key, goal_key, param_key, eval_key = jax.random.split(key, 4)
    goals = env.sample_goals(goal_key, num)
    params = sac.init_params(nets, in_size, param_key, sac_config)
    if not config.normalize_observations:
      params = params.replace(obs_stats=normalizer.identity(in_size))
    belief = Belief(jp.zeros((num,), bool), jp.zeros((num, 3)))
    return GUAPOTrainState(
        params, optimizer.init(params),
        replay.init_transitions(capacity, in_size, env.action_size), goals,
        belief, key, jp.zeros((), jp.int32), jp.zeros(()),
        trials(params, belief, goals, eval_key, config.eval_episodes))

  def play(goals, carry, key):
    params, buffer, belief = carry
    traj, final, _ = episodes(explore, params, belief, goals, key)
    outcomes = episode_outcomes(traj, goals, config.region)
    if config.learns:
      batch, valid = replay.trajectory_transitions(
          traj, final.obs, rl_input, traj.extras['learner_action'])
      buffer = replay.add_transitions(buffer, batch, valid)
      if config.normalize_observations:
        params = params.replace(obs_stats=normalizer.update(
            params.obs_stats, batch.obs, valid))
    if config.method == 'guapo' and config.close_loop:
      # Algorithm 8: the reward reveals the goal; S_u <- S_u(s_t).
      hit = rollout.episode_success(traj) > 0
      found = task.locate(_first_success_point(traj),
                          task.estimate(traj.obs[0]))
      belief = Belief(belief.localized | hit,
                      jp.where((hit & ~belief.localized)[:, None], found,
                               belief.located))
    return (params, buffer, belief), outcomes

  def update(carry, key):
    params, opt_state, buffer = carry
    sample_key, update_key = jax.random.split(key)
    batch = replay.sample_transitions(buffer, sample_key, config.batch_size)
    params, opt_state, metrics = optimizer.update(params, opt_state, batch,
                                                  update_key)
    return (params, opt_state, buffer), metrics

  def step(state: GUAPOTrainState):
    key, play_key, update_key, eval_key = jax.random.split(state.key, 4)
    goals = state.goals
    (params, buffer, belief), outcomes = jax.lax.scan(
        functools.partial(play, goals),
        (state.params, state.replay, state.belief),
        jax.random.split(play_key, config.episodes_per_iteration))
    opt_state, learner_metrics = state.opt_state, {}
    if config.learns:
      (params, opt_state, buffer), learner_metrics = jax.lax.scan(
          update, (params, opt_state, buffer),
          jax.random.split(update_key, config.updates_per_iteration))
      learner_metrics = jax.tree.map(jp.mean, learner_metrics)
    iteration = state.iteration + 1
    last_eval = sweep.cond(
        iteration % config.eval_every == 0,
        lambda: trials(params, belief, goals, eval_key,
                       config.eval_episodes),
        lambda: state.last_eval)
    env_steps = state.env_steps + steps_per_iteration(config)
    metrics = dict(learner_metrics)
    metrics.update({f'train_{k}': v
                    for k, v in table_4_1(outcomes).items()})
    metrics.update(last_eval)
    metrics.update({
        'localized': jp.mean(belief.localized.astype(jp.float32)),
        'replay_size': buffer.size.astype(jp.float32),
        'eval_iteration': last_eval_iteration(iteration, config.eval_every),
        'env_steps': env_steps, 'iteration': iteration})
    return GUAPOTrainState(params, opt_state, buffer, goals, belief, key,
                           iteration, env_steps, last_eval), metrics

  def evaluate(params, key: jax.Array, episodes_per_goal: int = 1):
    goals = jp.asarray(env.eval_goals(), jp.float32)
    belief = Belief(jp.zeros((goals.shape[0],), bool), jp.zeros_like(goals))
    outcomes = trial_outcomes(params, belief, goals, key, episodes_per_goal)
    return jp.mean(outcomes['success'], 0)

  return Trainer(init=init, step=step,
                 evaluate=on_params(evaluate, greedy_only=True),
                 env_steps_per_iteration=steps_per_iteration(config),
                 task_metric='success')
