"""Seeds as one vmapped program, without paying every seed's rare branches.

Under `jax.vmap`, a `lax.cond` whose predicate differs per seed becomes a
`select` of both branches, so a sweep would run the evaluation of every
`eval_every`-th iteration on every iteration. Vmap the seeds with
`sweep.vmap` (which names the axis `AXIS`) and branch with `cond`: the
predicate is then reduced over the seeds to one value, so the branch runs only
when some seed takes it, and each seed still keeps the result of its own
branch.

    step = jax.jit(sweep.vmap(train_step))
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp

AXIS = 'seed'


def vmap(fn: Callable[..., Any]) -> Callable[..., Any]:
  """`jax.vmap(fn)` over seeds, on the axis that `cond` and `switch` reduce."""
  return jax.vmap(fn, axis_name=AXIS)


def _bound() -> bool:
  """Whether tracing happens inside a vmap named `AXIS`."""
  try:
    jax.lax.axis_index(AXIS)
  except NameError:
    return False
  return True


def any_seed(pred: jax.Array) -> jax.Array:
  """pred, or'ed over the seeds of a sweep vmapped with `AXIS`.

  Unbatched under that vmap (one value for the program); pred itself where
  no such axis is bound (a single run, or a vmap without the name).
  """
  if not _bound():
    return pred
  return jax.lax.pmax(jnp.asarray(pred, jnp.int32), AXIS) > 0


def cond(pred: jax.Array, true_fn: Callable[[], Any],
         false_fn: Callable[[], Any]) -> Any:
  """`lax.cond(pred, true_fn, false_fn)`, kept a branch across a sweep.

  true_fn runs only if some seed's pred holds; a seed whose pred does not
  hold keeps false_fn's value, exactly as with a per-seed cond.
  """
  if not _bound():
    return jax.lax.cond(pred, true_fn, false_fn)

  def run_true():
    return jax.tree.map(lambda t, f: jnp.where(pred, t, f), true_fn(),
                        false_fn())

  return jax.lax.cond(any_seed(pred), run_true, false_fn)


def switch(index: jax.Array, branches: Sequence[Callable[[], Any]],
           like: Any) -> Any:
  """`lax.switch(index, branches)`, running only the branches some seed takes.

  like: any value shaped as the branches' output (never returned), which
  saves tracing a branch just for its shapes. The index is clamped to the
  branches, as `lax.switch` does.
  """
  if not _bound():
    return jax.lax.switch(index, branches)
  index = jnp.clip(index, 0, len(branches) - 1)
  out = like
  for k, branch in enumerate(branches):
    out = cond(index == k, branch, lambda out=out: out)
  return out
