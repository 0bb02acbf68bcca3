"""Fixtures shared by the test modules."""

import jax
import pytest


@pytest.fixture(autouse=True)
def _fast_compile(request):
  """XLA's slow optimisation passes off: most tests compile far more than
  they run, and on CI's 2 cores compiling is most of the suite's time."""
  if request.node.get_closest_marker('optimized'):
    yield
    return
  prev = jax.config.read('jax_disable_most_optimizations')
  jax.config.update('jax_disable_most_optimizations', True)
  yield
  jax.config.update('jax_disable_most_optimizations', prev)


@pytest.fixture
def x64():
  """float64 for the duration of a test (MJX against MuJoCo C)."""
  prev = jax.config.read('jax_enable_x64')
  jax.config.update('jax_enable_x64', True)
  yield
  jax.config.update('jax_enable_x64', prev)
