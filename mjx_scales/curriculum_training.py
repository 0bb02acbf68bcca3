"""One outer iteration of curriculum training as a pure function.

Algorithm 4 (goals) and Algorithm 5 (starts) of the thesis share this loop,
with any curriculum in the task-generation slot: propose points (goals, or
start states: see `task_spaces`), run `policy_iterations` policy updates on
episodes that cycle through them, estimate each point's success rate R from
those same episodes, and hand the rates back to the curriculum. The headline
metric (coverage, Eq. 3.3, or mean success from rho_0, A.4) is evaluated
in-graph on the space's fixed test points every `eval_every` iterations.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jp
from flax import struct

from mjx_scales import agent, networks, normalizer, rollout, sweep
from mjx_scales import task_spaces
from mjx_scales.curricula.base import Curriculum, Feedback, PolicyView
from mjx_scales.optimizers import PolicyOptimizer
from mjx_scales import trainer as trainer_lib
from mjx_scales.trainer import Trainer


@dataclasses.dataclass(frozen=True)
class CurriculumTrainingConfig:
  # Envs per policy iteration, each `horizon` steps: 64 x 400 is close to
  # rllab's 20k-step batch (A.3), the goal presets' default.
  num_envs: int = 64
  horizon: int = 400
  # Tasks queued per env: an env whose episode ends early starts the next
  # (rllab's batch of steps, not of episodes). 1: one episode per env.
  episodes_per_env: int = 1
  policy_iterations: int = 5  # A.3: 5 policy iterations per outer iteration.
  gamma: float = 0.998  # A.3.
  gae_lambda: float = 0.995  # A.3.
  bootstrap_truncation: bool = False  # rllab ends the return at the horizon.
  eval_every: int = 5
  eval_episodes_per_goal: int = 1
  eval_deterministic: bool = False
  bootstrap_points: int = 1000  # visited states that seed the curriculum.
  # Running mean/std of observations. Off: the networks see raw observations,
  # as in rllab; the stats' own shift is outside TRPO's trust region.
  normalize_observations: bool = True
  # 'training': R_g from the policy-training rollouts (the thesis's
  # approximation); 'fresh': `label_episodes` new rollouts per goal with the
  # updated policy (A.3's "Goal GAN true label").
  label_source: str = 'training'
  label_episodes: int = 3

  def validate(self) -> None:
    """Raises ValueError, one line, on a setting out of range (horizon 0
    stands for the task's own episode length, see `resolve_horizon`)."""
    for name in ('num_envs', 'episodes_per_env', 'policy_iterations',
                 'eval_every', 'label_episodes'):
      if getattr(self, name) <= 0:
        raise ValueError(f'{name} must be a positive integer, got '
                         f'{getattr(self, name)}')
    if self.horizon < 0:
      raise ValueError(f'horizon must be >= 0 (0: task default), got '
                       f'{self.horizon}')
    for name in ('gamma', 'gae_lambda'):
      if not 0.0 < getattr(self, name) <= 1.0:
        raise ValueError(f'{name} must be in (0, 1], got '
                         f'{getattr(self, name)}')
    if self.label_source not in ('training', 'fresh'):
      raise ValueError(f'unknown label_source {self.label_source!r}; choose '
                       'from training, fresh')


def last_eval_iteration(iteration, eval_every: int):
  """The iteration whose evaluation a record at `iteration` carries.

  Works on ints and on traced arrays alike.
  """
  return iteration - iteration % eval_every


@struct.dataclass
class CurriculumTrainState:
  params: agent.AgentParams
  opt_state: Any
  curriculum: Any
  key: jax.Array
  iteration: jax.Array  # shape=(), int32
  env_steps: jax.Array  # shape=(), float32 (int32 overflows on long runs)
  eval_success: jax.Array  # [K] per-goal success of the last evaluation


def curriculum_batch(curriculum: Curriculum, env,
                     space: task_spaces.TaskSpace | None = None) -> int:
  """How many points the curriculum proposes per outer iteration (static)."""
  size = space.point_size if space is not None else env.goal_size
  state = jax.eval_shape(curriculum.init, jax.random.PRNGKey(0),
                         jp.zeros((8, size)))
  goals, _ = jax.eval_shape(curriculum.propose, state, jax.random.PRNGKey(0))
  return goals.shape[0]


def success_rate(hits: jax.Array, tries: jax.Array) -> jax.Array:
  """[G] R_g: successes over episodes per goal (0 for goals never tried)."""
  return hits / jp.maximum(tries, 1.0)


def progress_returns(hits: jax.Array, tries: jax.Array):
  """Success before and after the policy updates, per goal (A.3).

  Learning progress needs each goal's success "before the policy update and
  after the policy update". A goal's "before" is the first policy iteration
  that tried it and its "after" the later ones, so a goal first tried late
  is not counted as 0 before. A goal without both gets the same value twice:
  its progress is 0, not its success.

  Args:
    hits, tries: [P, G] successes and finished episodes per policy iteration.

  Returns:
    (returns_before, returns_after), each [G].
  """
  tried = tries > 0
  first = jp.argmax(tried, 0)  # 0 for a goal never tried; masked below.
  order = jp.arange(tries.shape[0])[:, None]
  before_mask = (order == first) & tried
  after_mask = order > first
  count = lambda x, mask: jp.sum(x * mask, 0)
  before_tries, after_tries = count(tries, before_mask), count(tries,
                                                               after_mask)
  before = success_rate(count(hits, before_mask), before_tries)
  after = success_rate(count(hits, after_mask), after_tries)
  measured = (before_tries > 0) & (after_tries > 0)
  overall = success_rate(jp.sum(hits, 0), jp.sum(tries, 0))
  after = jp.where(measured, after, overall)
  return jp.where(measured, before, after), after


def steps_per_iteration(config: CurriculumTrainingConfig,
                        curriculum: Curriculum, env,
                        space: task_spaces.TaskSpace | None = None) -> int:
  """Env steps one outer iteration simulates for training and labelling.

  Evaluation rollouts are not counted (they are the metric). The rejection
  oracle's labelling rollouts are not counted either: the thesis reports the
  oracle as an upper bound whose cost is off the plot.
  """
  episodes = config.policy_iterations * config.num_envs
  if config.label_source == 'fresh':
    episodes += config.label_episodes * curriculum_batch(curriculum, env,
                                                         space)
  return episodes * config.horizon


def make_curriculum_trainer(env, nets: networks.ActorCritic,
                            optimizer: PolicyOptimizer, curriculum: Curriculum,
                            config: CurriculumTrainingConfig,
                            space: task_spaces.TaskSpace | None = None
                            ) -> Trainer:
  """The `Trainer` of curriculum training.

  init(key) -> CurriculumTrainState
  step(state) -> (state, metrics): one outer iteration, jittable.
  evaluate(state, key, episodes, deterministic) -> [K] per-point success on
    space.eval_points, the mean over `episodes` episodes per point.
  env_steps_per_iteration: `steps_per_iteration`.
  task_metric: the space's ('coverage' for goals, 'success_rho0' for
    starts).

  `space` says what the curriculum's points are (default: goals).
  """
  space = space or task_spaces.goal_space(env)
  obs_size = env.observation_size
  policy = agent.make_policy(nets)
  eval_policy = agent.make_policy(nets, config.eval_deterministic)
  eval_goals = space.eval_points
  names = {'goal': ('goals', 'goal_returns', 'goal_tries'),
           'start': ('starts', 'start_returns', 'start_tries')}[space.kind]
  if config.label_source not in ('training', 'fresh'):
    raise ValueError(f'label_source must be training or fresh, got '
                     f'{config.label_source!r}')
  steps = steps_per_iteration(config, curriculum, env, space)

  def fresh_success_rates(params, goals, key, episodes, acting=eval_policy):
    """[K] mean success of `episodes` fresh episodes on each goal [K, d]."""
    tiled = jp.tile(goals, (episodes, 1))
    task_key, run_key = jax.random.split(key)
    tasks = space.to_tasks(task_key, tiled)
    traj, _, _ = rollout.run_episodes(env, acting, params, tasks, run_key,
                                      config.horizon)
    return rollout.episode_success(traj).reshape(episodes, -1).mean(0)

  def evaluate(params: agent.AgentParams, key: jax.Array,
               episodes: int = config.eval_episodes_per_goal,
               deterministic: bool = config.eval_deterministic) -> jax.Array:
    # episodes and deterministic are static (shapes, the acting rule).
    acting = (eval_policy if deterministic == config.eval_deterministic
              else agent.make_policy(nets, deterministic))
    return fresh_success_rates(params, eval_goals, key, episodes, acting)

  def bootstrap_points(params, key):
    if space.kind == 'start':
      # Algorithm 5: the curriculum starts from [s_g] alone.
      return jp.broadcast_to(space.seed_points,
                             (config.bootstrap_points, space.point_size))
    # A.3: the initial policy, run on goals uniform over the goal space.
    goal_key, task_key, run_key, pick_key = jax.random.split(key, 4)
    goals = env.sample_goal_space(goal_key, config.num_envs)
    tasks = env.make_tasks(task_key, goals)
    traj, _, _ = rollout.run_episodes(env, policy, params, tasks, run_key,
                                      config.horizon)
    visited = traj.metrics['achieved_goal'].reshape(-1, env.goal_size)
    weights = traj.valid.reshape(-1)
    pick = jax.random.choice(pick_key, visited.shape[0],
                             (config.bootstrap_points,), p=weights / jp.sum(
                                 weights))
    return visited[pick]

  def init(key: jax.Array) -> CurriculumTrainState:
    key, param_key, boot_key, cur_key, eval_key = jax.random.split(key, 5)
    params = agent.init_params(nets, obs_size, param_key)
    if not config.normalize_observations:
      params = params.replace(obs_stats=normalizer.identity(obs_size))
    points = bootstrap_points(params, boot_key)
    return CurriculumTrainState(
        params=params, opt_state=optimizer.init(params),
        curriculum=curriculum.init(cur_key, points), key=key,
        iteration=jp.zeros((), jp.int32), env_steps=jp.zeros(()),
        eval_success=evaluate(params, eval_key))

  def policy_iteration(goals, carry, inputs):
    params, opt_state = carry
    key, offset = inputs
    task_key, run_key, update_key = jax.random.split(key, 3)
    num_goals, queue = goals.shape[0], config.episodes_per_env
    # Env b's first episode cycles through the goals as the policy
    # iterations go; its queued ones continue the cycle after all of them.
    slots = jp.arange(config.num_envs)[:, None]
    later = jp.arange(queue)[None, :] * config.num_envs * (
        config.policy_iterations)
    goal_index = (slots + offset + later) % num_goals  # [B, E]
    tasks = space.to_tasks(task_key, goals[goal_index.reshape(-1)])
    tasks = jax.tree.map(
        lambda x: x.reshape(goal_index.shape + x.shape[1:]), tasks)
    traj, final, alive = rollout.run_task_queues(env, policy, params, tasks,
                                                 run_key, config.horizon)
    cut = rollout.cut_episode(traj, alive)
    # rllab ends the return at the time limit; an episode cut by the batch
    # instead continues past it, so its value is bootstrapped.
    bootstrap = alive if config.bootstrap_truncation else cut[-1]
    batch = agent.make_batch(nets, params, traj, final.obs, bootstrap,
                             config.gamma, config.gae_lambda, True)
    params, opt_state, opt_metrics = optimizer.update(params, opt_state, batch,
                                                      update_key)
    if config.normalize_observations:
      params = agent.update_obs_stats(params, batch)
    ends = rollout.episode_ends(traj, alive)
    step_goal = jp.take_along_axis(goal_index, traj.episode.T, 1).T  # [T, B]
    count = lambda x: jax.ops.segment_sum(x.reshape(-1), step_goal.reshape(-1),
                                          num_goals)
    hits, tries = count(traj.hit * ends), count(ends)
    # Steps each finished episode ran (to success, failure or the horizon).
    steps_taken = count(traj.valid * (1.0 - cut))
    # Where each goal's latest finished episode ended, in goal space
    # (SAGG-RIAC's y_f); start points (qpos) need not be goal-sized.
    final_points = traj.metrics['achieved_goal']
    where = jp.where(ends > 0, step_goal, num_goals).reshape(-1)
    achieved = jp.zeros((num_goals, final_points.shape[-1])).at[where].set(
        final_points.reshape(-1, final_points.shape[-1]), mode='drop')
    metrics = dict(opt_metrics, train_success=jp.sum(hits) / jp.maximum(
        jp.sum(tries), 1.0), valid_steps=jp.sum(traj.valid),
                   episodes=jp.sum(tries))
    return (params, opt_state), (hits, tries, achieved, steps_taken, metrics)

  def propose(state: CurriculumTrainState, key):
    # The rejection oracle labels its candidates with fresh rollouts; the
    # closure is traced only by a curriculum that calls it.
    view = PolicyView(
        params=state.params,
        estimate_returns=lambda goals, k: fresh_success_rates(
            state.params, goals, k, config.label_episodes, policy))
    return curriculum.propose(state.curriculum, key, view)

  def step(state: CurriculumTrainState):
    key, propose_key, inner_key, update_key, eval_key, label_key = (
        jax.random.split(state.key, 6))
    goals, cur_state = propose(state, propose_key)
    offsets = jp.arange(config.policy_iterations) * config.num_envs
    (params, opt_state), (hits, tries, achieved, steps_taken, metrics) = (
        jax.lax.scan(
            lambda c, x: policy_iteration(goals, c, x),
            (state.params, state.opt_state),
            (jax.random.split(inner_key, config.policy_iterations), offsets)))
    total_tries = jp.sum(tries, 0)
    returns = success_rate(jp.sum(hits, 0), total_tries)
    if config.label_source == 'fresh':
      returns = fresh_success_rates(params, goals, label_key,
                                    config.label_episodes, policy)
    # Every field is filled; XLA drops those the curriculum does not read.
    returns_before, returns_after = progress_returns(hits, tries)
    tried = tries > 0
    latest = jp.argmax(tried * jp.arange(1, tried.shape[0] + 1)[:, None], 0)
    feedback = Feedback(
        returns=returns, returns_before=returns_before,
        returns_after=returns_after,
        achieved=achieved[latest, jp.arange(goals.shape[0])],
        episode_steps=jp.sum(steps_taken, 0) / jp.maximum(total_tries, 1.0))
    cur_state, cur_metrics = curriculum.update(cur_state, update_key, goals,
                                               feedback)
    iteration = state.iteration + 1
    # sweep.cond: a seed sweep evaluates only on eval iterations too.
    eval_success = sweep.cond(
        iteration % config.eval_every == 0,
        lambda: evaluate(params, eval_key), lambda: state.eval_success)
    env_steps = state.env_steps + steps
    new_state = CurriculumTrainState(params, opt_state, cur_state, key,
                                     iteration, env_steps, eval_success)
    metrics = jax.tree.map(jp.mean, metrics)
    metrics.update({f'curriculum/{k}': v for k, v in cur_metrics.items()})
    # The metric is measured every eval_every iterations and carried in
    # between; eval_iteration says when this value was measured.
    metrics.update({space.metric: jp.mean(eval_success),
                    'eval_iteration': last_eval_iteration(iteration,
                                                          config.eval_every),
                    'env_steps': env_steps, 'iteration': iteration})
    # Non-scalars: kept for the thesis's plots.
    metrics.update({names[0]: goals, names[1]: returns,
                    names[2]: total_tries, 'eval_success': eval_success})
    return new_state, metrics

  return Trainer(init=init, step=step,
                 evaluate=trainer_lib.on_params(evaluate),
                 env_steps_per_iteration=steps, task_metric=space.metric,
                 env_batch=config.num_envs)
