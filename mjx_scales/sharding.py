"""A sweep over a device mesh: seeds split across devices, no pmap.

A seed sweep is one program whose train state has the seeds as the leading
axis of every leaf (`sweep.vmap`). Seeds need no communication, so the mesh
splits that axis over its `SEEDS` devices: each device holds and steps its
own seeds, and `jax.jit` with the shardings below compiles one SPMD program
for all of them.

    mesh = sharding.make_mesh(4)
    state_sharding = sharding.sweep_shardings(abstract_state, mesh, seeds)
    step = jax.jit(step_fn, in_shardings=(state_sharding,),
                   out_shardings=(state_sharding, metrics_sharding))
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import jax
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from mjx_scales import sweep

# The mesh axes: seeds of a sweep, and the env batch within one seed.
SEEDS = 'seeds'
ENVS = 'envs'


def available(devices: Sequence[jax.Device] | None = None) -> int:
  """How many devices a mesh may use: every device of every process."""
  return len(jax.devices() if devices is None else devices)


def check_devices(num_devices: int, num_seeds: int,
                  devices: Sequence[jax.Device] | None = None,
                  num_env_devices: int = 1) -> None:
  """Refuses a device count the sweep cannot be split over.

  Raises:
    ValueError: more devices than there are, devices not a multiple of the
      env devices, or seeds not a multiple of the seed groups (each group
      of env devices must hold the same number of seeds).
  """
  have = available(devices)
  if num_devices < 1:
    raise ValueError(f'--devices must be at least 1, got {num_devices}')
  if num_env_devices < 1:
    raise ValueError(f'--env-devices must be at least 1, got '
                     f'{num_env_devices}')
  if num_devices > have:
    kind = (jax.devices() if devices is None else devices)[0].platform
    raise ValueError(f'--devices {num_devices}: only {have} {kind} '
                     f'device{"s" if have != 1 else ""} available')
  if num_devices % num_env_devices:
    raise ValueError(f'--devices {num_devices} is not a multiple of '
                     f'--env-devices {num_env_devices}')
  groups = num_devices // num_env_devices
  if num_seeds % groups:
    if num_env_devices == 1:
      raise ValueError(f'--seeds {num_seeds} is not a multiple of --devices '
                       f'{num_devices}: every device holds the same number '
                       'of seeds')
    raise ValueError(f'--seeds {num_seeds} is not a multiple of the {groups} '
                     f'seed groups (--devices {num_devices} / --env-devices '
                     f'{num_env_devices}): every group holds the same number '
                     'of seeds')


def make_mesh(num_devices: int | None = None, env_devices: int = 1,
              devices: Sequence[jax.Device] | None = None) -> Mesh:
  """A (SEEDS, ENVS) mesh of the first `num_devices` devices.

  Args:
    num_devices: devices in all (default: every device).
    env_devices: how many of them split each seed's env batch; the seeds
      are split over num_devices / env_devices.
    devices: where to take them from (default `jax.devices()`, which spans
      every process of a multi-host run).
  """
  devices = list(jax.devices() if devices is None else devices)
  num_devices = len(devices) if num_devices is None else num_devices
  if num_devices % env_devices:
    raise ValueError(f'{num_devices} devices do not split into groups of '
                     f'{env_devices}')
  grid = np.array(devices[:num_devices]).reshape(num_devices // env_devices,
                                                 env_devices)
  return Mesh(grid, (SEEDS, ENVS))


def describe(mesh: Mesh) -> dict[str, Any]:
  """The mesh as config.json records it."""
  devices = mesh.devices.reshape(-1)
  return {'devices': int(devices.size),
          'axes': {name: int(size) for name, size in mesh.shape.items()},
          'platform': devices[0].platform,
          'device_kind': devices[0].device_kind,
          'processes': len({d.process_index for d in devices})}


def env_devices(mesh: Mesh | None) -> int:
  """How many devices split each seed's env batch (1 without a mesh)."""
  return 1 if mesh is None else int(dict(mesh.shape).get(ENVS, 1))


def check_env_devices(num_env_devices: int, env_batch: int) -> None:
  """Refuses an env split the trainer cannot take.

  Raises:
    ValueError: the trainer does not split its envs (env_batch 0), or its
      env batch is not a multiple of the env devices.
  """
  if num_env_devices == 1:
    return
  if not env_batch:
    raise ValueError(f'--env-devices {num_env_devices}: this trainer does not '
                     'split its env batch over devices')
  if env_batch % num_env_devices:
    raise ValueError(f'--num_envs {env_batch} is not a multiple of '
                     f'--env-devices {num_env_devices}: every device steps '
                     'the same number of envs')


def shard_envs(tree: Any, axis: int = 0) -> Any:
  """`tree` with its env axis split over the ENVS axis of the current mesh.

  The rollout engine calls this on its env batch; XLA then partitions
  everything computed from the batch by env, and every reduction over envs
  (the policy gradient, the value fit, the normaliser's moments, the goal
  labels) becomes a cross-device all-reduce that XLA inserts. A no-op
  without a mesh, with one env device, and for a leaf whose env axis the
  devices do not divide (an evaluation batch of odd size stays whole).
  """
  mesh = jax.sharding.get_abstract_mesh()
  if mesh.empty or ENVS not in mesh.axis_names:
    return tree
  size = mesh.shape[ENVS]
  if size == 1:
    return tree

  def one(leaf):
    if not hasattr(leaf, 'ndim') or leaf.ndim <= axis or (
        leaf.shape[axis] % size):
      return leaf
    spec = P(*(None,) * axis, ENVS)
    return jax.lax.with_sharding_constraint(leaf, spec)

  return jax.tree.map(one, tree)


def replicated(mesh: Mesh) -> NamedSharding:
  return NamedSharding(mesh, P())


def seed_sharding(mesh: Mesh) -> NamedSharding:
  """Leading axis split over the SEEDS devices, the rest whole."""
  return NamedSharding(mesh, P(SEEDS))


def sweep_shardings(tree: Any, mesh: Mesh, num_seeds: int) -> Any:
  """A sharding per leaf of a sweep's `tree` (state or metrics).

  With more than one seed every leaf leads with the seed axis
  (`sweep.vmap`), which is split over the SEEDS devices; a single run is
  replicated.
  """
  if num_seeds == 1:
    return jax.tree.map(lambda _: replicated(mesh), tree)

  def one(leaf):
    if not leaf.shape or leaf.shape[0] != num_seeds:
      raise ValueError(f'a sweep leaf of shape {leaf.shape} does not lead '
                       f'with the {num_seeds} seeds')
    return seed_sharding(mesh)

  return jax.tree.map(one, tree)


def to_host(tree: Any) -> Any:
  """`tree` as numpy arrays on this process, whole: shards that other
  processes hold are gathered (a collective: every process must call it)."""
  def one(x):
    if isinstance(x, jax.Array) and not x.is_fully_addressable:
      return np.asarray(multihost_utils.process_allgather(x, tiled=True))
    return np.asarray(jax.device_get(x))
  return jax.tree.map(one, tree)


def place(tree: Any, shardings: Any) -> Any:
  """`tree` laid out as `shardings` say (on every device of the mesh)."""
  return jax.device_put(tree, shardings)


def with_shardings(tree: Any, shardings: Any) -> Any:
  """ShapeDtypeStructs of `tree` carrying `shardings`, for AOT tracing and
  Orbax's sharded restore."""
  return jax.tree.map(
      lambda a, s: jax.ShapeDtypeStruct(a.shape, a.dtype, sharding=s),
      tree, shardings)


def seed_program(fn: Callable[[Any], Any], mesh: Mesh, num_seeds: int,
                 block: int | None = None) -> Callable[[Any], Any]:
  """One seed's `fn` as a sweep over the mesh: [S, ...] in, [S, ...] out.

  Each SEEDS device takes its S / devices local seeds and runs them in
  blocks of `block` seeds, one block after another (`lax.map`), the seeds
  of a block vmapped together (`sweep.vmap`). XLA lowers some ops by their
  shape: on the CPU a matrix-vector product of one seed is fused into an
  elementwise loop, while the same product batched over seeds calls the
  library matmul, which sums in another order. So with a fixed block a
  seed sees the same program on any mesh; block 1 runs every seed as a
  single run's program. block None vmaps all local seeds at once (fastest;
  its last bits change with the device count).

  XLA compiles a program for one device without its partitioner, and there
  its simplifier rewrites some quotients (x / sqrt(v) as x * rsqrt(v))
  that a partitioned program keeps; code that would meet such a rewrite
  writes its result directly (`normalizer.normalize`), so 1 and 4 devices
  give the Goal GAN the same bits (docs/architecture.md, "Seeds over a
  device mesh").
  """
  devices = mesh.shape[SEEDS]
  if num_seeds % devices:
    raise ValueError(f'{num_seeds} seeds do not split over {devices} devices')
  local = num_seeds // devices
  block = local if block is None else block
  if block < 1 or local % block:
    raise ValueError(f'a seed block of {block} does not divide the {local} '
                     'seeds of each device')
  per_block = sweep.vmap(fn) if block > 1 else fn
  if env_devices(mesh) > 1:
    fn, per_block = whole_over_envs(fn), whole_over_envs(per_block)

  def on_device(x):
    if block == local:
      if block > 1:
        return per_block(x)
      return jax.tree.map(lambda a: a[None], fn(jax.tree.map(lambda a: a[0],
                                                             x)))
    blocks = jax.tree.map(
        lambda a: a.reshape(local // block, block, *a.shape[1:])
        if block > 1 else a, x)
    out = jax.lax.map(per_block, blocks)
    return jax.tree.map(
        lambda a: a.reshape(local, *a.shape[2:]) if block > 1 else a, out)

  # Manual over the seeds only: the envs axis stays XLA's to partition
  # (`shard_envs`).
  manual = {SEEDS} if env_devices(mesh) > 1 else frozenset()
  return jax.shard_map(on_device, mesh=mesh, in_specs=P(SEEDS),
                       out_specs=P(SEEDS), axis_names=manual, check_vma=False)


def env_program(fn: Callable[..., Any], mesh: Mesh) -> Callable[..., Any]:
  """`fn` traced with `mesh` current, so that its `shard_envs` split the env
  batch over the mesh's ENVS devices (for a run of one seed; a seed sweep
  gets the mesh from `seed_program`)."""
  if env_devices(mesh) == 1:
    return fn

  def under_mesh(*args):
    with jax.sharding.use_abstract_mesh(mesh.abstract_mesh):
      return whole_over_envs(fn)(*args)

  return under_mesh


def whole_over_envs(fn: Callable[..., Any]) -> Callable[..., Any]:
  """`fn` with every output whole on each env device.

  Inside, XLA may leave a result split by env (an evaluation's per-goal
  success); the train state must leave the step laid out as it came in, or
  the next call would not match the compiled program's input shardings.
  """
  def whole(*args):
    return jax.tree.map(
        lambda x: jax.lax.with_sharding_constraint(x, P()), fn(*args))

  return whole
