"""What a curriculum's points mean: goals (ch. 3.4-3.5) or start states (3.6-3.7).

A curriculum proposes points [B, d] and learns from how the policy did on
them; it never builds env tasks itself. A `TaskSpace` is the bridge: it turns
points into per-episode `envs.base.Task`s, reads the point a simulator state
stands for, and holds the test distribution the headline metric averages
over. One trainer (`curriculum_training`) serves both spaces through it.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jp
import numpy as np
from mujoco import mjx

from envs import base


class TaskSpace(NamedTuple):
  """Attributes:
    kind: 'goal' or 'start'.
    point_size: d, the size of one point.
    to_tasks: (key, points [B, d]) -> Task batch: the episodes that train or
      test on those points.
    point_of: mjx.Data -> [d]: the point a state stands for (its achieved goal,
      or its joint positions).
    eval_points: [K, d] the test distribution: the coverage goals (Eq. 3.3),
      or starts drawn from rho_0 (A.4).
    home_tasks: (key, num) -> Task batch: where a proposer that acts in the
      env (Alice of asymmetric self-play) starts: the env's default start for
      goals, the goal state s_g for starts.
    seed_points: [d] one point a curriculum may start from with no rollout:
      the default goal, or s_g (Algorithm 5 starts from [s_g]).
    plot_xy: points [B, d] -> [B, 2], for scatter plots.
    metric: name of the headline metric ('coverage' or 'success_rho0').
  """

  kind: str
  point_size: int
  to_tasks: Callable[[jax.Array, jax.Array], base.Task]
  point_of: Callable[[mjx.Data], jax.Array]
  eval_points: jax.Array
  home_tasks: Callable[[jax.Array, int], base.Task]
  seed_points: jax.Array
  plot_xy: Callable[[jax.Array], jax.Array]
  metric: str


def goal_space(env) -> TaskSpace:
  """Goals: tasks start from the env's start distribution and aim at a point."""

  def home_tasks(key, num):
    return jax.vmap(env.sample_task)(jax.random.split(key, num))

  return TaskSpace(
      kind='goal', point_size=env.goal_size, to_tasks=env.make_tasks,
      point_of=env.achieved_goal, eval_points=jp.asarray(env.eval_goals()),
      home_tasks=home_tasks, seed_points=jp.asarray(env.default_goal()),
      plot_xy=lambda points: points[:, :2], metric='coverage')


def start_space(env, eval_starts: np.ndarray | jax.Array) -> TaskSpace:
  """Starts: every task aims at the env's fixed goal from a chosen qpos.

  Velocities at starts are zero (A.4: quasi-static tasks, only joint
  positions are generated). `eval_starts` [K, nq] samples rho_0.
  """
  goal_qpos = jp.asarray(env.goal_state_qpos())

  def to_tasks(key, qpos):
    del key
    return env.make_start_tasks(qpos)

  def home_tasks(key, num):
    del key
    return env.make_start_tasks(jp.broadcast_to(goal_qpos,
                                                (num, goal_qpos.shape[0])))

  plot_xy = getattr(env, 'start_plot_xy', lambda qpos: qpos[:, :2])
  return TaskSpace(
      kind='start', point_size=goal_qpos.shape[0], to_tasks=to_tasks,
      point_of=lambda data: data.qpos, eval_points=jp.asarray(eval_starts),
      home_tasks=home_tasks, seed_points=goal_qpos, plot_xy=plot_xy,
      metric='success_rho0')


def rho0_sampler(env):
  """(key, num) -> [num, nq] starts from rho_0.

  Uniform over the feasible positions where the env can draw them (mazes);
  otherwise uniform over its stored rho_0 data set (the arm, A.4).
  """
  if hasattr(env, 'sample_feasible_starts'):
    return env.sample_feasible_starts
  pool = jp.asarray(env.rho0_starts())

  def sample(key, num):
    return pool[jax.random.randint(key, (num,), 0, pool.shape[0])]

  return sample
