"""Branches in a seed sweep: run only when some seed takes them, same values;
methods whose states differ stepped together as one program."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
import tiny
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


def _seeds_run(trainer, iterations=2):
  """The launcher's sweep program (`sweep.vmap` over seeds 0 and 1)."""
  keys = jnp.stack([jax.random.PRNGKey(0), jax.random.PRNGKey(1)])
  state = jax.jit(sweep.vmap(trainer.init))(keys)
  step = jax.jit(sweep.vmap(trainer.step))
  for _ in range(iterations):
    state, metrics = step(state)
  return state, metrics


def test_methods_together_are_one_program_giving_each_method_s_own_run():
  """sweep.together: two methods whose states differ in shape (8 and 12
  buffered goals, so over_values cannot vmap them), 2 seeds each, in one
  program: each method's metrics are its own run's, bit for bit."""
  methods = {'a': tiny.point_trainer(1e-3, 8),
             'b': tiny.point_trainer(3e-2, 12)}
  both = sweep.together(methods)
  assert both.task_metric == 'coverage/a'
  assert both.env_steps_per_iteration == 2 * (2 * 8 * 15)
  state, metrics = _seeds_run(both)
  alone = {name: _seeds_run(t)[1] for name, t in methods.items()}
  # Every method's every metric, none missing and none extra.
  assert set(metrics) == {f'{k}/{name}' for name, m in alone.items()
                          for k in m}
  for name, own in alone.items():
    for k, value in own.items():
      np.testing.assert_array_equal(metrics[f'{k}/{name}'], value,
                                    err_msg=f'{k}/{name}')
  # The methods trained differently, so a swap would show.
  assert not np.array_equal(alone['a']['approx_kl'], alone['b']['approx_kl'])
  assert np.shape(metrics['approx_kl/a']) == (2,)  # one value per seed
  points = len(envs.make('point_2d').eval_goals())
  per_point = jax.jit(sweep.vmap(lambda s: both.evaluate(
      s, jax.random.PRNGKey(1), 1, True)))(state)
  assert per_point.shape == (2, 2 * points)
  with pytest.raises(ValueError, match='without "/"'):
    sweep.together({'a/b': methods['a']})
