"""Branches in a seed sweep: run only when some seed takes them, same values."""

import jax
import jax.numpy as jnp
import numpy as np

from mjx_scales import sweep


def _counted(calls):
  def branch(x):
    jax.debug.callback(lambda: calls.append(1))
    return jnp.sin(x) + 10.0
  return branch


def _program(calls, named):
  branch = _counted(calls)

  def one_seed(pred, x):
    return sweep.cond(pred, lambda: branch(x), lambda: x)

  return jax.jit(sweep.vmap(one_seed) if named else jax.vmap(one_seed))


def test_cond_in_a_named_sweep_skips_a_branch_no_seed_takes():
  x = jnp.arange(3.0)
  calls = []
  out = _program(calls, named=True)(jnp.zeros(3, bool), x)
  np.testing.assert_array_equal(out, x)
  assert not calls
  # An unnamed vmap turns the cond into a select: the branch always runs.
  unnamed = []
  _program(unnamed, named=False)(jnp.zeros(3, bool), x)
  assert unnamed


def test_cond_in_a_named_sweep_gives_each_seed_its_own_branch():
  pred, x = jnp.array([True, False, True]), jnp.arange(3.0)
  calls = []
  out = _program(calls, named=True)(pred, x)
  want = [jax.lax.cond(p, lambda v=v: jnp.sin(v) + 10.0, lambda v=v: v)
          for p, v in zip(pred, x)]
  np.testing.assert_allclose(out, np.array(want), rtol=1e-6)
  assert calls
  # Outside any sweep it is lax.cond itself.
  assert float(sweep.cond(jnp.array(False), lambda: 1.0, lambda: 2.0)) == 2.0


def test_switch_in_a_named_sweep_runs_only_the_taken_branches():
  ran = {0: [], 1: [], 2: []}

  def make(k):
    def branch(x):
      jax.debug.callback(lambda: ran[k].append(1))
      return x * (k + 1.0)
    return branch

  branches = [make(k) for k in range(3)]

  def one_seed(index, x):
    return sweep.switch(index, [lambda b=b: b(x) for b in branches], like=x)

  index, x = jnp.array([0, 0, 5]), jnp.array([1.0, 2.0, 3.0])
  out = jax.jit(sweep.vmap(one_seed))(index, x)
  # Index 5 is clamped to the last branch, as lax.switch does.
  np.testing.assert_allclose(out, [1.0, 2.0, 9.0])
  assert ran[0] and ran[2] and not ran[1]
  single = jax.jit(one_seed)(jnp.array(1), jnp.array(2.0))
  assert float(single) == 4.0
