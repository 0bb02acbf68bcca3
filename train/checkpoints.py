"""Orbax checkpoints of the whole train state, step = completed iterations.

Orbax's CheckpointManager writes each step into `<step>.orbax-checkpoint-tmp`
and renames it to `<step>` once every file is on disk (AtomicRenameTemporary-
Path, its default on local file systems), so a kill mid-save leaves only a
tmp folder that `latest_step` never lists. Saves are asynchronous: the next
iteration runs while the previous state is written.

Integrity: each checkpoint's step metadata (Orbax's custom metadata, written
inside the step folder before its rename) holds a CRC-32 of every leaf's
bytes and the experiment it belongs to (`stamp`); a restore recomputes the
sums and refuses a checkpoint whose bytes changed, naming the one before.
A state with NaN or Inf in it is never saved.
"""

from __future__ import annotations

import contextlib
import logging
import os
import pathlib
import re
import shutil
import zlib
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from mjx_scales import sharding
from train.errors import NonFiniteError, UsageError

# What Orbax appends to a step folder until the save is complete.
_TMP_SUFFIX = '.orbax-checkpoint-tmp'


@contextlib.contextmanager
def _quiet_reads():
  """Orbax logs (absl ERROR, on stderr) each unreadable metadata file
  before raising or returning None; the caller reports it in one line, so
  the log is dropped unless MJX_SCALES_DEBUG=1."""
  absl = logging.getLogger('absl')
  previous = absl.level
  if os.environ.get('MJX_SCALES_DEBUG') != '1':
    absl.setLevel(logging.CRITICAL)
  try:
    yield
  finally:
    absl.setLevel(previous)


def keypath_str(path: tuple[Any, ...]) -> str:
  """A pytree key path as 'a/0/b', whatever the containers' kinds."""
  parts = []
  for entry in path:
    for attr in ('key', 'name', 'idx'):
      if hasattr(entry, attr):
        parts.append(str(getattr(entry, attr)))
        break
    else:
      parts.append(str(entry))
  return '/'.join(parts)


def host_leaves(state: Any) -> dict[str, np.ndarray]:
  """Every leaf of `state` on the host, by key path; typed PRNG keys as
  their key data (what Orbax stores)."""
  def to_host(x):
    dtype = getattr(x, 'dtype', None)
    if dtype is not None and jax.dtypes.issubdtype(dtype,
                                                   jax.dtypes.prng_key):
      x = jax.random.key_data(x)
    return x
  leaves = sharding.to_host(jax.tree.map(to_host, state))
  return {keypath_str(p): np.asarray(x)
          for p, x in jax.tree_util.tree_leaves_with_path(leaves)}


def checksums(leaves: dict[str, np.ndarray]) -> dict[str, str]:
  """CRC-32 of each leaf's dtype, shape and bytes, as hex."""
  out = {}
  for path, x in leaves.items():
    head = f'{x.dtype.str}{x.shape}'.encode()
    out[path] = f'{zlib.crc32(np.ascontiguousarray(x).tobytes(), zlib.crc32(head)):08x}'
  return out


def non_finite(leaves: dict[str, np.ndarray]) -> list[str]:
  """The key paths of the float leaves holding a NaN or an Inf."""
  return [path for path, x in leaves.items()
          if np.issubdtype(x.dtype, np.inexact) and not np.isfinite(x).all()]


def _stored_leaf(leaf: jax.ShapeDtypeStruct) -> tuple[tuple[int, ...], str]:
  """(shape, dtype) as Orbax stores the leaf: typed PRNG keys as key data."""
  if jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key):
    leaf = jax.eval_shape(jax.random.key_data, leaf)
  return tuple(leaf.shape), str(leaf.dtype)


def _describe(shape: tuple[int, ...], dtype: str) -> str:
  return f'{dtype}[{",".join(map(str, shape))}]'


class Checkpoints:
  """The run folder's checkpoints/ directory.

  Args:
    directory: run_dir/checkpoints.
    keep: how many of the latest checkpoints to keep.
    create: make the directory if missing. False opens an existing one
      without writing anything, for the checks made before a resume.
  """

  def __init__(self, directory: pathlib.Path, keep: int = 3,
               create: bool = True):
    # Orbax's tensorstore backend rejects relative paths.
    directory = pathlib.Path(directory).absolute()
    self.directory = directory
    self._stamp: dict[str, Any] = {}
    options = ocp.CheckpointManagerOptions(
        create=create,
        preservation_policy=ocp.checkpoint_managers.LatestN(keep),
        enable_async_checkpointing=True,
        # Never touch what a previous launch left; Orbax ignores tmp folders.
        cleanup_tmp_directories=False)
    self._manager = ocp.CheckpointManager(
        directory, item_handlers=ocp.StandardCheckpointHandler(),
        options=options)

  @classmethod
  def open_existing(cls, directory: pathlib.Path, keep: int = 3
                    ) -> 'Checkpoints':
    """Opens a run's checkpoints for a resume; writes nothing.

    Raises:
      UsageError: there is no complete checkpoint.
    """
    if not directory.is_dir():
      raise UsageError(f'cannot resume: {directory.parent} has no checkpoints')
    try:
      with _quiet_reads():
        ckpts = cls(directory, keep, create=False)
        latest = ckpts.latest_step()
    except Exception as e:  # pylint: disable=broad-except
      raise UsageError(f'cannot resume: {directory} is unreadable '
                       f'({_one_line(e)})') from None
    if latest is None:
      ckpts.close()
      raise UsageError(f'cannot resume: {directory.parent} has no complete '
                       'checkpoint')
    return ckpts

  def latest_step(self) -> int | None:
    return self._manager.latest_step()

  def all_steps(self) -> list[int]:
    """The complete checkpoints' iterations, ascending."""
    return sorted(self._manager.all_steps())

  def restore(self, step: int, abstract_state: Any) -> Any:
    """See `_restore`; Orbax's own logs of a damaged file are dropped."""
    with _quiet_reads():
      return self._restore(step, abstract_state)

  def _restore(self, step: int, abstract_state: Any) -> Any:
    """Restores step `step` into the structure, shapes and dtypes given.

    Args:
      step: a step `latest_step` or `all_steps` lists.
      abstract_state: `jax.eval_shape(init, ...)`: the pytree of
        ShapeDtypeStructs the experiment's init returns; a leaf with a
        `sharding` is restored with it.

    Returns:
      The train state, on the default device or as sharded.

    Raises:
      UsageError: the checkpoint is unreadable, or its tree, shapes or
        dtypes differ from `abstract_state` (Orbax itself would cast dtypes
        silently).
    """
    where = self.directory / str(step)
    try:
      custom = self._manager.metadata(step).custom_metadata or {}
      sums = custom.get('checksums') if isinstance(custom, dict) else None
      if not isinstance(sums, dict) or not sums:
        raise ValueError('it carries no checksums')
      stored = self._manager.item_metadata(step)
      stored_tree = getattr(stored, 'tree', stored)
      if stored_tree is None:
        raise ValueError('no metadata')
      stored_leaves = {
          keypath_str(p): (tuple(m.shape), str(m.dtype))
          for p, m in jax.tree_util.tree_leaves_with_path(stored_tree)}
    except Exception as e:  # pylint: disable=broad-except
      raise UsageError(f'cannot resume: checkpoint {where} is corrupt '
                       f'({_one_line(e)}){self._offer(step)}') from None
    wanted = {keypath_str(p): _stored_leaf(a)
              for p, a in jax.tree_util.tree_leaves_with_path(abstract_state)}
    for path in sorted(set(wanted) | set(stored_leaves)):
      if path not in stored_leaves:
        problem = f'{path} is missing from it'
      elif path not in wanted:
        problem = f'it has {path}, which the train state lacks'
      elif stored_leaves[path] != wanted[path]:
        problem = (f'{path} is {_describe(*stored_leaves[path])} in it but '
                   f'{_describe(*wanted[path])} in the train state')
      else:
        continue
      raise UsageError(f'cannot resume: checkpoint {where} does not match the '
                       f"experiment's train state: {problem}")
    # Each leaf lands as the caller's sharding says (a run checkpointed on
    # one mesh resumes on another); unsharded leaves on the default device.
    device = jax.sharding.SingleDeviceSharding(jax.devices()[0])
    target = jax.tree.map(
        lambda a: jax.ShapeDtypeStruct(
            a.shape, a.dtype,
            sharding=(a.sharding if isinstance(getattr(a, 'sharding', None),
                                               jax.sharding.Sharding)
                      else device)), abstract_state)
    try:
      state = self._manager.restore(step,
                                    args=ocp.args.StandardRestore(target))
    except Exception as e:  # pylint: disable=broad-except
      raise UsageError(f'cannot resume: checkpoint {where} is corrupt '
                       f'({_one_line(e)}){self._offer(step)}') from None
    leaves = host_leaves(state)
    found = checksums(leaves)
    for path in sorted(set(found) | set(sums)):
      if sums.get(path) != found.get(path):
        raise UsageError(f'cannot resume: checkpoint {where} fails '
                         f'verification ({path} differs from its checksum)'
                         f'{self._offer(step)}')
    bad = non_finite(leaves)
    if bad:
      raise NonFiniteError(f'cannot resume: checkpoint {where} holds NaN or '
                           f'Inf in {bad[0]}{self._offer(step)}')
    return state

  def _offer(self, step: int) -> str:
    """'; the previous checkpoint is N: ...', or '' if there is none."""
    earlier = [s for s in self.all_steps() if s < step]
    if not earlier:
      return ''
    return (f'; the previous checkpoint is {earlier[-1]}: move '
            f'{self.directory / str(step)} aside to resume from it')

  def remove_partial(self) -> list[pathlib.Path]:
    """Deletes the tmp folders of saves a killed launch never finished."""
    partial = sorted(self.directory.glob('*' + _TMP_SUFFIX + '*'))
    for path in partial:
      shutil.rmtree(path, ignore_errors=True)
    return partial

  def save(self, step: int, state: Any, stamp: dict[str, Any] | None = None
           ) -> None:
    """Starts saving `state` as step `step`; returns once it is on the host.

    Args:
      step: the iteration the state is after.
      state: the train state.
      stamp: JSON data naming the experiment (config, seeds), kept beside
        the checksums so that a resume can tell a hand-edited config.json.

    Raises:
      NonFiniteError: the state holds NaN or Inf; nothing is written.
    """
    leaves = host_leaves(state)
    bad = non_finite(leaves)
    if bad:
      raise NonFiniteError(f'refusing to checkpoint iteration {step}: '
                           f'{bad[0]} holds NaN or Inf')
    metadata = {'checksums': checksums(leaves),
                'stamp': self._stamp if stamp is None else stamp}
    self._manager.save(step, args=ocp.args.StandardSave(state), force=True,
                       custom_metadata=metadata)

  def set_stamp(self, stamp: dict[str, Any]) -> None:
    """The stamp every later `save` records by default."""
    self._stamp = dict(stamp)

  def stamp(self, step: int) -> dict[str, Any] | None:
    """The `stamp` saved with step `step` (None if it has none)."""
    try:
      with _quiet_reads():
        custom = self._manager.metadata(step).custom_metadata or {}
    except Exception:  # pylint: disable=broad-except
      return None
    stamp = custom.get('stamp') if isinstance(custom, dict) else None
    return stamp if isinstance(stamp, dict) else None

  def wait(self) -> None:
    """Blocks until every started save is renamed into place."""
    self._manager.wait_until_finished()

  def close(self) -> None:
    self._manager.wait_until_finished()
    self._manager.close()


# What pybind11 and tensorstore put in their messages: object reprs with
# addresses, and the spec or status payload after the first line's reason.
_REPR = re.compile(r'<[^<>]*\bat 0x[0-9a-fA-F]+>|\[source locations=[^\]]*\]'
                   r'|\{"[^{}]*\}')


def _one_line(e: BaseException) -> str:
  text = _REPR.sub('', str(e))
  text = ' '.join(text.split()) or type(e).__name__
  return text if len(text) <= 200 else text[:197] + '...'
