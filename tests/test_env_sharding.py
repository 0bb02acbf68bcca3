"""One seed's env batch split over devices: the same numbers as one device
to float tolerance, and a tolerance that a missing reduction would break.

Runs tests/env_sharding_check.py in a subprocess that sees 4 forced CPU
devices (`--xla_force_host_platform_device_count`, which JAX reads once at
backend start, so it must not reach this process).
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.optimized

# Relative to max(|x|, 1e-3): reductions over envs sum in another order on
# 4 devices, which moves the last bits of the metrics (measured 1.2e-6) and
# parameters (1.5e-5) after one outer iteration of 2 PPO updates.
TOLERANCE = 1e-4


def _run(script: str, *argv: str, devices: int = 4,
         timeout: int = 600) -> subprocess.CompletedProcess:
  path = os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH'))
                         if p)
  flags = os.environ.get('XLA_FLAGS', '')
  env = dict(os.environ, PYTHONPATH=path, JAX_PLATFORMS='cpu',
             XLA_FLAGS=f'{flags} --xla_force_host_platform_device_count='
                       f'{devices}'.strip())
  return subprocess.run([sys.executable, script, *argv], env=env, cwd=REPO,
                        capture_output=True, text=True, timeout=timeout)


def test_env_sharding_matches_one_device_and_catches_a_missing_reduction():
  done = _run(str(REPO / 'tests' / 'env_sharding_check.py'))
  assert done.returncode == 0, done.stderr[-3000:]
  report = json.loads(done.stdout.strip().splitlines()[-1])
  step, control = report['step'], report['control']
  # The split program really is partitioned: XLA reduced over devices.
  assert step['all_reduces_whole'] == 0
  assert step['all_reduces_split'] > 0, report
  assert step['num_metrics'] > 10
  assert step['metrics'] < TOLERANCE, report
  assert step['params'] < TOLERANCE, report
  # The gradients XLA splits are the whole batch's; one device's envs
  # alone (a reduction left out) are far outside the tolerance.
  assert control['split'] < TOLERANCE, report
  assert control['one_shard'] > 100 * TOLERANCE, report
  assert report['mesh']['axes'] == {'seeds': 2, 'envs': 2}
  assert report['mesh']['env_devices'] == 2
  assert report['mesh']['seeds_per_device'] == 1


@pytest.mark.parametrize('preset, flags, needle', [
    ('point_ppo', ['--num_envs', '102', '--devices', '4', '--env-devices',
                   '4'], '--num_envs 102 is not a multiple of --env-devices 4'),
    ('point_ppo', ['--seeds', '3', '--devices', '4', '--env-devices', '2'],
     '--seeds 3 is not a multiple of the 2 seed groups'),
    ('point_ppo', ['--devices', '3', '--env-devices', '2'],
     '--devices 3 is not a multiple of --env-devices 2'),
    ('snn_swimmer', ['--devices', '2', '--env-devices', '2'],
     'this trainer does not split its env batch'),
])
def test_an_env_split_that_cannot_work_is_one_line(tmp_path, preset, flags,
                                                   needle):
  run_dir = tmp_path / 'r'
  done = _run('-m', 'train', preset, *flags, '--run-dir', str(run_dir),
              timeout=300)
  assert done.returncode == 2, done.stderr
  lines = done.stderr.strip().splitlines()
  assert len(lines) == 1 and lines[0].startswith('error: '), done.stderr
  assert needle in lines[0]
  assert not run_dir.exists()
