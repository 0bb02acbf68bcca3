"""Seeds (and hyperparameter values) as one vmapped program, without paying
every seed's rare branches.

Under `jax.vmap`, a `lax.cond` whose predicate differs per seed becomes a
`select` of both branches, so a sweep would run the evaluation of every
`eval_every`-th iteration on every iteration. Vmap the seeds with
`sweep.vmap` (which names the axis `AXIS`) and branch with `cond`: the
predicate is then reduced over the seeds to one value, so the branch runs only
when some seed takes it, and each seed still keeps the result of its own
branch.

    step = jax.jit(sweep.vmap(train_step))

`over_values(build, values)` sweeps a hyperparameter the same way, as
PureJaxRL vmaps `make_train` over its config: one Trainer that trains
`build(v)` for every v in one program.

`together({'goal_gan': a, 'uniform': b})` puts methods whose train states
differ (so cannot be vmapped together) into one Trainer, so one XLA
program steps them all; the launcher's seed vmap then runs methods x seeds
as one program.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import jax
import jax.numpy as jnp

from mjx_scales import trainer as trainer_lib

AXIS = 'seed'
# The axis `over_values` vmaps a hyperparameter's values on; `cond` reduces
# over it too.
VALUES_AXIS = 'values'


def vmap(fn: Callable[..., Any]) -> Callable[..., Any]:
  """`jax.vmap(fn)` over seeds, on the axis that `cond` and `switch` reduce."""
  return jax.vmap(fn, axis_name=AXIS)


def _bound_axes() -> tuple[str, ...]:
  """The sweep axes (`AXIS`, `VALUES_AXIS`) tracing happens inside."""
  bound = []
  for name in (AXIS, VALUES_AXIS):
    try:
      jax.lax.axis_index(name)
    except NameError:
      continue
    bound.append(name)
  return tuple(bound)


def _bound() -> bool:
  return bool(_bound_axes())


def any_seed(pred: jax.Array) -> jax.Array:
  """pred, or'ed over the seeds (and swept values) of a sweep vmapped with
  `AXIS` (and `VALUES_AXIS`).

  Unbatched under those vmaps (one value for the program); pred itself
  where no such axis is bound (a single run, or a vmap without the name).
  """
  axes = _bound_axes()
  if not axes:
    return pred
  return jax.lax.pmax(jnp.asarray(pred, jnp.int32), axes) > 0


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


def over_values(build: Callable[[Any], trainer_lib.Trainer], values: Any,
                labels: Sequence[str]) -> trainer_lib.Trainer:
  """One `Trainer` that trains `build(v)` for every value v, vmapped.

  Args:
    build: value -> `mjx_scales.trainer.Trainer`. It is called with traced
      values inside the vmap, so the value may only enter array
      computations (a noise scale, a learning rate, a reward weight), never
      a shape or a Python branch; check values before sweeping them.
    values: a pytree of arrays whose leading axis lists the values (e.g.
      `jnp.array([0.0, 0.5, 1.0])`).
    labels: one name per value, e.g. ('noise=0', 'noise=0.5', 'noise=1').

  Returns:
    The Trainer. Its state holds every value's state on a leading axis; all
    values start from the same key (common random numbers, so they differ
    by the value alone). step's metrics are each metric per value,
    `NAME/LABEL`; the task metric is the first value's. evaluate returns
    the values' per-point results one after the other ([V * K]).
  """
  count = len(labels)
  sizes = {x.shape[0] for x in jax.tree.leaves(values)}
  if sizes != {count} or len(set(labels)) != count:
    raise ValueError(f'need one distinct label per value: {count} labels '
                     f'for leading axes {sorted(sizes)}')
  first = build(jax.tree.map(lambda x: x[0], values))
  each = lambda fn: jax.vmap(fn, axis_name=VALUES_AXIS)

  def per_value(metrics):
    return {f'{name}/{label}': value[k] for name, value in metrics.items()
            for k, label in enumerate(labels)}

  def init(key):
    return each(lambda v: build(v).init(key))(values)

  def step(state):
    state, metrics = each(lambda v, s: build(v).step(s))(values, state)
    return state, per_value(metrics)

  evaluate = None
  if first.evaluate is not None:
    def evaluate(state, key, episodes, deterministic):
      out = each(lambda v, s: build(v).evaluate(s, key, episodes,
                                                deterministic))(values, state)
      return out.reshape((-1,) + out.shape[2:])

  return trainer_lib.Trainer(
      init=init, step=step, evaluate=evaluate,
      env_steps_per_iteration=first.env_steps_per_iteration * count,
      task_metric=f'{first.task_metric}/{labels[0]}')


def together(trainers: Mapping[str, trainer_lib.Trainer]
             ) -> trainer_lib.Trainer:
  """One `Trainer` that steps every named trainer in one program.

  Unlike `over_values`, the methods need not share a state pytree (Goal
  GAN's curriculum keeps a GAN, Uniform's nothing): each keeps its own.
  Vmapping the result over seeds (`vmap`, as the launcher does) vmaps each
  method's seeds, so methods x seeds compile to one program.

  Args:
    trainers: method name -> `mjx_scales.trainer.Trainer`, in the order
      the metrics and evaluate list them. Names must not contain '/'.

  Returns:
    The Trainer. Its state is {method: that method's state}; every method
    starts from the key init is given (the key a run of it alone would
    get, so each method's numbers are its own run's). step's metrics are
    each method's metrics as `NAME/METHOD`; the task metric is the first
    method's. env steps are the methods' sum. evaluate (where every method
    has one) returns the methods' per-point results one after the other
    ([K_1 + K_2 + ...]).
  """
  names = tuple(trainers)
  if not names:
    raise ValueError('together needs at least one trainer')
  if any('/' in name or not name for name in names):
    raise ValueError(f'method names must be non-empty, without "/": {names}')
  members = {name: trainers[name] for name in names}
  first = members[names[0]]

  def init(key):
    return {name: t.init(key) for name, t in members.items()}

  def step(state):
    new_state, metrics = {}, {}
    for name, t in members.items():
      new_state[name], own = t.step(state[name])
      metrics.update({f'{metric}/{name}': value
                      for metric, value in own.items()})
    return new_state, metrics

  evaluate = None
  if all(t.evaluate is not None for t in members.values()):
    def evaluate(state, key, episodes, deterministic):
      return jnp.concatenate([
          t.evaluate(state[name], key, episodes, deterministic)
          for name, t in members.items()])

  return trainer_lib.Trainer(
      init=init, step=step, evaluate=evaluate,
      env_steps_per_iteration=sum(t.env_steps_per_iteration
                                  for t in members.values()),
      task_metric=f'{first.task_metric}/{names[0]}')
