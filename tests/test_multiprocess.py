"""Two processes on localhost (CPU) run one sweep as one run: the same
per-seed metrics as one process, with process 0 writing the run folder.

Each process sees one CPU device; `jax.distributed` (gloo collectives on
the CPU) joins them into a mesh of 2, one seed each. The reference is one
process with 2 forced CPU devices: the same partitioned program.
"""

from __future__ import annotations

import json
import os
import pathlib
import socket
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path[:0] = [str(REPO / 'tests')]

import run_records  # pylint: disable=g-import-not-at-top,wrong-import-position

pytestmark = pytest.mark.optimized

TINY = ['--num_envs', '8', '--policy_iterations', '2', '--horizon', '20',
        '--num_goals', '16', '--num_new_goals', '8', '--eval_every', '1',
        '--ppo_minibatches', '2']
ARGS = ['point_ppo', *TINY, '--seeds', '2', '--iterations', '2',
        '--plot-every', '0', '--checkpoint-every', '1']
TIMEOUT_S = 600


def _env(devices: int = 1) -> dict[str, str]:
  path = os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH'))
                         if p)
  env = dict(os.environ, PYTHONPATH=path, JAX_PLATFORMS='cpu',
             MJX_SCALES_JAX_CACHE='off')
  env.pop('XLA_FLAGS', None)
  if devices > 1:
    env['XLA_FLAGS'] = f'--xla_force_host_platform_device_count={devices}'
  return env


def _free_port() -> int:
  with socket.socket() as s:
    s.bind(('127.0.0.1', 0))
    return s.getsockname()[1]


def _tail(text: str, lines: int = 15) -> str:
  return '\n'.join(text.strip().splitlines()[-lines:])


def test_two_processes_run_one_sweep_as_one_process_does(tmp_path):
  run_dir, logs = tmp_path / 'two', []
  port = _free_port()
  procs = []
  try:
    for k in range(2):
      log = open(tmp_path / f'process_{k}.log', 'w+')
      logs.append(log)
      procs.append(subprocess.Popen(
          [sys.executable, '-m', 'train', *ARGS, '--run-dir', str(run_dir),
           '--coordinator', f'127.0.0.1:{port}', '--num-processes', '2',
           '--process-id', str(k)],
          env=_env(), cwd=REPO, stdout=log, stderr=subprocess.STDOUT))
    codes = []
    for proc in procs:
      try:
        codes.append(proc.wait(timeout=TIMEOUT_S))
      except subprocess.TimeoutExpired:
        codes.append(None)
  finally:
    for proc in procs:
      if proc.poll() is None:
        proc.kill()
        proc.wait()
  outputs = []
  for log in logs:
    log.seek(0)
    outputs.append(log.read())
    log.close()
  for k, (code, text) in enumerate(zip(codes, outputs)):
    assert code == 0, (f'process {k} of 2 ended with '
                       f'{"a timeout" if code is None else code}:\n'
                       f'{_tail(text)}')
  one = tmp_path / 'one'
  done = subprocess.run([sys.executable, '-m', 'train', *ARGS, '--devices',
                         '2', '--run-dir', str(one)], env=_env(2), cwd=REPO,
                        capture_output=True, text=True, timeout=TIMEOUT_S)
  assert done.returncode == 0, _tail(done.stderr)
  two_lines, one_lines = run_records.metrics_lines(run_dir), \
      run_records.metrics_lines(one)
  assert len(two_lines) == 4  # 2 iterations x 2 seeds, written once
  assert two_lines == one_lines
  mesh = json.loads((run_dir / 'config.json').read_text())['mesh']
  assert mesh['processes'] == 2 and mesh['devices'] == 2
  # Both processes' shards of each checkpoint are in place.
  assert sorted(p.name for p in (run_dir / 'checkpoints').iterdir()
                if p.name.isdigit()) == ['0', '1', '2']


def test_a_cluster_without_a_coordinator_runs_as_one_process(monkeypatch,
                                                             capsys):
  # A container on Kubernetes (KUBERNETES_SERVICE_HOST set) that is no
  # multi-process job: JAX's autodetection then names no coordinator.
  from train import distributed  # pylint: disable=g-import-not-at-top
  import jax  # pylint: disable=g-import-not-at-top

  def no_coordinator():
    raise ValueError('coordinator_address should be defined.')

  monkeypatch.setattr(distributed, 'cluster_detected', lambda: 'K8sCluster')
  monkeypatch.setattr(distributed, '_cpu_collectives', lambda: None)
  monkeypatch.setattr(jax.distributed, 'initialize', no_coordinator)
  assert distributed.initialize(None, None, None) is False
  assert 'K8sCluster environment detected' in capsys.readouterr().err
  monkeypatch.setattr(distributed, 'cluster_detected', lambda: None)
  assert distributed.initialize(None, None, None) is False


def test_an_installed_mpi4py_is_no_cluster(monkeypatch):
  # JAX's autodetection skips opt-in-only methods; mpi4py's is "present"
  # wherever the package is installed.
  from jax._src.clusters import mpi4py_cluster  # pylint: disable=g-import-not-at-top
  from train import distributed  # pylint: disable=g-import-not-at-top
  monkeypatch.setattr(mpi4py_cluster.Mpi4pyCluster, 'is_env_present',
                      classmethod(lambda cls: True))
  for name in ('SLURM_JOB_ID', 'OMPI_MCA_orte_hnp_uri', 'PMIX_SERVER_URI',
               'KUBERNETES_SERVICE_HOST', 'TPU_WORKER_HOSTNAMES'):
    monkeypatch.delenv(name, raising=False)
  assert distributed.cluster_detected() is None
