"""Several processes (hosts) as one run: `jax.distributed` and who writes.

Each process runs the same launcher on its own devices; `jax.devices()` then
spans every process, so the mesh (mjx_scales/sharding.py) splits the seeds
over all of them. Process 0 writes the run folder (config.json,
metrics.jsonl, tb/, plots/); checkpoints are written by every process, each
its own shards (Orbax's multi-process save).
"""

from __future__ import annotations

import sys

import jax

from train.errors import UsageError


def cluster_detected() -> str | None:
  """The name of the cluster (Slurm, Open MPI, Kubernetes, Cloud TPU) that
  JAX's autodetection finds in the environment, or None.

  As in JAX's own autodetection, opt-in-only methods are skipped: mpi4py's
  is "present" wherever the package is installed.
  """
  from jax._src import clusters  # pylint: disable=g-import-not-at-top
  for cluster in clusters.ClusterEnv._cluster_types:  # pylint: disable=protected-access
    if not cluster.opt_in_only_method and cluster.is_env_present():
      return cluster.__name__
  return None


def initialize(coordinator: str | None, num_processes: int | None,
               process_id: int | None) -> bool:
  """Joins the processes of a multi-process run; returns whether it did.

  With --coordinator, --num-processes and --process-id, those; with none
  of them, JAX's own autodetection where a cluster is detected, else a
  single process (nothing to join). A detected cluster that cannot name a
  coordinator (a container on Kubernetes that is no multi-process job,
  say) runs as a single process, with a one-line notice on stderr. Must
  run before JAX starts a backend.

  Raises:
    UsageError: only some of the three flags, or a process id out of range.
  """
  given = [coordinator, num_processes, process_id]
  if all(v is None for v in given):
    cluster = cluster_detected()
    if cluster is None:
      return False
    _cpu_collectives()
    try:
      jax.distributed.initialize()
    except ValueError as e:  # autodetection found no coordinator or count
      print(f'note: {cluster} environment detected but it names no '
            f'multi-process job ({e}); running as one process; pass '
            '--coordinator, --num-processes and --process-id to join one',
            file=sys.stderr)
      return False
    return True
  if any(v is None for v in given):
    raise UsageError('--coordinator HOST:PORT, --num-processes N and '
                     '--process-id K go together')
  if ':' not in coordinator:
    raise UsageError(f'--coordinator {coordinator!r}: expected HOST:PORT')
  if not 0 <= process_id < num_processes:
    raise UsageError(f'--process-id {process_id} is not in 0..'
                     f'{num_processes - 1}')
  _cpu_collectives()
  jax.distributed.initialize(coordinator_address=coordinator,
                             num_processes=num_processes,
                             process_id=process_id)
  return True


def _cpu_collectives() -> None:
  # CPU devices of different processes reduce through gloo (XLA's CPU
  # default has no cross-process collectives).
  jax.config.update('jax_cpu_collectives_implementation', 'gloo')


def is_primary() -> bool:
  """Whether this process writes the run folder."""
  return jax.process_index() == 0
