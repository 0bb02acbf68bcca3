"""One epoch of off-policy goal reaching with hindsight replay, as a pure function.

HER (Andrychowicz et al. 2017), the learner thesis ch. 4.4-4.5 builds on:
each of `cycles` cycles plays `num_envs` episodes on goals uniform over the
feasible ones (Algorithm 7's g ~ Uniform(S)), stores them in the episode
replay, takes `updates_per_cycle` gradient steps on hindsight-relabelled
batches and then moves the target nets. The epoch is the thesis's outer
iteration; its headline metric is coverage (ch. 4.5: the fraction of fixed
feasible goals the greedy policy reaches), measured in-graph every
`eval_every` epochs.

The learner is any `OffPolicyLearner` (DDPG, SAC), so they share the loop,
the replay and the relabelling. Given demonstrations, the same epoch adds
ch. 4.4's supervision: behavioural cloning with expert relabelling, and
goalGAIL's discriminator, trained each cycle, whose log D enters the reward
(Algorithm 7).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jp
from flax import struct

from mjx_scales import ddpg, normalizer, replay, rollout, sac, sweep
from mjx_scales import discriminator as discriminator_lib
from mjx_scales.curriculum_training import last_eval_iteration
from mjx_scales.optimizers import PolicyOptimizer
from mjx_scales.trainer import Trainer, on_params


@dataclasses.dataclass(frozen=True)
class HERTrainingConfig:
  num_envs: int = 2  # episodes per cycle (baselines: rollout_batch_size 2).
  horizon: int = 300
  cycles: int = 50  # n_cycles (docs/reference-facts.md).
  # n_batches in the maze (docs/reference-facts.md).
  updates_per_cycle: int = 200
  batch_size: int = 256
  # 1e6 transitions (baselines' buffer_size) at T = 300.
  replay_episodes: int = 3333
  # replay_k = 4 relabelled transitions per original one: p = 1 - 1/(1 + 4).
  future_p: float = 0.8
  eval_every: int = 1
  eval_episodes_per_goal: int = 1
  # Coverage's test goals: ch. 4.5 samples feasible goals uniformly; a fixed
  # draw of this many (seeded by 0). 0: the env's own eval_goals() grid.
  num_eval_goals: int = 256
  normalize_observations: bool = True
  # Demonstrations (ch. 4.4), when the trainer is given some: Eq. 4.1's
  # behavioural cloning with this weight, multiplied by bc_anneal after
  # every epoch (the thesis anneals it so the agent can outgrow the expert).
  bc_weight: float = 0.0
  bc_anneal: float = 1.0
  expert_batch: int = 96  # goalGAIL's expert batch (docs/reference-facts.md).
  # Expert relabelling: every expert transition's goal becomes a later state
  # of its own demonstration (Algorithm 7's g_j <- s_{t+k'}).
  expert_relabel: bool = True
  # goalGAIL (Algorithm 7), with a discriminator: the policy's reward is
  # (1 - w) r + w log D(s, s', g), w = gail_weight annealed by gail_anneal
  # per epoch; D takes discriminator_updates steps per cycle on agent and
  # expert batches of expert_batch.
  gail_weight: float = 0.0
  gail_anneal: float = 1.0
  discriminator_updates: int = 100  # goalGAIL's maze (docs/reference-facts.md).


class OffPolicyLearner(NamedTuple):
  """What the loop needs of an off-policy learner.

  init_params(key) -> params (with `obs_stats`);
  optimizer: init(params) and update(params, state, Transitions, key);
  explore / greedy: acting policies for training and evaluation;
  end_cycle(params) -> params after each cycle (target-net update).
  """

  init_params: Callable[[jax.Array], Any]
  optimizer: PolicyOptimizer
  explore: rollout.Policy
  greedy: rollout.Policy
  end_cycle: Callable[[Any], Any]


def ddpg_learner(nets: ddpg.DDPGNets, config: ddpg.DDPGConfig, obs_size: int,
                 action_noise: float = 0.15,
                 random_eps: float = 0.0) -> OffPolicyLearner:
  """DDPG acting with Gaussian noise (HER's baselines: noise_eps) and, with
  probability random_eps, a uniform random action (random_eps)."""

  def explore(params, obs, key):
    noise_key, coin_key, uniform_key = jax.random.split(key, 3)
    action = ddpg.act(nets, params, obs)
    action = jp.clip(action + action_noise * jax.random.normal(
        noise_key, action.shape), -1.0, 1.0)
    uniform = jax.random.uniform(uniform_key, action.shape, minval=-1.0,
                                 maxval=1.0)
    coin = jax.random.uniform(coin_key, action.shape[:-1] + (1,))
    return jp.where(coin < random_eps, uniform, action), {}

  def greedy(params, obs, key):
    del key
    return ddpg.act(nets, params, obs), {}

  return OffPolicyLearner(
      init_params=lambda key: ddpg.init_params(nets, obs_size, key),
      optimizer=ddpg.make_ddpg(nets, config),
      explore=rollout.stateless(explore), greedy=rollout.stateless(greedy),
      end_cycle=lambda params: ddpg.update_targets(params,
                                                   config.target_rate))


def sac_learner(nets: sac.SACNets, config: sac.SACConfig, obs_size: int,
                action_size: int) -> OffPolicyLearner:
  """SAC exploring with its own policy noise; the greedy action is tanh of
  the mean. Targets move every update, so nothing happens per cycle."""

  def explore(params, obs, key):
    return sac.act(nets, params, obs, key), {}

  def greedy(params, obs, key):
    return sac.act(nets, params, obs, key, deterministic=True), {}

  return OffPolicyLearner(
      init_params=lambda key: sac.init_params(nets, obs_size, key, config),
      optimizer=sac.make_sac(nets, config, action_size),
      explore=rollout.stateless(explore), greedy=rollout.stateless(greedy),
      end_cycle=lambda params: params)


@struct.dataclass
class HERTrainState:
  params: Any
  opt_state: Any
  replay: replay.EpisodeReplay
  key: jax.Array
  iteration: jax.Array  # shape=(), int32
  env_steps: jax.Array  # shape=(), float32
  eval_success: jax.Array  # [K] per-goal success of the last evaluation
  bc_weight: jax.Array  # shape=(), the annealed weight of Eq. 4.1
  gail_weight: jax.Array  # shape=(), the annealed delta_GAIL
  demos: replay.EpisodeReplay | None = None  # the expert's, fixed
  discriminator: discriminator_lib.DiscriminatorState | None = None


def gail_reward(reward: jax.Array, log_d: jax.Array,
                gail_weight: jax.Array) -> jax.Array:
  """Algorithm 7's shaped reward: (1 - delta) r + delta log D(s, s', g)."""
  return (1.0 - gail_weight) * reward + gail_weight * log_d


def steps_per_iteration(config: HERTrainingConfig) -> int:
  return config.cycles * config.num_envs * config.horizon


def test_goals(env, num: int) -> jax.Array:
  """[K, G] coverage's fixed goals: `num` uniform feasible draws, or the
  env's eval_goals() grid for num = 0."""
  if num == 0:
    return jp.asarray(env.eval_goals())
  return jax.jit(env.sample_goals, static_argnums=1)(jax.random.PRNGKey(0),
                                                     num)


def coverage_evaluator(env, greedy: rollout.Policy, num_eval_goals: int,
                       horizon: int, default_episodes: int = 1):
  """evaluate(params, key[, episodes]) -> [K] the greedy policy's success
  on each of `test_goals(env, num_eval_goals)`, averaged over episodes."""
  eval_goals = test_goals(env, num_eval_goals)

  def evaluate(params, key: jax.Array,
               episodes: int = default_episodes) -> jax.Array:
    task_key, run_key = jax.random.split(key)
    goals = jp.tile(eval_goals, (episodes, 1))
    tasks = env.make_tasks(task_key, goals)
    traj, _, _ = rollout.run_episodes(env, greedy, params, tasks, run_key,
                                      horizon)
    return rollout.episode_success(traj).reshape(episodes, -1).mean(0)

  return evaluate


def make_her_trainer(env, learner: OffPolicyLearner,
                     config: HERTrainingConfig,
                     make_demos: Callable[[jax.Array], replay.EpisodeReplay]
                     | None = None,
                     discriminator: discriminator_lib.DiscriminatorConfig
                     | None = None) -> Trainer:
  """The `Trainer` of HER, as `curriculum_training.make_curriculum_trainer`'s.

  init(key) -> HERTrainState (empty replay, first evaluation done);
  step(state) -> (state, metrics): one epoch, jittable;
  evaluate(state, key, episodes, deterministic) -> [K] the greedy policy's
    success on the test goals (it ignores `deterministic`);
  env_steps_per_iteration: `steps_per_iteration`; task_metric: coverage.

  make_demos(key) -> the expert's episodes (`demos.collect`), built inside
  init and kept in the state; the learner's update then takes an expert
  batch each step (DDPG: behavioural cloning, Eq. 4.1). With a
  `discriminator` config (and demos) the epoch also trains goalGAIL's D and
  mixes its log D into the reward.
  """
  if env.goal_size == 0:
    raise ValueError('hindsight replay needs a goal-conditioned task')
  if getattr(env.config, 'reward', 'indicator') != 'indicator':
    raise ValueError('hindsight relabelling recomputes Eq. 3.1\'s indicator '
                     'reward; the task must use reward=indicator')
  if config.replay_episodes < config.num_envs:
    raise ValueError(f'replay_episodes ({config.replay_episodes}) must hold '
                     f'one cycle\'s num_envs ({config.num_envs}) episodes')
  if make_demos is not None and config.expert_batch <= 0:
    raise ValueError('expert_batch must be positive with demonstrations')
  if (discriminator is not None or config.bc_weight > 0) and (
      make_demos is None):
    raise ValueError('behavioural cloning and a discriminator need '
                     'demonstrations')
  if not 0.0 <= config.future_p <= 1.0:
    raise ValueError(f'future_p must be in [0, 1], got {config.future_p}')
  obs_size = env.observation_size
  optimizer = learner.optimizer
  if discriminator is not None:
    disc_init, disc_update, log_d = discriminator_lib.make_discriminator(
        discriminator_lib.feature_size(obs_size, env.action_size,
                                       discriminator.use_next_state),
        discriminator)

  def disc_features(params, batch):
    return discriminator_lib.features(
        batch, discriminator.use_next_state,
        lambda obs: normalizer.normalize(params.obs_stats, obs))

  def expert_sample(demos, key, size):
    return replay.sample(demos, key, size,
                         1.0 if config.expert_relabel else 0.0,
                         env.goal_reached, env.obs_with_goal)

  def sample(buffer, key, size):
    return replay.sample(buffer, key, size, config.future_p,
                         env.goal_reached, env.obs_with_goal)

  evaluate = coverage_evaluator(env, learner.greedy, config.num_eval_goals,
                                config.horizon, config.eval_episodes_per_goal)

  def init(key: jax.Array) -> HERTrainState:
    key, param_key, eval_key = jax.random.split(key, 3)
    params = learner.init_params(param_key)
    if not config.normalize_observations:
      params = params.replace(obs_stats=normalizer.identity(obs_size))
    buffer = replay.init(config.replay_episodes, config.horizon, obs_size,
                         env.action_size, env.goal_size)
    demos = disc = None
    if make_demos is not None:
      key, demo_key = jax.random.split(key)
      demos = make_demos(demo_key)
    if discriminator is not None:
      key, disc_key = jax.random.split(key)
      disc = disc_init(disc_key)
    return HERTrainState(params, optimizer.init(params), buffer, key,
                         jp.zeros((), jp.int32), jp.zeros(()),
                         evaluate(params, eval_key),
                         jp.asarray(config.bc_weight, jp.float32),
                         jp.asarray(config.gail_weight, jp.float32), demos,
                         disc)

  def gradient_step(buffer, fixed, carry, key):
    demos, bc_weight, gail_weight, disc = fixed
    params, opt_state = carry
    sample_key, update_key, expert_key = jax.random.split(key, 3)
    batch = sample(buffer, sample_key, config.batch_size)
    extra = {}
    if disc is not None:
      batch = batch.replace(reward=gail_reward(
          batch.reward, log_d(disc.params, disc_features(params, batch)),
          gail_weight))
    if config.bc_weight > 0:
      extra['expert'] = expert_sample(demos, expert_key, config.expert_batch)
      extra['bc_weight'] = bc_weight
    params, opt_state, metrics = optimizer.update(params, opt_state, batch,
                                                  update_key, **extra)
    return (params, opt_state), metrics

  def disc_step(buffer, demos, params, disc, key):
    agent_key, expert_key, update_key = jax.random.split(key, 3)
    agent = sample(buffer, agent_key, config.expert_batch)
    expert = expert_sample(demos, expert_key, config.expert_batch)
    return disc_update(disc, disc_features(params, agent),
                       disc_features(params, expert), update_key)

  def cycle(weights, carry, key):
    demos, bc_weight, gail_weight = weights
    params, opt_state, buffer, disc = carry
    goal_key, task_key, run_key, stats_key, update_key = jax.random.split(
        key, 5)
    goals = env.sample_goals(goal_key, config.num_envs)
    tasks = env.make_tasks(task_key, goals)
    traj, final, _ = rollout.run_episodes(env, learner.explore, params, tasks,
                                          run_key, config.horizon)
    buffer = replay.add_trajectory(buffer, traj, final.obs, goals)
    if config.normalize_observations:
      # The statistics see relabelled goals, as the critic's inputs do.
      seen = sample(buffer, stats_key, config.num_envs * config.horizon)
      params = params.replace(obs_stats=normalizer.update(
          params.obs_stats, seen.obs, jp.ones(seen.obs.shape[:1])))
    disc_metrics = {}
    if disc is not None:
      disc_key, update_key = jax.random.split(update_key)
      disc, disc_metrics = jax.lax.scan(
          lambda d, k: disc_step(buffer, demos, params, d, k), disc,
          jax.random.split(disc_key, config.discriminator_updates))
    fixed = (demos, bc_weight, gail_weight, disc)
    (params, opt_state), metrics = jax.lax.scan(
        lambda c, k: gradient_step(buffer, fixed, c, k),
        (params, opt_state),
        jax.random.split(update_key, config.updates_per_cycle))
    params = learner.end_cycle(params)
    metrics = jax.tree.map(jp.mean, dict(metrics, **disc_metrics))
    metrics['train_success'] = jp.mean(rollout.episode_success(traj))
    return (params, opt_state, buffer, disc), metrics

  def step(state: HERTrainState):
    key, cycle_key, eval_key = jax.random.split(state.key, 3)
    weights = (state.demos, state.bc_weight, state.gail_weight)
    (params, opt_state, buffer, disc), metrics = jax.lax.scan(
        lambda c, k: cycle(weights, c, k),
        (state.params, state.opt_state, state.replay, state.discriminator),
        jax.random.split(cycle_key, config.cycles))
    iteration = state.iteration + 1
    eval_success = sweep.cond(
        iteration % config.eval_every == 0,
        lambda: evaluate(params, eval_key), lambda: state.eval_success)
    env_steps = state.env_steps + steps_per_iteration(config)
    new_state = HERTrainState(
        params, opt_state, buffer, key, iteration, env_steps, eval_success,
        state.bc_weight * config.bc_anneal,
        state.gail_weight * config.gail_anneal, state.demos, disc)
    metrics = jax.tree.map(jp.mean, metrics)
    if disc is not None:
      metrics['gail_weight'] = state.gail_weight
    if config.bc_weight > 0:
      metrics['bc_weight'] = state.bc_weight
    metrics.update({
        'coverage': jp.mean(eval_success),
        'eval_iteration': last_eval_iteration(iteration, config.eval_every),
        'replay_episodes': buffer.num_episodes.astype(jp.float32),
        'env_steps': env_steps, 'iteration': iteration,
        'eval_success': eval_success})
    return new_state, metrics

  return Trainer(init=init, step=step,
                 evaluate=on_params(evaluate, greedy_only=True),
                 env_steps_per_iteration=steps_per_iteration(config),
                 task_metric='coverage')
