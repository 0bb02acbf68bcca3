"""Fixtures shared by the test modules."""

import os
import tempfile

from train import gl_backend

# MuJoCo picks its OpenGL once, at import: headless EGL (else OSMesa) for
# tests/test_video.py, whichever test module imports MuJoCo first.
gl_backend.choose()

import jax  # noqa: E402
import pytest  # noqa: E402

from train import runner  # noqa: E402
from train import xla_workarounds  # noqa: E402

# The programs under test run with the launcher's XLA flags, and compile
# faster without XLA's CPU fusion emitters.
xla_workarounds.avoid_cpu_deadlock()
xla_workarounds.compile_fast_on_cpu()


def _run_cache_dir() -> str:
  # pytest-xdist's workers share one run id, so they share one cache.
  run_id = os.environ.get('PYTEST_XDIST_TESTRUNUID')
  if run_id is None:
    return tempfile.mkdtemp(prefix='mjx_scales_test_jax_')
  path = os.path.join(tempfile.gettempdir(), f'mjx_scales_test_jax_{run_id}')
  os.makedirs(path, exist_ok=True)
  return path


# One fresh persistent compilation cache for the test run, set before any
# test module imports: the user's cache stays out of it, and a program that
# several tests compile (tests/tiny.py) compiles once.
os.environ[runner.JAX_CACHE_ENV] = _run_cache_dir()


def pytest_sessionstart():
  # Once per process (each xdist worker too), before any test runs.
  runner.enable_compilation_cache()


def _set_fast_compile(on: bool) -> bool:
  prev = jax.config.read('jax_disable_most_optimizations')
  jax.config.update('jax_disable_most_optimizations', on)
  return prev


@pytest.fixture(autouse=True)
def _fast_compile(request):
  """XLA's slow optimisation passes off: most tests compile far more than
  they run, and on CI's 2 cores compiling is most of the suite's time.
  Tests marked `optimized` run far more than they compile."""
  prev = _set_fast_compile(not request.node.get_closest_marker('optimized'))
  yield
  _set_fast_compile(prev)


@pytest.fixture(scope='module')
def module_fast_compile():
  """`_fast_compile` for a module fixture, which sets up before it: the
  passes stay off until the module's last test (worker threads compiling
  in the background see the setting too)."""
  prev = _set_fast_compile(True)
  yield
  _set_fast_compile(prev)


@pytest.fixture
def x64():
  """float64 for the duration of a test (MJX against MuJoCo C)."""
  prev = jax.config.read('jax_enable_x64')
  jax.config.update('jax_enable_x64', True)
  yield
  jax.config.update('jax_enable_x64', prev)


# Modules whose tests compile the same tests/tiny.py outer iteration: one
# xdist worker runs them one after another, so all but the first find it in
# the test run's compilation cache (side by side, each compiled it). Their
# file order matters: lowering can depend on what the process traced
# before, and with test_evaluate first, test_benchmarks missed the cache.
_TINY_PROGRAM_MODULES = ('test_evaluate', 'test_reverse_curriculum',
                         'test_benchmarks')


def pytest_collection_modifyitems(items):
  """One xdist group per module (as --dist loadfile), but one for the
  modules that share the tiny program (addopts: --dist loadgroup)."""
  for item in items:
    module = item.module.__name__.rpartition('.')[2]
    group = 'tiny_program' if module in _TINY_PROGRAM_MODULES else module
    item.add_marker(pytest.mark.xdist_group(group))
