"""The launcher's XLA flags: set before JAX starts, and they stop the hang."""

import os
import re
import subprocess
import sys
import textwrap

import pytest

from train import xla_workarounds

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FLAG = xla_workarounds.CPU_DEADLOCK_FLAG


def test_flag_is_added_once_beside_the_users_flags():
  environ = {'XLA_FLAGS': '--xla_cpu_use_xnnpack=false'}
  assert xla_workarounds.avoid_cpu_deadlock(environ)
  assert environ['XLA_FLAGS'] == f'--xla_cpu_use_xnnpack=false --{FLAG}=false'
  assert not xla_workarounds.avoid_cpu_deadlock(environ)
  assert environ['XLA_FLAGS'].count(FLAG) == 1
  empty = {}
  xla_workarounds.avoid_cpu_deadlock(empty)
  assert empty['XLA_FLAGS'] == f'--{FLAG}=false'


def test_flags_only_on_the_checked_jaxlib_and_the_cpu():
  other = {}
  assert not xla_workarounds.avoid_cpu_deadlock(other, version='0.11.0')
  assert not xla_workarounds.compile_fast_on_cpu(other, version='0.9.9')
  assert 'XLA_FLAGS' not in other
  gpu = {'JAX_PLATFORMS': 'cuda'}
  assert not xla_workarounds.avoid_cpu_deadlock(gpu, version='0.10.2')
  assert 'XLA_FLAGS' not in gpu
  cpu = {'JAX_PLATFORMS': 'cpu'}
  assert xla_workarounds.avoid_cpu_deadlock(cpu, version='0.10.2')


def test_the_locked_jaxlib_gets_the_deadlock_flag():
  # requirements.lock pins the jaxlib the hang was seen on; the installed
  # one must be it for the flag (and the test below) to apply.
  lock = open(os.path.join(REPO, 'requirements.lock')).read()
  pinned = re.search(r'^jaxlib==(\S+)', lock, re.M).group(1)
  assert pinned in xla_workarounds.HANG_SEEN_ON
  assert xla_workarounds.jaxlib_version() == pinned


def test_a_launch_on_the_locked_versions_sets_the_flag_and_runs(tmp_path):
  child = _run_child(f"""
      import os, sys
      sys.path.insert(0, 'tests')
      import launcher_toy
      from train import cli
      code = cli.main(['quick', '--run-dir', {str(tmp_path / 'run')!r},
                       '--iterations', '2', '--plot-every', '0'],
                      registry=launcher_toy)
      print(code, os.environ['XLA_FLAGS'])
      """, timeout=240)
  assert child.returncode == 0, child.stderr[-2000:]
  code, flags = child.stdout.strip().splitlines()[-1].split(' ', 1)
  assert code == '0' and f'--{FLAG}=false' in flags


def test_a_flag_the_user_set_is_kept():
  environ = {'XLA_FLAGS': f'--{FLAG}=true'}
  assert not xla_workarounds.avoid_cpu_deadlock(environ)
  assert environ['XLA_FLAGS'] == f'--{FLAG}=true'


def test_fusion_emitters_flag_is_added_once_and_the_users_kept():
  fusion = xla_workarounds.CPU_FUSION_EMITTERS_FLAG
  environ = {'XLA_FLAGS': f'--{FLAG}=false'}
  assert xla_workarounds.compile_fast_on_cpu(environ)
  assert not xla_workarounds.compile_fast_on_cpu(environ)
  assert environ['XLA_FLAGS'] == f'--{FLAG}=false --{fusion}=false'
  kept = {'XLA_FLAGS': f'--{fusion}=true'}
  assert not xla_workarounds.compile_fast_on_cpu(kept)
  assert kept['XLA_FLAGS'] == f'--{fusion}=true'


def test_xla_accepts_the_flags():
  # XLA aborts on a flag it does not know: a jaxlib that renamed one
  # would stop every launcher (or the tests) at its first computation.
  child = _run_child("""
      from train import xla_workarounds
      xla_workarounds.avoid_cpu_deadlock()
      xla_workarounds.compile_fast_on_cpu()
      import jax.numpy as jnp
      print(float(jnp.ones(3).sum()))
      """, timeout=120)
  assert child.returncode == 0, child.stderr[-2000:]
  assert child.stdout.strip().endswith('3.0')


def _run_child(code: str, timeout: float) -> subprocess.CompletedProcess:
  env = dict(os.environ, PYTHONPATH=REPO, JAX_PLATFORMS='cpu')
  env.pop('XLA_FLAGS', None)  # the child's own call must set it
  try:
    return subprocess.run([sys.executable, '-c', textwrap.dedent(code)],
                          env=env, cwd=REPO, capture_output=True, text=True,
                          timeout=timeout, check=False)
  except subprocess.TimeoutExpired:
    pytest.fail(f'the child program did not finish in {timeout} s (a hang?)')


def test_importing_any_module_starts_no_backend():
  # XLA reads $XLA_FLAGS when the first backend starts: a module-level
  # computation anywhere (a jnp constant, say) would start it before a
  # launcher's main() sets them, and the flags would silently not apply.
  child = _run_child("""
      import importlib, pkgutil
      import jax._src.xla_bridge as xla_bridge
      import benchmarks, envs, mjx_scales, train
      for package in (mjx_scales, envs, train, benchmarks):
        for module in pkgutil.walk_packages(package.__path__,
                                            package.__name__ + '.'):
          if module.name.endswith('__main__'):
            continue
          importlib.import_module(module.name)
          if xla_bridge.backends_are_initialized():
            raise SystemExit(f'importing {module.name} started a backend')
      print('idle')
      """, timeout=300)
  assert child.returncode == 0, child.stderr[-2000:]
  assert child.stdout.strip().splitlines()[-1] == 'idle'


# XLA sizes its pool by the cores this process may run on, not all of them.
@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2,
                    reason='the hang needs an intra-op pool of 2 threads')
def test_batched_choleskys_side_by_side_finish():
  # Without the flag this program hangs within its first few calls on 2
  # cores (jaxlib 0.10.2): two batched LAPACK factorisations run at once
  # on the intra-op pool and each waits for tasks queued behind the other.
  child = _run_child("""
      from train import xla_workarounds
      xla_workarounds.avoid_cpu_deadlock()
      import jax
      import jax.numpy as jnp

      def spd(key):
        a = jax.random.normal(key, (4096, 6, 6))
        return a @ jnp.swapaxes(a, -1, -2) + 6 * jnp.eye(6)

      @jax.jit
      def factor_four(key):
        keys = jax.random.split(key, 4)
        return sum(jnp.linalg.cholesky(spd(k)).sum() for k in keys)

      key = jax.random.PRNGKey(0)
      for _ in range(30):
        key, sub = jax.random.split(key)
        factor_four(sub).block_until_ready()
      print('finished')
      """, timeout=240)
  assert child.returncode == 0, child.stderr[-2000:]
  assert child.stdout.strip().endswith('finished')
