"""Orbax checkpoints of the whole train state, step = completed iterations.

Orbax's CheckpointManager writes each step into `<step>.orbax-checkpoint-tmp`
and renames it to `<step>` once every file is on disk (AtomicRenameTemporary-
Path, its default on local file systems), so a kill mid-save leaves only a
tmp folder that `latest_step` never lists. Saves are asynchronous: the next
iteration runs while the previous state is written.
"""

from __future__ import annotations

import pathlib
import shutil
from typing import Any

import jax
import orbax.checkpoint as ocp

from train.errors import UsageError

# What Orbax appends to a step folder until the save is complete.
_TMP_SUFFIX = '.orbax-checkpoint-tmp'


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
    """Restores step `step` into the structure, shapes and dtypes given.

    Args:
      step: a step `latest_step` or `all_steps` lists.
      abstract_state: `jax.eval_shape(init, ...)`: the pytree of
        ShapeDtypeStructs the experiment's init returns.

    Returns:
      The train state, on the default device.

    Raises:
      UsageError: the checkpoint is unreadable, or its tree, shapes or
        dtypes differ from `abstract_state` (Orbax itself would cast dtypes
        silently).
    """
    where = self.directory / str(step)
    try:
      stored = self._manager.item_metadata(step)
      stored_tree = getattr(stored, 'tree', stored)
      if stored_tree is None:
        raise ValueError('no metadata')
      stored_leaves = {
          keypath_str(p): (tuple(m.shape), str(m.dtype))
          for p, m in jax.tree_util.tree_leaves_with_path(stored_tree)}
    except Exception as e:  # pylint: disable=broad-except
      raise UsageError(f'cannot resume: checkpoint {where} is corrupt '
                       f'({_one_line(e)})') from None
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
    device = jax.sharding.SingleDeviceSharding(jax.devices()[0])
    target = jax.tree.map(
        lambda a: jax.ShapeDtypeStruct(a.shape, a.dtype, sharding=device),
        abstract_state)
    try:
      return self._manager.restore(step, args=ocp.args.StandardRestore(target))
    except Exception as e:  # pylint: disable=broad-except
      raise UsageError(f'cannot resume: checkpoint {where} is corrupt '
                       f'({_one_line(e)})') from None

  def remove_partial(self) -> list[pathlib.Path]:
    """Deletes the tmp folders of saves a killed launch never finished."""
    partial = sorted(self.directory.glob('*' + _TMP_SUFFIX + '*'))
    for path in partial:
      shutil.rmtree(path, ignore_errors=True)
    return partial

  def save(self, step: int, state: Any) -> None:
    """Starts saving `state` as step `step`; returns once it is on the host."""
    self._manager.save(step, args=ocp.args.StandardSave(state), force=True)

  def wait(self) -> None:
    """Blocks until every started save is renamed into place."""
    self._manager.wait_until_finished()

  def close(self) -> None:
    self._manager.wait_until_finished()
    self._manager.close()


def _one_line(e: BaseException) -> str:
  text = ' '.join(str(e).split()) or type(e).__name__
  return text if len(text) <= 300 else text[:297] + '...'
