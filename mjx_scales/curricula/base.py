"""The curriculum contract: a pure proposer of tasks that learns from results.

A curriculum never trains the policy. The trainer asks it for a batch of
task parameters (goals, or start states), runs the policy on them, and
hands back how each one went (a `Feedback`). Every function is pure and jittable; the
curriculum's whole state is the pytree they return (fixed-size arrays only).
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax

CurriculumState = Any


class Feedback(NamedTuple):
  """How each proposed task went in one outer iteration: what a
  curriculum's update learns from.

  The trainer fills every field; an update reads the fields it uses and XLA
  drops the rest. A caller that has only success rates builds
  `Feedback(returns)`; an update that needs a field left None raises a
  one-line error when it is traced (`require`).
  """

  # [B] R_g: the empirical success rate of each task over the episodes that
  # had it (the training rollouts, or fresh ones with label_source 'fresh').
  returns: jax.Array
  # [B] R_g in the first policy iteration that tried the task, and in the
  # later ones: A.3's learning progress.
  returns_before: jax.Array | None = None
  returns_after: jax.Array | None = None
  # [B, d] the point the task's last episode reached (SAGG-RIAC's y_f).
  achieved: jax.Array | None = None
  # [B] mean length of the task's episodes (asymmetric self-play's t_Bob).
  episode_steps: jax.Array | None = None


class PolicyView(NamedTuple):
  """What a curriculum may ask of the policy in training when it proposes."""

  params: Any = None
  # estimate_returns(tasks [N, d], key) -> [N] success rates of fresh
  # rollouts of the current policy (the rejection oracle's labels).
  estimate_returns: Callable[[jax.Array, jax.Array], jax.Array] | None = None


NO_POLICY = PolicyView()


def require(value: Any, field: str, who: str) -> Any:
  """`value`, a Feedback or PolicyView field; a one-line error if unset."""
  if value is None:
    raise ValueError(f'{who} needs {field}; the trainer fills it, a direct '
                     f'caller must pass it')
  return value


class Curriculum(NamedTuple):
  """Three pure functions; batch sizes are fixed when the curriculum is made.

  init(key, bootstrap [M, d]) -> state
    `bootstrap` holds task points the initial policy reached (e.g. achieved
    goals of its rollouts); Goal GAN fits its generator to them (A.3),
    others may ignore them.
  propose(state, key, policy=NO_POLICY) -> (tasks [B, d], state)
    the tasks to train on this outer iteration; `policy` (a PolicyView)
    is what the curriculum may ask of the current policy.
  update(state, key, tasks [B, d], feedback) -> (state, metrics)
    `feedback` (a Feedback) says how each task went: `feedback.returns[i]`
    is the empirical success rate R_g of tasks[i].
  """

  init: Callable[[jax.Array, jax.Array], CurriculumState]
  propose: Callable[..., tuple[jax.Array, CurriculumState]]
  update: Callable[..., tuple[CurriculumState, dict]]
