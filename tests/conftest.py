"""Fixtures shared by the test modules."""

import jax
import pytest


@pytest.fixture
def x64():
  """float64 for the duration of a test (MJX against MuJoCo C)."""
  prev = jax.config.read('jax_enable_x64')
  jax.config.update('jax_enable_x64', True)
  yield
  jax.config.update('jax_enable_x64', prev)
