"""`python -m train` / `mjx-scales`: parse, check, then hand over to the runner.

Every check on the command line, the config and the run folder happens here
or early in `runner.run`, before anything is compiled or written; a failing
one prints one line `error: ...` on stderr and exits 2 (set
MJX_SCALES_DEBUG=1 for the traceback).
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import io
import logging
import os
import pathlib
import sys
import traceback
from typing import Any, Sequence

from train import configs
from train import gl_backend
from train import run_folder
from train import stop_signals
from train import xla_workarounds
from train.errors import ExperimentError, NonFiniteError, UsageError

USAGE = """\
usage: python -m train PRESET [--FIELD VALUE ...] --run-dir DIR [options]
       python -m train [PRESET] --resume DIR [options]
       python -m train list
       python -m train PRESET --help
       python -m train compare RUN_DIR ... --out DIR   (train/compare.py)
       python -m train evaluate RUN_DIR [--checkpoint N] [--episodes K]
                                         [--deterministic] [--set FIELD=VALUE ...]
                                         (train/evaluate.py)
       python -m train campaign STORE --budget T   (train/campaign.py)
       python -m train report STORE
       python -m train video RUN_DIR --out FILE.mp4 [--checkpoint N]
                                      [--episodes K] [--task-from eval|goals|starts]
                                      [--seed-index S]   (train/video_command.py)
       python -m train pictures RUN_DIR [--out DIR] [--checkpoint N]
                                         (train/plots/pictures.py)

Runs a preset (train/presets/__init__.py) into a run folder: config.json,
metrics.jsonl, tb/, checkpoints/, plots/.

  PRESET                  a preset name; `python -m train list` lists them
  --FIELD VALUE           override a config field (PRESET --help lists them):
                          ints, floats, bools (true/false/1/0), strings, and
                          comma lists (--hidden 64,64); --group.field for
                          nested configs; --FIELD=VALUE works too
  --run-dir DIR           the run folder; must be missing or empty
  --resume DIR            continue the run in DIR from its latest checkpoint;
                          only the options below may change (the preset and
                          config are read from DIR/config.json)
options:
  --seeds N               run N seeds as one vmapped program (default 1);
                          seed k uses jax.random.PRNGKey(seed + k)
  --seed S                the first seed, when the config has no `seed`
                          field of its own (default 0)
  --iterations N          outer iterations (default: the preset's); also
                          sets the config's `iterations` field, if any, on a
                          new run; on --resume only the loop count changes,
                          so raising it extends a run
  --checkpoint-every N    checkpoint every N iterations; 0: only at the end
                          (default: iterations / 10)
  --plot-every N          plot every N iterations; 0: only at the end
                          (default: iterations / 10)
  --log-every N           without a TTY, print progress every N iterations
                          (default: iterations / 50)
  --keep-checkpoints N    keep the N latest checkpoints (default 3)
  --time-budget T         stop, checkpointed, before an iteration that would
                          end more than T after the launch (seconds, or with
                          a unit: 90s, 20m, 2h); --resume continues it
  --video-every N         write a rollout video into plots/ every N
                          iterations (default 0: never; train/video.py)
  --devices N             split the seeds over N devices (default: all that
                          divide --seeds); recorded as `mesh` in config.json
  --seed-block K          vmap K seeds of a device together, blocks in turn
                          (default 1 on CPU: same bits on any mesh; 0: all)
  --env-devices E         split each seed's env batch over E of the devices
                          (default 1); seeds go over devices / E groups
  --coordinator HOST:PORT, --num-processes N, --process-id K
                          one of N processes of a multi-process run
                          (jax.distributed; without them a detected cluster
                          is joined); process 0 writes the run folder
  -h, --help              this help

environment: MJX_SCALES_JAX_CACHE (JAX compilation cache folder, default
~/.cache/mjx_scales/jax; 'off' disables), MJX_SCALES_DEBUG=1 (tracebacks).
"""

# Launcher flags; every other --key is a config field.
_INT_FLAGS = ('seeds', 'iterations', 'checkpoint_every', 'plot_every',
              'log_every', 'keep_checkpoints', 'video_every', 'devices',
              'seed_block', 'env_devices', 'num_processes', 'process_id')
_PATH_FLAGS = ('run_dir', 'resume')
_STRING_FLAGS = ('coordinator',)
_DURATION_FLAGS = ('time_budget',)
# Config fields naming a task; their values must be in envs.ALL_ENVS.
_TASK_FIELDS = ('task', 'env')
# Config fields holding the run length: a new run's --iterations sets them
# too, so that the experiment and config.json agree with the launcher.
_ITERATION_FIELDS = ('iterations', 'num_iterations')


@dataclasses.dataclass
class _Command:
  positional: list[str] = dataclasses.field(default_factory=list)
  launcher: dict[str, str] = dataclasses.field(default_factory=dict)
  overrides: dict[str, str] = dataclasses.field(default_factory=dict)
  help: bool = False


def _is_number(text: str) -> bool:
  try:
    float(text)
  except ValueError:
    return False
  return True


def _split(argv: Sequence[str]) -> _Command:
  """Sorts argv into positionals, launcher flags and config overrides.

  Hand-rolled rather than argparse: overrides are open-ended, and values
  such as `-1` or `1e-3` must never be taken for flags or positionals.
  """
  cmd = _Command()
  i = 0
  while i < len(argv):
    token = argv[i]
    if token in ('-h', '--help'):
      cmd.help = True
      i += 1
    elif token.startswith('--') and len(token) > 2:
      name, eq, value = token[2:].partition('=')
      if not eq:
        if i + 1 >= len(argv) or (argv[i + 1].startswith('--')
                                  and not _is_number(argv[i + 1])):
          raise UsageError(f'--{name} needs a value')
        value = argv[i + 1]
        i += 2
      else:
        i += 1
      key = name.replace('-', '_')
      target = (cmd.launcher
                if key in (_INT_FLAGS + _PATH_FLAGS + _DURATION_FLAGS
                           + _STRING_FLAGS)
                else cmd.overrides)
      if key in target:
        raise UsageError(f'--{name} is given twice')
      target[key] = value
    elif token.startswith('-') and not _is_number(token):
      raise UsageError(f'unknown flag {token}; see `python -m train --help`')
    else:
      cmd.positional.append(token)
      i += 1
  if len(cmd.positional) > 1:
    raise UsageError(f'unexpected argument {cmd.positional[1]!r}; overrides '
                     'are written --FIELD VALUE')
  return cmd


def load_registry() -> Any:
  try:
    # The presets import envs, whose dependencies print import chatter on
    # stdout; keep it off the listing and the one-line errors.
    with contextlib.redirect_stdout(io.StringIO()):
      from train import presets  # pylint: disable=g-import-not-at-top
  except ModuleNotFoundError as e:
    if e.name in ('train.presets',):
      raise UsageError('train/presets/__init__.py does not exist yet') from None
    raise
  return presets


def preset_class(registry: Any, name: str) -> Any:
  # Deferred: train/registry.py's own imports stay off --help's path.
  from train import registry as registry_lib  # pylint: disable=g-import-not-at-top
  return registry_lib.preset_class(registry, name)


def registry_preset_config(entry: Any) -> Any:
  from train import registry as registry_lib  # pylint: disable=g-import-not-at-top
  return registry_lib.preset_config(entry)


def registry_config_type(entry: Any) -> type:
  from train import registry as registry_lib  # pylint: disable=g-import-not-at-top
  return registry_lib.config_type(entry)


def _tasks() -> tuple[str, ...] | None:
  """envs.ALL_ENVS, or None where envs does not import."""
  try:
    # envs' dependencies print import chatter on stdout; keep it off the
    # one-line errors and the listing.
    with contextlib.redirect_stdout(io.StringIO()):
      import envs  # pylint: disable=g-import-not-at-top
    return tuple(envs.ALL_ENVS)
  except Exception:  # pylint: disable=broad-except
    if os.environ.get('MJX_SCALES_DEBUG') == '1':
      traceback.print_exc()
    return None


def _one_line(text: Any) -> str:
  return ' '.join(str(text).split())


def _validate(config: Any, preset: str) -> None:
  for key, value in configs.non_finite_fields(config):
    raise UsageError(f'invalid config for preset {preset!r}: --{key} must be '
                     f'finite, got {value!r}')
  validate = getattr(config, 'validate', None)
  if validate is not None:
    try:
      validate()
    except ValueError as e:
      raise UsageError(f'invalid config for preset {preset!r}: '
                       f'{_one_line(e)}') from None
  named = configs.string_fields(config, _TASK_FIELDS)
  if named:
    tasks = _tasks()
    for key, value in named.items():
      if tasks is not None and value not in tasks:
        close = difflib.get_close_matches(value, tasks, n=1)
        hint = f'; did you mean {close[0]!r}?' if close else ''
        raise UsageError(f'unknown task --{key} {value!r}{hint} (known: '
                         f'{", ".join(tasks)})')


def _int_flag(cmd: _Command, key: str, minimum: int) -> int | None:
  if key not in cmd.launcher:
    return None
  flag = '--' + key.replace('_', '-')
  value = configs.parse_value(cmd.launcher[key], int, flag)
  if value < minimum:
    raise UsageError(f'{flag} must be at least {minimum}, got {value}')
  return value


def _list(registry: Any) -> None:
  presets = registry.PRESETS
  print('presets:')
  width = max((len(n) for n in presets), default=0)
  ref_width = max((len(str(getattr(c, 'thesis_ref', '')))
                   for c in presets.values()), default=0)
  for name in sorted(presets):
    cls = presets[name]
    ref = str(getattr(cls, 'thesis_ref', ''))
    print(f'  {name:<{width}}  {ref:<{ref_width}}  '
          f'{_one_line(getattr(cls, "description", ""))}')
  tasks = _tasks()
  print('tasks:')
  if tasks is None:
    print('  (module envs does not import; set MJX_SCALES_DEBUG=1 to see why)')
  for task in tasks or ():
    print(f'  {task}')


def _preset_help(name: str, entry: Any) -> None:
  print(f'usage: python -m train {name} [--FIELD VALUE ...] --run-dir DIR '
        '[options]\n')
  description = _one_line(getattr(entry, 'description', ''))
  ref = getattr(entry, 'thesis_ref', '')
  print(f'{name}: {description}' + (f' ({ref})' if ref else ''))
  cls = registry_config_type(entry)
  rows = configs.describe(registry_preset_config(entry))
  width = max((len(flag) for flag, _, _ in rows), default=0)
  if configs.is_tree(cls):
    # A config tree: one section per group, then the short forms.
    parts: dict[str, list] = {}
    for row in rows:
      head = row[0][2:].split('.')[0] if '.' in row[0] else ''
      parts.setdefault(head, []).append(row)
    sections = [(f'{head} group:' if head else 'config fields (defaults are '
                 'the preset):', part) for head, part in parts.items()]
  else:
    sections = [('config fields (defaults are the preset):', rows)]
  for title, part in sections:
    if part:
      print(f'\n{title}')
    for flag, type_name, default in part:
      note = ('  (set by --iterations)' if flag[2:] in _ITERATION_FIELDS
              else '')
      print(f'  {flag:<{width}}  {type_name}, default {default}{note}')
  if configs.is_tree(cls):
    forms = configs.short_forms(cls)
    print('\nshort forms (each sets the dotted fields it names):')
    for short in sorted(forms):
      print(f'  --{short:<{width - 2}}  ' +
            ', '.join(f'--{p}' for p in forms[short]))
  print('\nlauncher options: see `python -m train --help`')


def _run(argv: Sequence[str], registry: Any) -> int:
  """main without the error handling; returns the exit code."""
  if argv and argv[0] in ('compare', 'evaluate'):
    # They write no run folder: Python's own handlers stop them at once.
    stop_signals.check()
    stop_signals.restore()
  if argv and argv[0] == 'compare':
    # Another tool with flags of its own (train/compare.py): hand it the rest.
    try:
      from train import compare  # pylint: disable=g-import-not-at-top
    except ModuleNotFoundError as e:
      if e.name != 'train.compare':
        raise
      raise UsageError('`compare` is not available (no train/compare.py)'
                       ) from None
    return compare.main(list(argv[1:]))
  if argv and argv[0] == 'evaluate':
    from train import evaluate  # pylint: disable=g-import-not-at-top
    return evaluate.main(list(argv[1:]), registry)
  if argv and argv[0] in ('campaign', 'report'):
    from train import campaign  # pylint: disable=g-import-not-at-top
    return campaign.main(list(argv[1:]), argv[0])
  if argv and argv[0] in ('video', 'pictures'):
    from train import video_command  # pylint: disable=g-import-not-at-top
    from train.plots import pictures  # pylint: disable=g-import-not-at-top
    return {'video': video_command, 'pictures': pictures}[argv[0]].main(
        argv[1:], registry)
  cmd = _split(argv)
  if cmd.help and not cmd.positional:
    print(USAGE, end='')
    return 0
  if cmd.positional == ['list']:
    if cmd.launcher or cmd.overrides:
      raise UsageError('`list` takes no options')
    _list(registry if registry is not None else load_registry())
    return 0
  # Before anything starts a JAX backend.
  from train import distributed  # pylint: disable=g-import-not-at-top
  joined = distributed.initialize(cmd.launcher.get('coordinator'),
                                  _int_flag(cmd, 'num_processes', 1),
                                  _int_flag(cmd, 'process_id', 0))
  if joined and _int_flag(cmd, 'video_every', 0):
    raise UsageError('--video-every is not available with several processes')
  registry = registry if registry is not None else load_registry()
  stop_signals.check()  # the presets' imports take seconds

  resume_dir = cmd.launcher.get('resume')
  run_dir = cmd.launcher.get('run_dir')
  if cmd.help:
    name = cmd.positional[0]
    _preset_help(name, preset_class(registry, name))
    return 0
  record = None
  if resume_dir is not None:
    if run_dir is not None and (os.path.abspath(run_dir)
                                != os.path.abspath(resume_dir)):
      raise UsageError('--run-dir and --resume name different folders; '
                       '--resume DIR alone continues DIR')
    run_dir = resume_dir
    record = run_folder.read_config(pathlib.Path(run_dir))
    run_folder.check_path(pathlib.Path(run_dir), '--resume')
    name = record['preset']
    if cmd.positional and cmd.positional[0] != name:
      raise UsageError(f'cannot resume {run_dir}: it is a run of preset '
                       f'{name!r}, not {cmd.positional[0]!r}')
    entry = preset_class(registry, name)
    cls = registry_config_type(entry)
    saved = record.get('config', {})
    base = configs.from_json(registry_preset_config(entry), saved)
    if ('physics' in configs.flat_fields(cls) or 'physics' in
        configs.short_forms(cls)) and 'physics' not in saved and not any(
            isinstance(v, dict) for v in saved.values()):
      # Saved flat before the field existed: that run stepped MJX.
      base = configs.replace_keys(base, {'physics': 'mjx'})
  else:
    if not cmd.positional:
      raise UsageError('missing PRESET; see `python -m train list`')
    if run_dir is None:
      raise UsageError('--run-dir DIR is required (or --resume DIR)')
    name = cmd.positional[0]
    entry = preset_class(registry, name)
    cls = registry_config_type(entry)
    base = registry_preset_config(entry)

  overrides = dict(cmd.overrides)
  fields = configs.field_types(cls)
  has_seed_field = 'seed' in fields
  if record is None and 'iterations' in cmd.launcher:
    for field in _ITERATION_FIELDS:
      if fields.get(field) is int:
        overrides[field] = cmd.launcher['iterations']
  seed_text = None if has_seed_field else overrides.pop('seed', None)
  try:
    config = configs.apply_overrides(base, overrides, name)
  except (TypeError, ValueError) as e:  # from the config's __post_init__
    raise UsageError(f'invalid config for preset {name!r}: '
                     f'{_one_line(e)}') from None
  _validate(config, name)
  if has_seed_field:
    base_seed = int(config.seed)
  elif seed_text is not None:
    base_seed = configs.parse_value(seed_text, int, '--seed')
  else:
    base_seed = int(record.get('seed', 0)) if record else 0
  seeds = _int_flag(cmd, 'seeds', 1)
  iterations = _int_flag(cmd, 'iterations', 1)
  checkpoint_every = _int_flag(cmd, 'checkpoint_every', 0)
  plot_every = _int_flag(cmd, 'plot_every', 0)
  log_every = _int_flag(cmd, 'log_every', 1)
  keep = _int_flag(cmd, 'keep_checkpoints', 1)
  devices = _int_flag(cmd, 'devices', 1)
  seed_block = _int_flag(cmd, 'seed_block', 0)
  env_devices = _int_flag(cmd, 'env_devices', 1) or 1
  time_budget = (configs.parse_duration(cmd.launcher['time_budget'])
                 if 'time_budget' in cmd.launcher else None)
  if record is None:
    run_folder.check_new(pathlib.Path(run_dir))

  # The preset may still reject the config while building; nothing has been
  # compiled or written yet.
  try:
    exp = registry.build_experiment(config)
  except ValueError as e:
    raise UsageError(f'invalid config for preset {name!r}: '
                     f'{_one_line(e)}') from None
  if not isinstance(entry, type):  # a named instance: its name and record
    exp = dataclasses.replace(exp, name=name, thesis_ref=entry.thesis_ref,
                              description=entry.description)

  stop_signals.check()
  saved = record or {}
  if iterations is None:
    iterations = int(saved.get('iterations', exp.num_iterations))
  if seeds is None:
    seeds = int(saved.get('seeds', 1))
  if checkpoint_every is None:
    checkpoint_every = int(saved.get('checkpoint_every',
                                     max(1, iterations // 10)))
  if plot_every is None:
    plot_every = int(saved.get('plot_every', max(1, iterations // 10)))
  if log_every is None:
    log_every = max(1, iterations // 50)
  if keep is None:
    keep = int(saved.get('keep_checkpoints', 3))
  if seed_block is None and record is not None:
    # A resume keeps the block its seeds ran in, which fixes their last
    # bits; a run from before meshes vmapped all its seeds at once.
    seed_block = int(saved.get('mesh', {}).get('seed_block', 0))

  # Deferred: the runner pulls in JAX, which --help and list need not pay.
  from train import runner  # pylint: disable=g-import-not-at-top
  options = runner.RunOptions(
      iterations=iterations, seeds=seeds, base_seed=base_seed,
      checkpoint_every=checkpoint_every, plot_every=plot_every,
      log_every=log_every, keep_checkpoints=keep, time_budget_s=time_budget,
      video_every=_int_flag(cmd, 'video_every', 0) or 0, devices=devices,
      seed_block=seed_block, env_devices=env_devices)
  runner.run(exp, run_dir, options, resume=record is not None, preset=name,
             argv=['python', '-m', 'train', *argv])
  return 0


def main(argv: Sequence[str] | None = None, registry: Any = None) -> int:
  """The command line; also the `mjx-scales` console script.

  Args:
    argv: the arguments after the program name (default sys.argv[1:]).
    registry: where presets come from: anything with `PRESETS` and
      `build_experiment` (default: the module train.presets). Tests pass
      their own.

  Returns:
    The exit code: 0 done, 1 failed, 2 bad input (nothing written), 3
    non-finite values (the last finite checkpoint kept), 130 interrupted
    (checkpointed).
  """
  # First: a SIGTERM or Ctrl-C from here on is never lost
  # (train/stop_signals.py).
  installed = stop_signals.install()
  try:
    argv = sys.argv[1:] if argv is None else list(argv)
    xla_workarounds.avoid_cpu_deadlock()  # before JAX starts a backend
    gl_backend.choose()  # before MuJoCo is imported
    debug = os.environ.get('MJX_SCALES_DEBUG') == '1'
    if not debug:
      _quiet_failed_restore_leftovers()
    return _run(argv, registry)
  except (Exception, KeyboardInterrupt) as e:  # pylint: disable=broad-except
    code, message = _classify(e, debug)
    if debug and code != 130:
      traceback.print_exc()
  finally:
    if installed:
      stop_signals.restore()
  sys.stdout.flush()
  sys.stderr.write(f'error: {message}\n')
  sys.stderr.flush()
  return code


def _classify(e: BaseException, debug: bool) -> tuple[int, str]:
  """(exit code, one-line message) for an exception that ended `main`."""
  if isinstance(e, UsageError):
    return 2, _one_line(e)
  if isinstance(e, ExperimentError):
    return 1, _one_line(e)
  if isinstance(e, NonFiniteError):
    return 3, _one_line(e)
  if isinstance(e, KeyboardInterrupt):
    return 130, 'interrupted'
  message = f'{type(e).__name__}: {_one_line(e)}'
  if not debug:
    message += ' (set MJX_SCALES_DEBUG=1 for the traceback)'
  return 1, message


def _quiet_failed_restore_leftovers() -> None:
  """Silences the echoes of a failed restore, which we report ourselves.

  When Orbax fails to read a corrupt checkpoint, asyncio tasks it leaves
  behind hold the same error, and tensorstore callbacks still fire into the
  closed event loop: Python would print each with a traceback, some at exit.
  """
  logging.getLogger('asyncio').setLevel(logging.CRITICAL)
  previous = sys.unraisablehook
  if getattr(previous, 'mjx_scales_quiet', False):
    return

  def hook(unraisable):
    if (isinstance(unraisable.exc_value, RuntimeError)
        and str(unraisable.exc_value) == 'Event loop is closed'):
      return
    previous(unraisable)

  hook.mjx_scales_quiet = True
  sys.unraisablehook = hook
