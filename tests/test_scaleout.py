"""A sweep split over a device mesh: the toy's seeds keep their bits on 1,
2 and 4 devices and resume across meshes, and so do a Goal GAN's
(`-m slow`; docs/architecture.md, "Seeds over a device mesh").

The multi-device launches run in subprocesses with
`--xla_force_host_platform_device_count`, so that the flag (which JAX reads
once, at backend start) never reaches this process.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import pathlib
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO), str(REPO / 'tests')]

# pylint: disable=g-import-not-at-top,wrong-import-position
import launcher_toy
import run_records
from train import cli
# pylint: enable=g-import-not-at-top,wrong-import-position

# Compared with runs in subprocesses, which compile with XLA's
# optimisations on.
pytestmark = pytest.mark.optimized

FORCED = 4


def _env(devices: int = FORCED) -> dict[str, str]:
  path = os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH'))
                         if p)
  flags = os.environ.get('XLA_FLAGS', '')
  return dict(os.environ, PYTHONPATH=path, JAX_PLATFORMS='cpu',
              XLA_FLAGS=f'{flags} --xla_force_host_platform_device_count='
                        f'{devices}'.strip())


def _toy(*argv: str, devices: int = FORCED) -> subprocess.CompletedProcess:
  """The toy launcher in a process that sees `devices` CPU devices."""
  return subprocess.run(
      [sys.executable, str(REPO / 'tests' / 'launcher_toy.py'), *argv],
      env=_env(devices), cwd=REPO, capture_output=True, text=True,
      timeout=300)


_lines = run_records.metrics_lines


def _config(run_dir: pathlib.Path) -> dict:
  return json.loads((run_dir / 'config.json').read_text())


ARGS = ('quick', '--seeds', '4', '--iterations', '6', '--checkpoint-every',
        '3', '--plot-every', '0')


def test_seed_sharding_same_bits_on_any_mesh_and_resumes_across(tmp_path):
  one, four, moved = tmp_path / 'one', tmp_path / 'four', tmp_path / 'moved'
  for run_dir, devices in ((one, '1'), (four, '4')):
    done = _toy(*ARGS, '--devices', devices, '--run-dir', str(run_dir))
    assert done.returncode == 0, done.stderr
  assert _lines(four) == _lines(one)
  # The control: the 4 seeds vmapped at once on 1 device sum some of their
  # matrix-vector products in another order, and their bits differ.
  vmapped = tmp_path / 'vmapped'
  done = _toy(*ARGS, '--devices', '1', '--seed-block', '0', '--run-dir',
              str(vmapped))
  assert done.returncode == 0, done.stderr
  assert _lines(vmapped) != _lines(one)
  assert _config(vmapped)['mesh']['seed_block'] == 4
  mesh = _config(four)['mesh']
  assert mesh['devices'] == 4 and mesh['platform'] == 'cpu'
  assert mesh['axes'] == {'seeds': 4, 'envs': 1}
  assert mesh['seeds_per_device'] == 1 and mesh['seed_block'] == 1
  assert _config(one)['mesh']['devices'] == 1
  # Checkpointed on 4 devices (the default: all that divide the seeds),
  # resumed on 2 (Orbax restores into the new mesh's sharding), extended:
  # the same numbers as 1 device straight.
  done = _toy(*ARGS[:4], '3', *ARGS[5:], '--run-dir', str(moved))
  assert done.returncode == 0, done.stderr
  done = _toy('--resume', str(moved), '--iterations', '6', '--devices', '2')
  assert done.returncode == 0, done.stderr
  assert _lines(moved) == _lines(one)
  record = _config(moved)
  assert [l['mesh']['devices'] for l in record['launches']] == [4, 2]
  assert record['mesh']['devices'] == 2


@pytest.mark.parametrize('flags, needle', [
    (['--devices', '3'], '--seeds 4 is not a multiple of --devices 3'),
    (['--devices', '2', '--seed-block', '3'],
     '--seed-block 3 does not divide the 2 seeds'),
])
def test_a_mesh_that_cannot_split_the_seeds_is_one_line(tmp_path, flags,
                                                         needle):
  run_dir = tmp_path / 'r'
  done = _toy(*ARGS, *flags, '--run-dir', str(run_dir))
  assert done.returncode == 2, done.stderr
  lines = done.stderr.strip().splitlines()
  assert len(lines) == 1 and lines[0].startswith('error: '), done.stderr
  assert needle in lines[0]
  assert not run_dir.exists()


@pytest.mark.parametrize('flags, needle', [
    (['--devices', '0'], '--devices must be at least 1'),
    (['--devices', '2'], '--devices 2: only 1 cpu device available'),
])
def test_devices_flag_in_process_is_checked_before_compiling(
    tmp_path, monkeypatch, flags, needle):
  # This process sees one CPU device.
  from train import runner  # pylint: disable=g-import-not-at-top
  monkeypatch.setattr(runner, 'programs',
                      lambda *a, **k: pytest.fail('compiled'))
  err = io.StringIO()
  with contextlib.redirect_stdout(io.StringIO()), \
      contextlib.redirect_stderr(err):
    code = cli.main(['quick', '--seeds', '2', *flags, '--run-dir',
                     str(tmp_path / 'r')], registry=launcher_toy)
  assert code == 2, err.getvalue()
  assert needle in err.getvalue()
  assert not (tmp_path / 'r').exists()


# The golden records' small Goal GAN (tests/golden/harness.py).
GOALGAN_SMALL = ('--num_envs', '8', '--policy_iterations', '2', '--horizon',
                 '20', '--num_goals', '16', '--num_new_goals', '8',
                 '--gan_iterations', '4', '--gan_pretrain_iterations', '4',
                 '--label_episodes', '1', '--eval_every', '1',
                 '--ppo_minibatches', '2')


@pytest.mark.slow
def test_goalgan_point2d_same_bits_on_4_devices_as_on_1(tmp_path):
  """`python -m train goalgan_point2d --seeds 4 --devices 4` against
  `--devices 1` (4 forced CPU devices, 2 iterations): every per-seed metric
  equal. Before the normaliser was written with rsqrt, 24 of the 224
  values differed in their last bits (2026-12-21, CPU, 2 cores: 2 min 19 s
  alone, 6 min beside other jobs)."""
  lines = {}
  for devices in ('1', '4'):
    run_dir = tmp_path / f'd{devices}'
    done = subprocess.run(
        [sys.executable, '-m', 'train', 'goalgan_point2d', *GOALGAN_SMALL,
         '--seeds', '4', '--devices', devices, '--iterations', '2',
         '--checkpoint-every', '0', '--plot-every', '0', '--run-dir',
         str(run_dir)], env=_env(), cwd=REPO, capture_output=True,
        text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    lines[devices] = _lines(run_dir)
  assert len(lines['1']) == 8
  assert lines['4'] == lines['1']
