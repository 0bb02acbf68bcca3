"""On-policy training on an env's own task distribution, one jittable iteration.

No curriculum: every iteration plays `num_envs` episodes of tasks the env
draws itself, then takes one policy-optimiser step. SNN pretraining (a
latent in the policy's carry plus the MI bonus) and managers over frozen
skills (a hierarchized env) are this loop with a different acting policy,
batch transform or env.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jp
from flax import struct

from mjx_scales import agent, networks, normalizer, rollout
from mjx_scales.optimizers import PolicyOptimizer
from mjx_scales.trainer import Trainer

# transform(traj, final_obs) -> (traj, final_obs, metrics): rewrites the
# batch before advantages (e.g. adds a reward bonus, appends a latent).
Transform = Callable[[rollout.Trajectory, jax.Array],
                     tuple[rollout.Trajectory, jax.Array, dict]]


@dataclasses.dataclass(frozen=True)
class TaskTrainingConfig:
  num_envs: int = 100
  horizon: int = 500
  gamma: float = 0.99
  gae_lambda: float = 1.0  # rllab's default.
  # rllab feeds raw observations.
  normalize_observations: bool = False
  # rllab ends the return at the time limit.
  bootstrap_truncation: bool = False

  def validate(self) -> None:
    """Raises ValueError, one line, on a setting out of range (horizon 0
    stands for the task's own episode length)."""
    if self.num_envs <= 0:
      raise ValueError(f'num_envs must be a positive integer, got '
                       f'{self.num_envs}')
    if self.horizon < 0:
      raise ValueError('horizon and sim_dt must be >= 0 (0: the task '
                       'default)')
    for name in ('gamma', 'gae_lambda'):
      if not 0.0 < getattr(self, name) <= 1.0:
        raise ValueError(f'{name} must be in (0, 1], got '
                         f'{getattr(self, name)}')


@struct.dataclass
class TaskTrainState:
  params: Any  # agent.AgentParams, or a hierarchy's per-level params
  opt_state: Any
  key: jax.Array
  iteration: jax.Array  # shape=(), int32
  env_steps: jax.Array  # shape=(), float32


def _no_transform(traj, final_obs):
  return traj, final_obs, {}


def make_task_trainer(env, nets: networks.ActorCritic,
                      optimizer: PolicyOptimizer, config: TaskTrainingConfig,
                      policy: rollout.Policy | None = None,
                      transform: Transform = _no_transform,
                      input_size: int | None = None,
                      fix_stats: Callable | None = None,
                      init_params: Callable | None = None,
                      make_batch: Callable | None = None,
                      eval_policies: dict[bool, rollout.Policy] | None = None,
                      task_metric: str = 'return',
                      steps_per_env_step: int = 1) -> Trainer:
  """The `Trainer` of on-policy training on the env's own tasks:
  init(key) -> TaskTrainState; step(state) -> (state, metrics); evaluate
  (`make_return_evaluator`) -> [1] the mean return of fresh episodes.

  Args:
    nets: the actor-critic (None when init_params, make_batch and policy
      are all given, e.g. a hierarchy with one per level).
    policy: the acting policy (default: `agent.make_policy(nets)`).
    transform: the batch rewrite before advantages.
    input_size: what the networks see (default: the env's observation).
    fix_stats: applied to the observation statistics after each update
      (e.g. to keep a one-hot input raw).
    init_params: key -> params (default: `agent.init_params`).
    make_batch: (params, traj, final_obs, bootstrap [B]) -> the optimiser's
      batch (default: `agent.make_batch` with the config's gamma, lambda).
    eval_policies: deterministic -> the policy `evaluate` acts with
      (default: the nets' sampled policy and its mode, when `policy` is the
      default; with another `policy` and none given, the Trainer has no
      evaluate).
    task_metric: the headline metric ('return'; any key of step's metrics).
    steps_per_env_step: robot steps one env step simulates (a manager's
      env over frozen skills: its switch time), for env_steps_per_iteration;
      the state's own env_steps counts env steps.
  """
  if eval_policies is None and policy is None:
    eval_policies = {d: agent.make_policy(nets, d) for d in (False, True)}
  policy = policy or agent.make_policy(nets)
  input_size = input_size or env.observation_size
  if make_batch is not None and config.normalize_observations:
    raise ValueError('observation normalisation needs the default batch')

  def default_init(key):
    params = agent.init_params(nets, input_size, key)
    if not config.normalize_observations:
      params = params.replace(obs_stats=normalizer.identity(input_size))
    return params

  def default_batch(params, traj, final_obs, bootstrap):
    return agent.make_batch(nets, params, traj, final_obs, bootstrap,
                            config.gamma, config.gae_lambda, True)

  init_params = init_params or default_init
  make_batch = make_batch or default_batch

  def init(key: jax.Array) -> TaskTrainState:
    key, param_key = jax.random.split(key)
    params = init_params(param_key)
    return TaskTrainState(params, optimizer.init(params), key,
                          jp.zeros((), jp.int32), jp.zeros(()))

  def step(state: TaskTrainState):
    key, task_key, run_key, update_key = jax.random.split(state.key, 4)
    tasks = jax.vmap(env.sample_task)(jax.random.split(task_key,
                                                       config.num_envs))
    traj, final, alive = rollout.run_episodes(env, policy, state.params, tasks,
                                              run_key, config.horizon)
    episode_return = jp.mean(rollout.episode_return(traj))
    steps = jp.mean(jp.sum(traj.valid, 0))
    shaped, final_obs, extra = transform(traj, final.obs)
    bootstrap = alive if config.bootstrap_truncation else jp.zeros_like(alive)
    batch = make_batch(state.params, shaped, final_obs, bootstrap)
    params, opt_state, opt_metrics = optimizer.update(
        state.params, state.opt_state, batch, update_key)
    if config.normalize_observations:
      params = agent.update_obs_stats(params, batch)
      if fix_stats is not None:
        params = params.replace(obs_stats=fix_stats(params.obs_stats))
    env_steps = state.env_steps + config.num_envs * config.horizon
    iteration = state.iteration + 1
    metrics = dict(opt_metrics, **extra)
    metrics.update({'return': episode_return, 'episode_steps': steps,
                    'success': jp.mean(rollout.episode_success(traj)),
                    'env_steps': env_steps, 'iteration': iteration})
    return TaskTrainState(params, opt_state, key, iteration,
                          env_steps), metrics

  evaluate = None
  if eval_policies is not None:
    evaluate = make_return_evaluator(env, eval_policies, config.horizon)
  return Trainer(init=init, step=step, evaluate=evaluate,
                 env_steps_per_iteration=(config.num_envs * config.horizon *
                                          steps_per_env_step),
                 task_metric=task_metric)


def make_return_evaluator(env, policies: dict[bool, rollout.Policy],
                          horizon: int):
  """evaluate(state, key, episodes, deterministic) -> [1] mean return.

  The env's own task distribution is the one test point: the undiscounted
  return over `horizon` steps averaged over `episodes` fresh tasks (HiPPO's
  Table 2.1: 25 rollouts), from the TaskTrainState's params. `policies`
  maps `deterministic` to the acting policy (sampled, or each level's
  mode).
  """

  def evaluate(state: TaskTrainState, key: jax.Array, episodes: int,
               deterministic: bool) -> jax.Array:
    task_key, run_key = jax.random.split(key)
    tasks = jax.vmap(env.sample_task)(jax.random.split(task_key, episodes))
    traj, _, _ = rollout.run_episodes(env, policies[deterministic],
                                      state.params, tasks, run_key, horizon)
    return jp.mean(rollout.episode_return(traj))[None]

  return evaluate
