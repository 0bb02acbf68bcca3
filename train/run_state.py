"""A run folder read back: its preset's config and Experiment, and a
checkpoint's train state.

What `python -m train evaluate`, `video` and `pictures` restore
(train/evaluate.py), and what a manager preset loads its frozen skills from
(train/presets/hier.py). Both functions take the registry the run's preset
is in (train/registry.py); nothing here imports a preset family.
"""

from __future__ import annotations

import contextlib
import io
import pathlib
from typing import Any

from train import configs
from train import registry as registry_lib
from train import run_folder
from train.errors import NonFiniteError, UsageError


def load_run_experiment(run_dir: pathlib.Path, registry: Any,
                        verb: str = 'evaluate',
                        overrides: dict[str, str] | None = None):
  """(record, config, exp): config.json's record, the preset's config (with
  `overrides`, FIELD -> text, applied and validated) and its Experiment,
  built without touching the checkpoints.

  Raises:
    UsageError: not a run folder (the message starts with 'cannot {verb}').
  """
  record = run_folder.read_config(run_dir, verb)
  entry = registry_lib.preset_class(registry, record['preset'])
  config = configs.from_json(registry_lib.preset_config(entry),
                             record.get('config', {}))
  if overrides:
    config = configs.apply_overrides(config, overrides, record['preset'])
    try:
      config.validate()
    except ValueError as e:
      raise UsageError(f'cannot {verb} {run_dir} with --set: {e}') from None
  with contextlib.redirect_stdout(io.StringIO()):
    exp = registry.build_experiment(config)
  return record, config, exp


def load_run_state(run_dir: pathlib.Path, checkpoint: int | None,
                   registry: Any, verb: str = 'evaluate',
                   loaded=None):
  """Restores a run's checkpoint (default: its latest).

  Args:
    loaded: `load_run_experiment`'s result, if the caller has it already.

  Returns:
    (record, config, exp, step, state, options): config.json's record, the
    preset's config and Experiment, the checkpoint's iteration, the train
    state (leading seed axis for a sweep) and the run's RunOptions.

  Raises:
    UsageError: not a run folder or no such checkpoint (messages start with
      'cannot {verb}').
  """
  record, config, exp = loaded or load_run_experiment(run_dir, registry, verb)
  # Deferred: JAX is not needed for the checks above.
  import jax  # pylint: disable=import-outside-toplevel
  from train import checkpoints as checkpoints_lib  # pylint: disable=import-outside-toplevel
  from train import runner  # pylint: disable=import-outside-toplevel
  runner.enable_compilation_cache()
  options = runner.RunOptions(iterations=int(record.get('iterations', 1)),
                              seeds=int(record.get('seeds', 1)),
                              base_seed=int(record.get('seed', 0)))
  directory = run_dir / run_folder.CHECKPOINTS
  if not directory.is_dir():
    raise UsageError(f'cannot {verb} {run_dir}: it has no checkpoints')
  # Never saves, so the preservation policy never deletes anything.
  ckpts = checkpoints_lib.Checkpoints(directory, create=False)
  try:
    steps = ckpts.all_steps()
    if not steps:
      raise UsageError(f'cannot {verb} {run_dir}: no complete checkpoint')
    step = steps[-1] if checkpoint is None else checkpoint
    if step not in steps:
      raise UsageError(f'cannot {verb} {run_dir}: no checkpoint at '
                       f'iteration {step} (there are '
                       f'{", ".join(map(str, steps))})')
    init, _ = runner.programs(exp, options.seeds)
    abstract = jax.eval_shape(init, runner.seed_keys(options))
    try:
      state = ckpts.restore(step, abstract)
    except (UsageError, NonFiniteError) as e:
      # The restore's messages are written for a resume; a state with NaN
      # or Inf is refused as well (it would measure 0 without a word).
      raise type(e)(str(e).replace('cannot resume', f'cannot {verb}', 1)
                    .replace(' to resume from it', f' to {verb} it')
                    ) from None
  finally:
    ckpts.close()
  return record, config, exp, step, state, options
