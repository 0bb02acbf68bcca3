"""Baselines of Sec. 3.5: Uniform Sampling and the Rejection Sampling oracle.

"Uniform Sampling with L2 loss" proposes goals like Uniform Sampling; its
difference is the env's reward (`EnvConfig.reward='l2'`), not the curriculum.
The learning-progress criterion of A.3 is a Goal GAN label mode
(`make_goal_gan(..., label_mode='learning_progress')`).
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
from flax import struct

from mjx_scales.curricula import labels as labels_lib
from mjx_scales.curricula.base import Curriculum, Feedback, NO_POLICY

# sampler(key, num) -> [num, d] goals.
Sampler = Callable[[jax.Array, int], jax.Array]
# estimate_returns(goals [N, d], key) -> [N] success rates of the current
# policy on those goals (e.g. a few fresh rollouts per goal).
ReturnsEstimator = Callable[[jax.Array, jax.Array], jax.Array]


def box_sampler(low, high) -> Sampler:
  """Uniform sampler over the box [low, high] (static [d] bounds)."""
  low = jnp.asarray(low, jnp.float32)
  high = jnp.asarray(high, jnp.float32)

  def sample(key, num):
    return jax.random.uniform(key, (num, low.shape[0]), minval=low,
                              maxval=high)

  return sample


@struct.dataclass
class UniformState:
  """Only a counter: Uniform Sampling learns nothing.

  Attributes:
    step: [] int32, updates so far.
  """

  step: jax.Array


def make_uniform(sampler: Sampler, num_goals: int = 300, *,
                 r_min: float = labels_lib.R_MIN,
                 r_max: float = labels_lib.R_MAX) -> Curriculum:
  """Uniform Sampling: every iteration trains on fresh goals from `sampler`.

  Args:
    sampler: goals from the test distribution p_g (Sec. 3.5: uniform over the
      goal space).
    num_goals: static batch size.
    r_min, r_max: only for the logged difficulty fractions.
  """

  def init(key, bootstrap):
    del key, bootstrap
    return UniformState(step=jnp.zeros((), jnp.int32))

  def propose(state, key, policy=NO_POLICY):
    del policy
    return sampler(key, num_goals), state

  def update(state, key, goals, feedback: Feedback):
    del key, goals
    return (state.replace(step=state.step + 1),
            labels_lib.difficulty_metrics(feedback.returns, r_min, r_max))

  return Curriculum(init=init, propose=propose, update=update)


@struct.dataclass
class RejectionState:
  """Last iteration's results, for the nearest-neighbour GOID estimate.

  Attributes:
    goals: [B, d] goals trained on last iteration.
    returns: [B] their success rates.
    has_history: [] bool, False before the first update.
  """

  goals: jax.Array
  returns: jax.Array
  has_history: jax.Array


def _nn_returns(state: RejectionState, candidates: jax.Array,
                radius: float) -> tuple[jax.Array, jax.Array]:
  sq = jnp.sum((candidates[:, None] - state.goals[None]) ** 2, axis=-1)
  nearest = jnp.argmin(sq, axis=1)
  known = (jnp.min(sq, axis=1) <= radius ** 2) & state.has_history
  return state.returns[nearest], known


def _pick_goid(key: jax.Array, candidates: jax.Array, in_goid: jax.Array,
               num: int) -> jax.Array:
  """`num` candidates: distinct GOID ones first, cycled if too few.

  While no candidate is in GOID, returns uniform candidates: the oracle then
  degrades to Uniform Sampling instead of stalling.
  """
  priority = in_goid + jax.random.uniform(key, in_goid.shape)
  order = jnp.argsort(-priority)
  num_goid = jnp.sum(in_goid.astype(jnp.int32))
  slot = jnp.arange(num)
  slot = jnp.where(num_goid > 0, slot % jnp.maximum(num_goid, 1), slot)
  return candidates[order[slot]]


def make_rejection_oracle(feasible_sampler: Sampler, num_goals: int = 300, *,
                          num_candidates: int | None = None,
                          estimate_returns: ReturnsEstimator | None = None,
                          r_min: float = labels_lib.R_MIN,
                          r_max: float = labels_lib.R_MAX,
                          nn_radius: float = 0.5) -> Curriculum:
  """The Rejection Sampling oracle of Sec. 3.5.

  Goals are sampled uniformly from the feasible set and kept only if they are
  in GOID_i. Membership needs the current policy's success on each candidate,
  which only the trainer can measure, so there are two ways to get it:

  * Faithful: pass a jittable `estimate_returns(goals, key) -> [N]` (at
    construction, or per call as `propose(state, key, PolicyView(
    estimate_returns=f))`,
    e.g. a closure over the current policy parameters doing fresh rollouts).
    This is the oracle of the thesis, "orders of magnitude more expensive in
    terms of labeling".
  * Cheap fallback (no estimator): label each candidate with the success of
    its nearest goal trained last iteration, if that goal lies within
    `nn_radius`; farther candidates count as unknown and are rejected. This
    only approximates GOID near last iteration's goals.

  `num_candidates` candidates are drawn per iteration (default 10x
  `num_goals`); the GOID ones are returned without repetition, cycled if
  fewer than `num_goals`; with none in GOID, uniform candidates are returned.

  Args:
    feasible_sampler: goals uniform over the feasible goal set.
    num_goals: static batch size.
    num_candidates: static number of uniform candidates per propose.
    estimate_returns: optional default estimator (see above).
    r_min, r_max: GOID bounds (Sec. 3.4).
    nn_radius: neighbour radius of the fallback (the env's eps is natural).

  Returns:
    A Curriculum whose propose uses `policy.estimate_returns` when given.
  """
  num_candidates = num_candidates or 10 * num_goals
  default_estimator = estimate_returns

  def init(key, bootstrap):
    del key
    dim = bootstrap.shape[-1]
    return RejectionState(goals=jnp.zeros((num_goals, dim), jnp.float32),
                          returns=jnp.zeros((num_goals,), jnp.float32),
                          has_history=jnp.zeros((), bool))

  def propose(state, key, policy=NO_POLICY):
    estimator = policy.estimate_returns or default_estimator
    k_cand, k_eval, k_pick = jax.random.split(key, 3)
    candidates = feasible_sampler(k_cand, num_candidates)
    if estimator is not None:
      returns = estimator(candidates, k_eval)
      known = jnp.ones(returns.shape, bool)
    else:
      returns, known = _nn_returns(state, candidates, nn_radius)
    in_goid = known & (labels_lib.goid_labels(returns, r_min, r_max) > 0)
    return _pick_goid(k_pick, candidates, in_goid, num_goals), state

  def update(state, key, goals, feedback: Feedback):
    del key
    returns = feedback.returns
    metrics = labels_lib.difficulty_metrics(returns, r_min, r_max)
    if goals.shape[0] != state.goals.shape[0]:
      raise ValueError(f'expected {state.goals.shape[0]} goals, got '
                       f'{goals.shape[0]}')
    state = RejectionState(goals=goals.astype(jnp.float32),
                           returns=returns.astype(jnp.float32),
                           has_history=jnp.ones((), bool))
    return state, metrics

  return Curriculum(init=init, propose=propose, update=update)
