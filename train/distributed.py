"""Several processes (hosts) as one run: `jax.distributed` and who writes.

Each process runs the same launcher on its own devices; `jax.devices()` then
spans every process, so the mesh (mjx_scales/sharding.py) splits the seeds
over all of them. Process 0 writes the run folder (config.json,
metrics.jsonl, tb/, plots/); checkpoints are written by every process, each
its own shards (Orbax's multi-process save).
"""

from __future__ import annotations

import jax

from train.errors import UsageError


def cluster_detected() -> bool:
  """Whether JAX's cluster autodetection finds a cluster (Slurm, Open MPI,
  Kubernetes, Cloud TPU) in the environment."""
  from jax._src import clusters  # pylint: disable=g-import-not-at-top
  return any(c.is_env_present() for c in clusters.ClusterEnv._cluster_types)  # pylint: disable=protected-access


def initialize(coordinator: str | None, num_processes: int | None,
               process_id: int | None) -> bool:
  """Joins the processes of a multi-process run; returns whether it did.

  With --coordinator, --num-processes and --process-id, those; with none
  of them, JAX's own autodetection where a cluster is detected, else a
  single process (nothing to join). Must run before JAX starts a backend.

  Raises:
    UsageError: only some of the three flags, or a process id out of range.
  """
  given = [coordinator, num_processes, process_id]
  if all(v is None for v in given):
    if not cluster_detected():
      return False
    _cpu_collectives()
    jax.distributed.initialize()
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
