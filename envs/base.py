"""The task API: MJX environments whose every episode is a caller-chosen task.

An env is a Brax `Env` (so Brax's training wrappers drive it unchanged) whose
`reset(key, task)` places the episode at a given start state and goal. A
`Task` is a pytree the caller builds on the device, one per env and episode;
`reset(key)` with no task draws one from the env's own task distribution.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable

import jax
import jax.numpy as jp
import mujoco
import numpy as np
from brax.envs import base as brax_base
from flax import struct
from mujoco import mjx

from envs import c_physics
from envs import tuning as tuning_lib


@struct.dataclass
class Task:
  """What one episode asks for.

  Attributes:
    goal: [goal_size] target in goal space; size 0 for tasks with no goal.
    qpos: [nq] start configuration.
    qvel: [nv] start velocity.
  """

  goal: jax.Array
  qpos: jax.Array
  qvel: jax.Array


@struct.dataclass
class State(brax_base.State):
  """Brax's env state; `data` is the MJX data (Playground's name for it)."""

  @property
  def data(self) -> mjx.Data:
    return self.pipeline_state


@dataclasses.dataclass(frozen=True)
class EnvConfig:
  """Settings shared by every task env. Subclasses add their own fields."""

  ctrl_dt: float = 0.02
  sim_dt: float = 0.02
  episode_length: int = 500
  # 'indicator' (Eq. 3.1), 'l2' (negative distance), or 'indicator_l2': the
  # indicator with the distance as an added penalty (Fig. A.17).
  reward: str = 'indicator'
  # Who steps the model: 'mjx', 'c' (MuJoCo C on the host, envs/c_physics.py)
  # or 'auto' ('c' where JAX runs on the CPU); the env keeps the resolved one.
  physics: str = 'auto'
  # The task's MJX performance settings (envs/tuning.py); False: the model
  # as written in its MJCF.
  mjx_tuning: bool = True

  @property
  def n_substeps(self) -> int:
    return int(round(self.ctrl_dt / self.sim_dt))


class MjxTaskEnv(brax_base.Env):
  """Base class: an MJX model, a task distribution and pure reset/step.

  Subclasses set `config_class` and implement `_build_mjcf`, `_get_obs`,
  `_ctrl_from_action`, `sample_task` and, for goal tasks, the goal methods.
  """

  config_class: type[EnvConfig] = EnvConfig
  # physics='auto' keeps MJX on a CPU host (c_physics.resolve).
  mjx_faster_on_cpu: bool = False

  def __init__(self, config: EnvConfig | None = None, **overrides: Any):
    config = config or self.config_class()
    if overrides:
      config = dataclasses.replace(config, **overrides)
    config = dataclasses.replace(config, physics=c_physics.resolve(
        config.physics, self.mjx_faster_on_cpu))
    self.config = config
    self.mj_model = self._build_mjmodel()
    self.mj_model.opt.timestep = config.sim_dt
    # This process's device: MJX's default, jax.devices()[0], belongs to
    # process 0 in a multi-process run.
    self.mjx_model = mjx.put_model(self.mj_model,
                                   device=jax.local_devices()[0])
    # MuJoCo C's batches copy the model at their first call, after
    # `_post_init` (which may still edit it).
    self.c_physics = (c_physics.CPhysics(self.mj_model)
                      if config.physics == 'c' else None)
    self._init_qpos = jp.asarray(self.mj_model.qpos0)
    self._post_init()
    # Traced once per env and input shape, not once per call site: a
    # program resets and steps its env in several places (training
    # rollouts, evaluation, Brownian expansion), and tracing MJX takes
    # seconds each time. XLA inlines the calls (the steady rate is as before).
    # Subclasses extend `_reset` and `_step`, so all of a step is inside.
    self._jit_reset = jax.jit(self._reset)
    self._jit_step = jax.jit(self._step)

  # -- model ---------------------------------------------------------------

  def _build_mjmodel(self) -> mujoco.MjModel:
    return tuning_lib.build(
        self.mjcf(), self.mjx_tuning() if self.config.mjx_tuning else None)

  def mjx_tuning(self) -> tuning_lib.MjxTuning | None:
    """The model's MJX performance settings (envs/tuning.py); None: none."""
    return None

  def mjcf(self) -> str:
    """The MJCF text of this env's model."""
    raise NotImplementedError

  def _post_init(self) -> None:
    """Caches ids and constants after the model is built."""

  # -- the Brax Env contract ---------------------------------------------

  def reset(self, rng: jax.Array, task: Task | None = None) -> State:
    """Starts an episode on `task` (drawn from the env's distribution if None)."""
    return self._jit_reset(rng, task)

  def step(self, state: State, action: jax.Array) -> State:
    """Applies `action` in [-1, 1]^action_size for one control step."""
    return self._jit_step(state, action)

  def _reset(self, rng: jax.Array, task: Task | None) -> State:
    rng, task_key = jax.random.split(rng)
    if task is None:
      task = self.sample_task(task_key)
    data = mjx.make_data(self.mjx_model)
    # The state takes the model's dtype whatever a task's arrays are (the
    # arm's s_g is float32): a float64 run must not step float32 state.
    dtype = data.qpos.dtype
    data = data.replace(qpos=jp.asarray(task.qpos, dtype),
                        qvel=jp.asarray(task.qvel, dtype),
                        ctrl=jp.zeros(self.mjx_model.nu, dtype))
    data = self._forward(self._place(data, task))
    # Brax's wrappers sum metrics per episode and assume scalars, so the
    # achieved goal f(s) (a vector) rides in info.
    info = {'task': task, 'rng': rng, 'success': jp.zeros((), jp.float32),
            'achieved_goal': self.achieved_goal(data)}
    obs = self._get_obs(data, info)
    metrics = {'distance': self._distance(data, task)}
    zero = jp.zeros((), jp.float32)
    return State(data, obs, zero, zero, metrics, info)

  def _step(self, state: State, action: jax.Array) -> State:
    data = state.pipeline_state
    data = data.replace(ctrl=self._ctrl_from_action(action, data))

    data = self._physics_step(data, self.config.n_substeps)
    data = self._post_step(data)
    task = state.info['task']
    success = self.is_success(data, task).astype(jp.float32)
    reward = self._reward(data, task, success)
    done = jp.maximum(success, self._failure(data).astype(jp.float32))
    info = dict(state.info, success=success,
                achieved_goal=self.achieved_goal(data))
    obs = self._get_obs(data, info)
    metrics = dict(state.metrics, distance=self._distance(data, task))
    return state.replace(pipeline_state=data, obs=obs, reward=reward,
                         done=done, metrics=metrics, info=info)

  def _forward(self, data: mjx.Data) -> mjx.Data:
    """The derived fields of `data` at its state (mj_forward)."""
    if self.c_physics is not None:
      return self.c_physics.forward(data)
    return mjx.forward(self.mjx_model, data)

  def _physics_step(self, data: mjx.Data, nstep: int) -> mjx.Data:
    """`nstep` physics steps of `data` by the config's backend."""
    if self.c_physics is not None:
      return self.c_physics.step(data, nstep)

    def substep(d, _):
      return mjx.step(self.mjx_model, d), None

    return jax.lax.scan(substep, data, None, length=nstep)[0]

  @functools.cached_property
  def observation_size(self) -> int:
    # Cached: each call traces a whole reset (seconds for the arm).
    state = jax.eval_shape(self.reset, jax.random.PRNGKey(0))
    return state.obs.shape[-1]

  @property
  def action_size(self) -> int:
    return self.mj_model.nu

  @property
  def backend(self) -> str:
    return 'mjx'

  @property
  def dt(self) -> float:
    return self.config.ctrl_dt

  # -- hooks ---------------------------------------------------------------

  def _place(self, data: mjx.Data, task: Task) -> mjx.Data:
    """Hook placing the task's scene before the first forward pass (e.g.
    mocap bodies at the goal)."""
    del task
    return data

  def _position_targets(self, action: jax.Array, data: mjx.Data,
                        max_step: float) -> jax.Array:
    """Position-servo controls qpos[:nu] + max_step * clip(action, -1, 1),
    within the actuators' ranges (one servo per leading joint)."""
    nu = self.mjx_model.nu
    target = data.qpos[:nu] + max_step * jp.clip(action, -1.0, 1.0)
    low = jp.asarray(self.mj_model.actuator_ctrlrange[:, 0])
    high = jp.asarray(self.mj_model.actuator_ctrlrange[:, 1])
    return jp.clip(target, low, high)

  def _ctrl_from_action(self, action: jax.Array,
                        data: mjx.Data) -> jax.Array:
    """Maps [-1, 1] actions onto the actuators' control range (`data`:
    the state the action is taken in, for relative controllers)."""
    del data
    low = jp.asarray(self.mj_model.actuator_ctrlrange[:, 0])
    high = jp.asarray(self.mj_model.actuator_ctrlrange[:, 1])
    action = jp.clip(action, -1.0, 1.0)
    return low + (action + 1.0) * 0.5 * (high - low)

  def _post_step(self, data: mjx.Data) -> mjx.Data:
    """Hook for state projections after physics (e.g. velocity clipping)."""
    return data

  def _get_obs(self, data: mjx.Data, info: dict) -> jax.Array:
    raise NotImplementedError

  def _failure(self, data: mjx.Data) -> jax.Array:
    """Early termination other than success (e.g. the Ant flipping)."""
    return jp.zeros((), bool)

  def _reward(self, data: mjx.Data, task: Task, success: jax.Array):
    if self.config.reward == 'l2':
      return -self._distance(data, task)
    if self.config.reward == 'indicator_l2':
      return success - self._distance(data, task)
    return success

  def _distance(self, data: mjx.Data, task: Task) -> jax.Array:
    if self.goal_size == 0:
      return jp.zeros((), jp.float32)
    return self.goal_distance(self.achieved_goal(data), task.goal)

  # -- tasks -----------------------------------------------------------------

  def sample_task(self, key: jax.Array) -> Task:
    """Draws one task from the env's default (test) task distribution."""
    goal_key, start_key = jax.random.split(key)
    goal = (self.sample_goals(goal_key, 1)[0] if self.goal_size
            else jp.zeros((0,)))
    qpos, qvel = self.sample_start(start_key)
    return Task(goal=goal, qpos=qpos, qvel=qvel)

  def sample_start(self, key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Default start state: the model's reference pose, at rest."""
    del key
    return self._init_qpos, jp.zeros(self.mj_model.nv)

  def make_tasks(self, key: jax.Array, goals: jax.Array) -> Task:
    """Batches of tasks with the given goals [B, goal_size], default starts."""
    keys = jax.random.split(key, goals.shape[0])
    qpos, qvel = jax.vmap(self.sample_start)(keys)
    return Task(goal=goals, qpos=qpos, qvel=qvel)

  def make_start_tasks(self, qpos: jax.Array, qvel: jax.Array | None = None,
                       goal: jax.Array | None = None) -> Task:
    """Batches of start-conditioned tasks [B, nq] with the env's fixed goal."""
    batch = qpos.shape[0]
    qvel = jp.zeros((batch, self.mj_model.nv)) if qvel is None else qvel
    if goal is None:
      goal = jp.broadcast_to(self.default_goal(), (batch, self.goal_size))
    return Task(goal=goal, qpos=qpos, qvel=qvel)

  # -- goal space (goal-conditioned tasks override) ----------------------

  goal_size: int = 0
  goal_eps: float = 0.0

  def goal_bounds(self) -> tuple[np.ndarray, np.ndarray]:
    """Low and high corners of the goal space G."""
    return np.zeros((0,)), np.zeros((0,))

  def achieved_goal(self, data: mjx.Data) -> jax.Array:
    """f(s): the state's projection into goal space."""
    return jp.zeros((0,))

  def goal_distance(self, achieved: jax.Array, goal: jax.Array) -> jax.Array:
    """d(f(s), g): Euclidean distance in goal space."""
    return jp.sqrt(jp.sum(jp.square(achieved - goal), axis=-1))

  def obs_with_goal(self, obs: jax.Array, goal: jax.Array) -> jax.Array:
    """The observation `obs` [..., O] would be had the task's goal been `goal`.

    Hindsight relabelling rewrites stored observations with this. Default:
    envs whose observation ends with the goal.
    """
    return jp.concatenate([obs[..., :-self.goal_size], goal], -1)

  def goal_reached(self, achieved: jax.Array, goal: jax.Array) -> jax.Array:
    """[...] 1.0 where d(f(s), g) <= eps: Eq. 3.1's reward, for any goal."""
    return (self.goal_distance(achieved, goal) <= self.goal_eps).astype(
        jp.float32)

  def is_success(self, data: mjx.Data, task: Task) -> jax.Array:
    """d(f(s), g) <= eps."""
    if self.goal_size == 0:
      return jp.zeros((), bool)
    return self._distance(data, task) <= self.goal_eps

  def is_feasible_goal(self, goals: jax.Array) -> jax.Array:
    """[B] whether each goal lies in the feasible region."""
    raise NotImplementedError

  def sample_goals(self, key: jax.Array, num: int) -> jax.Array:
    """[num, goal_size] goals uniform over the feasible region."""
    raise NotImplementedError

  def sample_goal_space(self, key: jax.Array, num: int) -> jax.Array:
    """[num, goal_size] goals uniform over the whole goal space G."""
    low, high = self.goal_bounds()
    return jax.random.uniform(key, (num, self.goal_size), minval=low,
                              maxval=high)

  def eval_goals(self) -> np.ndarray:
    """[K, goal_size] the fixed goals of the coverage metric (Eq. 3.3)."""
    raise NotImplementedError

  def achieved_goal_of_start(self) -> jax.Array:
    """f(s_0) of the default start state (e.g. SAGG-RIAC's reset point)."""
    # One jitted program: run eagerly, mjx.forward dispatches (and compiles)
    # hundreds of small ops, about 27 s on 2 CPU cores.
    @jax.jit
    def of_start(key):
      qpos, qvel = self.sample_start(key)
      data = mjx.make_data(self.mjx_model).replace(qpos=qpos, qvel=qvel)
      return self.achieved_goal(self._forward(data))

    return of_start(jax.random.PRNGKey(0))

  def default_goal(self) -> jax.Array:
    """The fixed goal of start-conditioned tasks."""
    return jp.zeros((self.goal_size,))


def rejection_sample(key: jax.Array, num: int, propose: Callable,
                     accept: Callable, oversample: int = 8) -> jax.Array:
  """Draws `num` accepted points with static shapes.

  Proposes `oversample * num` points and keeps the first accepted ones; rows
  that find no accepted point fall back to the first accepted proposal.
  """
  proposals = propose(key, oversample * num)
  ok = accept(proposals)
  order = jp.argsort(~ok, stable=True)
  return proposals[order[:num]]
