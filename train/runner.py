"""The outer loop: one compiled program per run, Python only between iterations.

`run` compiles `init` and `step` once (ahead of time, so a state of the wrong
shape or dtype is an error instead of a silent recompile), then per outer
iteration calls the compiled step, fetches its scalar metrics, logs them,
and checkpoints and plots on schedule.

Seeds: seed s uses `jax.random.PRNGKey(s)`. A sweep `seeds=N` with base seed
b runs seeds b, b+1, ..., b+N-1 as ONE program over the stacked keys and
state, so seed b+k of a sweep starts from the same key as a single run with
seed b+k. The seeds are split over a mesh of devices (`devices`,
mjx_scales/sharding.py); each device runs its seeds in blocks of
`seed_block`, vmapped within a block. A seed's numbers depend on the block
(a batched program may reduce in another order), not on how many devices
share the seeds, except between one device and several, which XLA compiles
with different passes (docs/architecture.md, "Seeds over a device mesh").

Determinism: everything random lives in the train state (its RNG key), and
checkpoints hold the whole state, so a resumed run replays the iterations
after its checkpoint exactly as an uninterrupted run does (on the same
machine and versions): metrics.jsonl then differs only in WALL_CLOCK_FIELDS.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import pathlib
import statistics
import sys
import time
import traceback
from typing import Any, Sequence, TextIO

import jax
import jax.numpy as jnp
import numpy as np

from mjx_scales import sharding
from mjx_scales import sweep
from train import checkpoints as checkpoints_lib
from train import configs
from train import distributed
from train.plots import learning_curve
from train import metrics_log
from train import progress as progress_lib
from train import run_folder
from train import stop_signals
from train.errors import ExperimentError, NonFiniteError, UsageError
from train.experiment import Experiment

DEFAULT_JAX_CACHE = '~/.cache/mjx_scales/jax'
JAX_CACHE_ENV = 'MJX_SCALES_JAX_CACHE'


@dataclasses.dataclass(frozen=True)
class RunOptions:
  """How to run an Experiment; none of it changes what the experiment does.

  Attributes:
    iterations: the last outer iteration of the run (a resume continues up
      to it, so raising it extends a finished run).
    seeds: run this many seeds as one vmapped program.
    base_seed: the first seed; seed k of the sweep is base_seed + k.
    checkpoint_every: checkpoint every this many iterations; 0: only at the
      end. A run also checkpoints its initial state as step 0.
    plot_every: plot every this many iterations; 0: only at the end.
    log_every: without a TTY, print a progress line this often.
    keep_checkpoints: how many of the latest checkpoints to keep.
    time_budget_s: stop, checkpointed and resumable, before an iteration
      that would end more than this many seconds after the launch (judged by
      the mean iteration so far); None: no limit.
    video_every: write a rollout video into plots/ every this many
      iterations (train/video.py); 0: never.
    devices: split the seeds over this many devices (mjx_scales/
      sharding.py); None: every device that divides the seeds evenly, the
      most first.
    seed_block: vmap this many seeds of a device together, the blocks one
      after another; 0: every seed of the device at once (fastest); None:
      1 on the CPU (a seed's numbers are then the same on any mesh), 0
      elsewhere.
    env_devices: split each seed's env batch over this many devices (of
      `devices`; the seeds are split over devices / env_devices groups).
      Reductions over envs then sum in another order, so metrics agree with
      one env device to float tolerance, not bit for bit.
  """

  iterations: int
  seeds: int = 1
  base_seed: int = 0
  checkpoint_every: int = 10
  plot_every: int = 10
  log_every: int = 10
  keep_checkpoints: int = 3
  time_budget_s: float | None = None
  video_every: int = 0
  devices: int | None = None
  seed_block: int | None = None
  env_devices: int = 1


@dataclasses.dataclass(frozen=True)
class RunResult:
  """What a launch did.

  Attributes:
    run_dir: the run folder.
    start_iteration: the checkpointed iteration the launch began from.
    end_iteration: the last iteration it completed.
    status: 'completed', 'interrupted' (Ctrl-C; checkpointed), 'paused'
      (the time budget ran out; checkpointed), 'stopped'
      (`stop_after`: quit like a crash, without a final checkpoint) or
      'already complete' (a resume with nothing left to do).
    init_s: compile + run of init (a new run) or checkpoint restore (resume).
    compile_s: the first iteration's compile + run time.
    steady_iter_s: median seconds per later iteration (None if none ran).
  """

  run_dir: pathlib.Path
  start_iteration: int
  end_iteration: int
  status: str
  init_s: float
  compile_s: float | None
  steady_iter_s: float | None


def enable_compilation_cache(path: str | None = None) -> str | None:
  """Turns on JAX's persistent compilation cache; returns its folder.

  The folder is `path`, else $MJX_SCALES_JAX_CACHE, else
  ~/.cache/mjx_scales/jax; an empty $MJX_SCALES_JAX_CACHE (or 'off') turns
  the cache off. JAX opens the cache lazily, so this works at any time;
  only programs compiled before it are not cached.
  """
  if path is None:
    path = os.environ.get(JAX_CACHE_ENV, DEFAULT_JAX_CACHE)
  if not path or path.lower() == 'off':
    return None
  path = os.path.expanduser(path)
  jax.config.update('jax_compilation_cache_dir', path)
  # Cache even quick compiles: a launcher restarts often (resumes, sweeps)
  # and every program it builds is worth keeping.
  jax.config.update('jax_persistent_cache_min_compile_time_secs', 0.1)
  jax.config.update('jax_persistent_cache_min_entry_size_bytes', -1)
  return path


def seed_list(options: RunOptions) -> list[int]:
  return [options.base_seed + k for k in range(options.seeds)]


def seed_keys(options: RunOptions) -> jax.Array:
  """PRNGKey(s) for one seed, or the [N, 2] stack of them for a sweep."""
  keys = [jax.random.PRNGKey(s) for s in seed_list(options)]
  return keys[0] if options.seeds == 1 else jnp.stack(keys)


def _strong(tree: Any) -> Any:
  """Drops weak types, which a checkpoint restore would drop anyway.

  A weakly typed leaf promotes differently from a restored (strong) one, so
  without this a resumed run could compute in another dtype.
  """
  def strong(x):
    x = jnp.asarray(x)
    if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key):
      return x
    return jax.lax.convert_element_type(x, x.dtype)
  return jax.tree.map(strong, tree)


# The step's metrics carry, under this key, whether its losses and the
# train state it returns are all finite; the launcher reads and drops them.
FINITE = '_finite'
_FINITE_KEYS = (f'{FINITE}/loss', f'{FINITE}/state')


def _all_finite(leaves: Sequence[Any]) -> jax.Array:
  """One bool: every float element of `leaves` is finite."""
  flags = [jnp.all(jnp.isfinite(x)) for x in leaves
           if jnp.issubdtype(x.dtype, jnp.inexact)]
  return jnp.all(jnp.stack(flags)) if flags else jnp.array(True)


def _is_loss(name: str) -> bool:
  return 'loss' in name


def programs(exp: Experiment, num_seeds: int,
             mesh: jax.sharding.Mesh | None = None,
             seed_block: int | None = None):
  """(init, step) as the launcher jits them: strong types, seeds vmapped,
  and the step's finiteness flags in its metrics (under FINITE).

  With a mesh, a sweep's seeds are split over its devices and run in blocks
  of `seed_block` (`sharding.seed_program`)."""
  def init(key):
    return _strong(exp.init(key))

  def step(state):
    state, metrics = exp.step(state)
    state = _strong(state)
    metrics = dict(metrics)
    losses = [v for p, v in jax.tree_util.tree_leaves_with_path(metrics)
              if _is_loss(_metric_name(p))]
    metrics[FINITE] = {'loss': _all_finite(losses),
                       'state': _all_finite(jax.tree.leaves(state))}
    return state, metrics

  if num_seeds > 1 and mesh is not None:
    return (sharding.seed_program(init, mesh, num_seeds, seed_block),
            sharding.seed_program(step, mesh, num_seeds, seed_block))
  if mesh is not None and sharding.env_devices(mesh) > 1:
    return (sharding.env_program(init, mesh),
            sharding.env_program(step, mesh))
  if num_seeds > 1:
    # The named axis lets rare branches (evaluation) stay branches.
    return sweep.vmap(init), sweep.vmap(step)
  return init, step


def resolve_mesh(options: RunOptions,
                 env_batch: int = 0) -> tuple[jax.sharding.Mesh, int]:
  """The mesh and seed block a run uses (see RunOptions).

  Args:
    options: devices, env_devices, seeds, seed_block.
    env_batch: the trainer's envs per rollout (`Trainer.env_batch`; 0: it
      does not split them), which the env devices must divide.

  Raises:
    UsageError: --devices, --env-devices or --seed-block cannot split the
      seeds or the envs.
  """
  have = sharding.available()
  env = options.env_devices
  devices = options.devices
  if devices is None:
    # The most seed groups of `env` devices that divide the seeds.
    groups = [g for g in range(1, have // env + 1) if options.seeds % g == 0]
    devices = env * max(groups, default=1)
  try:
    sharding.check_devices(devices, options.seeds, num_env_devices=env)
    sharding.check_env_devices(env, env_batch)
  except ValueError as e:
    raise UsageError(str(e)) from None
  mesh = sharding.make_mesh(devices, env)
  groups = devices // env
  local = options.seeds // groups
  block = options.seed_block
  if block is None:
    block = 1 if sharding.describe(mesh)['platform'] == 'cpu' else 0
  block = block or local
  if local % block:
    raise UsageError(f'--seed-block {block} does not divide the {local} '
                     f'seed{"s" if local > 1 else ""} of each of the '
                     f'{groups} {"devices" if env == 1 else "seed groups"}')
  return mesh, block


def mesh_record(mesh: jax.sharding.Mesh, block: int,
                options: RunOptions) -> dict[str, Any]:
  """The resolved mesh as config.json records it."""
  return {**sharding.describe(mesh), 'seed_block': block,
          'seeds_per_device': options.seeds // mesh.shape[sharding.SEEDS],
          'env_devices': sharding.env_devices(mesh)}


def _metric_name(path: tuple[Any, ...]) -> str:
  """'curriculum/frac_low' for metrics['curriculum']['frac_low']."""
  return checkpoints_lib.keypath_str(path)


def _check_contract(exp: Experiment, abstract_state: Any, step_out: Any,
                    num_seeds: int) -> tuple[list[str], list[str]]:
  """Checks what tracing revealed; returns (scalar keys, array keys)."""
  out_state, metrics = step_out
  same = (jax.tree.structure(out_state) == jax.tree.structure(abstract_state)
          and all(a.shape == b.shape and a.dtype == b.dtype for a, b in zip(
              jax.tree.leaves(out_state), jax.tree.leaves(abstract_state))))
  if not same:
    raise ExperimentError(f'experiment {exp.name!r}: step returns a train '
                          'state whose tree, shapes or dtypes differ from '
                          'what init returns')
  scalar_shape = () if num_seeds == 1 else (num_seeds,)
  scalars, arrays = [], []
  for path, leaf in jax.tree_util.tree_leaves_with_path(metrics):
    name = _metric_name(path)
    if name in _FINITE_KEYS:
      continue
    (scalars if leaf.shape == scalar_shape else arrays).append(name)
  if exp.task_metric not in scalars:
    raise ExperimentError(
        f'experiment {exp.name!r}: its task metric {exp.task_metric!r} is not '
        f'among its scalar metrics ({", ".join(scalars) or "none"})')
  return scalars, arrays


def _flat_metrics(metrics: Any) -> dict[str, Any]:
  return {_metric_name(p): v
          for p, v in jax.tree_util.tree_leaves_with_path(metrics)}


def _py(x: Any) -> Any:
  x = np.asarray(x)
  if x.dtype == np.bool_:
    return bool(x)
  if np.issubdtype(x.dtype, np.integer):
    return int(x)
  return float(x)


def _records(scalars: dict[str, Any], seeds: Sequence[int], iteration: int,
             env_steps_per_iteration: int, wall_s: float,
             iter_s: float) -> list[dict[str, Any]]:
  out = []
  for i, seed in enumerate(seeds):
    record = {'iteration': iteration, 'seed': seed,
              'env_steps': iteration * env_steps_per_iteration}
    for key, value in scalars.items():
      name = f'exp/{key}' if key in metrics_log.RESERVED else key
      record[name] = _py(value if len(seeds) == 1 else value[i])
    record.update(wall_s=round(wall_s, 6), iter_s=round(iter_s, 6),
                  env_steps_per_s=env_steps_per_iteration / max(iter_s, 1e-9))
    out.append(record)
  return out


def _config_record(exp: Experiment, preset: str, options: RunOptions,
                   launch: dict[str, Any]) -> dict[str, Any]:
  cls = type(exp.config)
  return {
      'preset': preset,
      'experiment': exp.name,
      'thesis_ref': (exp.thesis_ref if exp.thesis_ref is not None
                     else getattr(cls, 'thesis_ref', None)),
      'description': (exp.description if exp.description is not None
                      else getattr(cls, 'description', None)),
      'config_class': f'{cls.__module__}.{cls.__qualname__}',
      'config': configs.to_json(exp.config),
      'seed': options.base_seed,
      'seeds': options.seeds,
      'seed_list': seed_list(options),
      'seed_keys': ('seed s uses jax.random.PRNGKey(s); seeds of a sweep run '
                    'as one program, split over the devices of `mesh`'),
      'iterations': options.iterations,
      'checkpoint_every': options.checkpoint_every,
      'plot_every': options.plot_every,
      'keep_checkpoints': options.keep_checkpoints,
      'env_steps_per_iteration': exp.env_steps_per_iteration,
      'task_metric': exp.task_metric,
      'device': launch['device'],
      'git': launch['git'],
      'versions': launch['versions'],
      'launches': [launch],
  }


def _stamp(exp: Experiment, options: RunOptions) -> dict[str, Any]:
  """What each checkpoint records of its experiment: what the state holds
  and what its metrics mean."""
  return {'preset_config': configs.to_json(exp.config),
          'seed': options.base_seed, 'seeds': options.seeds,
          'env_steps_per_iteration': exp.env_steps_per_iteration}


def _check_stamp(ckpts: checkpoints_lib.Checkpoints, step: int,
                 stamp: dict[str, Any], config_class: type) -> None:
  """Refuses a resume whose config.json no longer says what the checkpoint
  was written with (a hand edit). A checkpoint of a flat preset config is
  read onto its config tree (`config_class`) first.

  Raises:
    UsageError: a field differs.
  """
  saved = ckpts.stamp(step)
  if not saved:
    return  # the restore's checksum check refuses it with its own message
  changed = [(f'config field {key}', old, new) for key, old, new in
             configs.diff(configs.as_tree_data(
                 config_class, saved.get('preset_config', {})),
                          stamp['preset_config'])
             if old is not configs.UNSET]
  changed += [(key, saved.get(key), stamp[key])
              for key in ('seed', 'seeds', 'env_steps_per_iteration')
              if saved.get(key) != stamp[key]]
  if changed:
    key, old, new = changed[0]
    raise UsageError(f'cannot resume: {key} is {new!r} in {run_folder.CONFIG} '
                     f'but checkpoint {step} was written with {old!r} (of '
                     f'{len(changed)} changed); a change to what the state '
                     'holds or what its metrics mean is refused: restore '
                     f'{run_folder.CONFIG} or start a new run')


def check_resume(record: dict[str, Any], exp: Experiment, preset: str,
                 options: RunOptions) -> list[str]:
  """The resume-vs-override policy; returns warnings to show.

  A resume must run the experiment that was started: the same preset,
  config, seeds. Changing how it is run is fine: `iterations` (to extend or
  shorten a run, down to its checkpoint), `checkpoint_every`, `plot_every`,
  `log_every`, `keep_checkpoints`, `devices`, `env_devices` and
  `seed_block` (the CLI keeps the saved block unless told). A config field
  the saved config lacks (added to the preset since) is accepted at its
  default, with a warning.

  Raises:
    UsageError: anything else differs.
  """
  if record.get('preset') != preset:
    raise UsageError('cannot resume: the run is preset '
                     f"{record.get('preset')!r}, not {preset!r}")
  warnings, changed, lacking = [], [], []
  saved = record.get('config', {})
  flat = configs.is_flat_record(type(exp.config), saved)
  for key, old, new in configs.diff(
      configs.as_tree_data(type(exp.config), saved), exp.config):
    if old is configs.UNSET and flat:
      lacking.append(key)
    elif old is configs.UNSET:
      warnings.append(f'the saved config lacks {key}; resuming with the '
                      f"preset's value {new!r}")
    else:
      changed.append(f'{key} {old!r} -> {new!r}')
  if lacking:
    warnings.append('the saved config predates the config tree; the '
                    f"settings it lacks take the preset's values: "
                    f'{", ".join(lacking)}')
  for key, new in (('seeds', options.seeds), ('seed', options.base_seed)):
    if record.get(key) != new:
      changed.append(f'{key} {record.get(key)!r} -> {new!r}')
  if changed:
    raise UsageError('cannot resume with a different experiment ('
                     + '; '.join(changed) + '); only --iterations, '
                     '--checkpoint-every, --plot-every, --log-every, '
                     '--keep-checkpoints, --devices, --env-devices and '
                     '--seed-block may change on --resume')
  return warnings


def _plot(exp: Experiment, preset: str, run_dir: pathlib.Path,
          history: list[dict[str, Any]], metrics: Any, array_keys: list[str],
          seeds: Sequence[int], warned: set[str]) -> None:
  """Draws the learning curve and the experiment's own plots.

  The learning curve shows every seed. `exp.plot` draws one run, so a sweep
  calls it once per seed, into plots/seed_K. A failing plot is reported
  (once per message), never fatal to the run.
  """
  def warn(text: str) -> None:
    if text not in warned:
      warned.add(text)
      _warn(text + ' (reported once)')
      if os.environ.get('MJX_SCALES_DEBUG') == '1':
        traceback.print_exc()

  arrays = {}
  if metrics is not None and exp.plot is not None:
    flat = _flat_metrics(metrics)
    # Every process gathers (a collective); process 0 draws.
    arrays = sharding.to_host({k: flat[k] for k in array_keys})
  if not distributed.is_primary():
    return
  try:
    learning_curve.plot(run_dir / run_folder.PLOTS, history, exp.task_metric,
                        preset)
  except Exception as e:  # pylint: disable=broad-except
    warn(f'the learning curve failed: {e!r}')
  if exp.plot is None:
    return
  plots_dir = run_dir / run_folder.PLOTS
  runs = [(plots_dir, list(history), arrays)]
  if len(seeds) > 1:
    runs = [(plots_dir / f'seed_{seed}',
             [r for r in history if r['seed'] == seed],
             {k: v[i] for k, v in arrays.items()})
            for i, seed in enumerate(seeds)]
  for out, seed_history, seed_arrays in runs:
    try:
      out.mkdir(parents=True, exist_ok=True)
      exp.plot(out, seed_history, seed_arrays)
    except Exception as e:  # pylint: disable=broad-except
      warn(f'the plot of preset {preset!r} failed: {e!r}')


def _video(exp: Experiment, run_dir: pathlib.Path, iteration: int,
           state: Any, num_seeds: int, warned: set[str]) -> None:
  """A rollout video into plots/ (`--video-every`), on the host between
  iterations; a failure is reported once, never fatal to the run."""
  try:
    from train import video  # pylint: disable=import-outside-toplevel
    video.training_video(exp, run_dir / run_folder.PLOTS, iteration, state,
                         num_seeds)
  except Exception as e:  # pylint: disable=broad-except
    text = f'the video failed: {e!r}'
    if text not in warned:
      warned.add(text)
      _warn(text + ' (reported once)')


def _warn(text: str) -> None:
  sys.stderr.write(f'warning: {text}\n')
  sys.stderr.flush()


def run(exp: Experiment, run_dir: str | os.PathLike, options: RunOptions, *,
        resume: bool = False, preset: str | None = None,
        argv: list[str] | None = None, out: TextIO | None = None,
        stop_after: int | None = None) -> RunResult:
  """Runs (or resumes) `exp` into the run folder `run_dir`.

  Nothing is written until the programs are traced and compiled and, for a
  resume, the checkpoint restored and metrics.jsonl checked, so any error up
  to then leaves `run_dir` exactly as it was.

  Args:
    exp: the experiment.
    run_dir: a missing or empty folder for a new run; the run's folder when
      `resume` is true.
    options: iterations, seeds and schedules.
    resume: continue from the latest complete checkpoint in `run_dir`,
      dropping metrics.jsonl lines after it.
    preset: the preset's name in PRESETS, recorded so `--resume` can find it
      again (default `exp.name`).
    argv: the command line, for config.json (default sys.argv).
    out: where the progress line goes (default stdout).
    stop_after: for tests: quit after this iteration as a crash would, with
      no final checkpoint or plot (in-flight checkpoint saves still finish).

  Returns:
    What the launch did.

  Raises:
    UsageError: the folder cannot be used (not empty; no, corrupt or
      mismatching checkpoints; resume policy, see `check_resume`).
    ExperimentError: the experiment breaks its contract.
    NonFiniteError: a step produced NaN or Inf in a loss or in the train
      state; the last finite iteration is checkpointed, the bad one never.
    KeyboardInterrupt: SIGTERM or SIGINT (train/stop_signals.py) or Ctrl-C;
      once the folder is written, the last iteration is checkpointed first.
  """
  t_launch = time.perf_counter()
  run_dir = pathlib.Path(run_dir)
  # Of several processes only process 0 writes the folder (checkpoints
  # aside: every process saves its own shards).
  primary = distributed.is_primary()
  preset = preset or exp.name
  with contextlib.ExitStack() as stack:
    record = None
    if resume:
      record = run_folder.read_config(run_dir)
      # Held from the first read to the last write: no other launcher can
      # change the folder between the checks and the writes they justify.
      if primary:
        stack.enter_context(run_folder.locked(run_dir))
      for warning in check_resume(record, exp, preset, options):
        _warn(warning)
    elif primary:
      run_folder.check_new(run_dir)
    stop_signals.check()
    stamp = _stamp(exp, options)
    if resume:
      # Before anything is compiled: the checkpoint must be of this very
      # experiment (config.json may have been edited by hand).
      ckpts = checkpoints_lib.Checkpoints.open_existing(
          run_dir / run_folder.CHECKPOINTS, options.keep_checkpoints)
      stack.callback(ckpts.close)
      start = ckpts.latest_step()
      if start > options.iterations:
        raise UsageError(f'cannot resume: the checkpoint is at iteration '
                         f'{start}, past --iterations {options.iterations}')
      _check_stamp(ckpts, start, stamp, type(exp.config))
    mesh, block = resolve_mesh(options, exp.env_batch)
    enable_compilation_cache()
    seeds = seed_list(options)
    keys = seed_keys(options)
    init_fn, step_fn = programs(exp, options.seeds, mesh, block)
    keys = sharding.place(keys, sharding.sweep_shardings(keys, mesh,
                                                         options.seeds))
    init_traced = jax.jit(init_fn).trace(keys)
    state_shardings = sharding.sweep_shardings(init_traced.out_info, mesh,
                                               options.seeds)
    abstract_state = sharding.with_shardings(init_traced.out_info,
                                             state_shardings)
    step_traced = jax.jit(step_fn, in_shardings=(state_shardings,)).trace(
        abstract_state)
    scalar_keys, array_keys = _check_contract(
        exp, abstract_state, step_traced.out_info, options.seeds)
    stop_signals.check()

    history: list[dict[str, Any]] = []
    truncate_at = None
    wall_offset = 0.0
    if resume:
      t = time.perf_counter()
      state = ckpts.restore(start, abstract_state)
      history, truncate_at = metrics_log.read_until(
          run_dir / run_folder.METRICS, start, len(seeds))
      if history:
        wall_offset = float(history[-1].get('wall_s', 0.0))
      jax.block_until_ready(state)
      init_s = time.perf_counter() - t
      if start == options.iterations:
        progress_lib.Progress(preset, options.iterations, 1, out).message(
            f'[{preset}] {run_dir} is already complete at iteration {start}; '
            'pass --iterations to extend it')
        return RunResult(run_dir, start, start, 'already complete', init_s,
                         None, None)
    else:
      start = 0
      t = time.perf_counter()
      stop_signals.check()
      state = init_traced.lower().compile()(keys)
      state = sharding.place(state, state_shardings)
      jax.block_until_ready(state)
      init_s = time.perf_counter() - t
    stop_signals.check()
    t = time.perf_counter()
    step = step_traced.lower().compile()
    step_compile_s = time.perf_counter() - t
    # The last moment a stop request ends the launch with nothing written;
    # from here on it stops the loop at an iteration boundary
    # (train/stop_signals.py).
    stop_signals.check()

    if not resume and primary:
      run_dir.mkdir(parents=True, exist_ok=True)
      stack.enter_context(run_folder.locked(run_dir))
      # Again, now that it is ours: compiling may have taken minutes.
      run_folder.check_new(run_dir)
      # Marks the folder as a launch's until checkpoint 0 is on disk: a
      # kill before then leaves a folder a new run may take.
      run_folder.begin_new(run_dir)
    # From here on the folder is written.
    launch = run_folder.launch_record(argv)
    launch['start_iteration'] = start
    launch['mesh'] = mesh_record(mesh, block, options)
    if resume:
      record['launches'] = record.get('launches', []) + [launch]
      record.update(iterations=options.iterations,
                    checkpoint_every=options.checkpoint_every,
                    plot_every=options.plot_every,
                    keep_checkpoints=options.keep_checkpoints)
    else:
      record = _config_record(exp, preset, options, launch)
    # The latest launch's; each launch keeps its own in `launches`.
    record['mesh'] = launch['mesh']
    if primary:
      run_folder.write_json_atomic(run_dir / run_folder.CONFIG, record)
    if resume:
      if primary:
        ckpts.remove_partial()
      ckpts.set_stamp(stamp)
    else:
      ckpts = checkpoints_lib.Checkpoints(
          run_dir / run_folder.CHECKPOINTS, options.keep_checkpoints)
      stack.callback(ckpts.close)
      ckpts.set_stamp(stamp)
      ckpts.save(0, state)
      ckpts.wait()
      if primary:
        run_folder.end_new(run_dir)
    begin = _Begin(state=state, iteration=start, history=history,
                   truncate_at=truncate_at, wall_offset=wall_offset,
                   t_launch=t_launch, init_s=init_s, step=step,
                   step_compile_s=step_compile_s, scalar_keys=scalar_keys,
                   array_keys=array_keys, resumed=resume)
    return _loop(exp, preset, run_dir, options, ckpts, begin, out, stop_after)


class _NoWrites:
  """Where a process other than 0 sends its metrics: nowhere."""

  def __getattr__(self, name):
    return lambda *args, **kwargs: None


def _non_finite_what(scalars: dict[str, Any], finite: dict[str, np.ndarray],
                     state: Any, index: int, num_seeds: int) -> str:
  """Names what went non-finite for the seed at `index`: the loss metrics,
  else the train state's first such leaf."""
  if not finite[f'{FINITE}/loss'][index]:
    names = [k for k, v in scalars.items() if _is_loss(k) and not np.isfinite(
        np.asarray(v).reshape(-1)[index if num_seeds > 1 else 0])]
    return 'loss ' + ', '.join(names) if names else 'loss'
  leaves = checkpoints_lib.host_leaves(state)
  bad = checkpoints_lib.non_finite(
      {k: (v[index] if num_seeds > 1 else v) for k, v in leaves.items()})
  return f'parameters ({bad[0]})' if bad else 'parameters'


@dataclasses.dataclass
class _Begin:
  """Where a launch's loop starts: what `run` prepared for `_loop`."""

  state: Any  # the train state after `iteration`
  iteration: int
  history: list[dict[str, Any]]  # metrics.jsonl records up to `iteration`
  truncate_at: int | None  # metrics.jsonl byte size to cut back to
  wall_offset: float  # wall_s of the previous launches
  t_launch: float  # perf_counter() when this launch began
  init_s: float
  step: Any  # the compiled step
  step_compile_s: float
  scalar_keys: list[str]
  array_keys: list[str]
  resumed: bool


def _loop(exp: Experiment, preset: str, run_dir: pathlib.Path,
          options: RunOptions, ckpts: checkpoints_lib.Checkpoints,
          begin: _Begin, out: TextIO | None,
          stop_after: int | None) -> RunResult:
  """Iterations begin.iteration+1 .. options.iterations; see `run`."""
  start, history = begin.iteration, begin.history
  step, scalar_keys, array_keys = (begin.step, begin.scalar_keys,
                                   begin.array_keys)
  init_s = begin.init_s
  seeds = seed_list(options)
  total = options.iterations
  per_iteration = exp.env_steps_per_iteration
  primary = distributed.is_primary()
  if primary:
    log = metrics_log.MetricsLog(run_dir / run_folder.METRICS,
                                 begin.truncate_at)
    tb = metrics_log.TensorBoard(run_dir / run_folder.TB, seeds,
                                 purge_step=start + 1 if begin.resumed
                                 else None, task_metric=exp.task_metric)
  else:
    log = tb = _NoWrites()
  progress = progress_lib.Progress(preset, total, options.log_every,
                                    out if primary else io.StringIO(),
                                    seeds=len(seeds))
  # (iteration, state, metrics) of the last fully recorded iteration, kept as
  # one tuple so that a Ctrl-C can never pair a state with another
  # iteration's number.
  done = (start, begin.state, None)
  last_saved = start
  compile_s, steady = None, []
  warned: set[str] = set()
  status = 'completed'

  def due(every: int, it: int) -> bool:
    return every > 0 and it % every == 0

  non_finite = None  # (iteration, what, seeds) of a NaN or Inf

  try:
    for it in range(start + 1, total + 1):
      # A stop request (train/stop_signals.py) ends the loop here, with
      # `done` checkpointed below.
      stop_signals.check()
      t = time.perf_counter()
      new_state, new_metrics = step(done[1])
      flat = _flat_metrics(new_metrics)
      scalars = sharding.to_host({k: flat[k] for k in
                                  scalar_keys + list(_FINITE_KEYS)})
      iter_s = time.perf_counter() - t
      finite = {k: np.asarray(scalars.pop(k)).reshape(-1)
                for k in _FINITE_KEYS}
      failed = [i for i in range(len(seeds))
                if not all(bool(f[i]) for f in finite.values())]
      if failed:
        non_finite = (it, _non_finite_what(scalars, finite, new_state,
                                           failed[0], len(seeds)),
                      [seeds[i] for i in failed])
        status = 'non-finite'
        break
      if compile_s is None:
        compile_s = begin.step_compile_s + iter_s
        progress.message(
            f'[{preset}] compiled: init {init_s:.2f}s, first iteration '
            f'{compile_s:.2f}s (compile + run)'
            + (f', {len(seeds)} seeds in one program' if len(seeds) > 1
               else ''))
      else:
        steady.append(iter_s)
      wall_s = begin.wall_offset + time.perf_counter() - begin.t_launch
      records = _records(scalars, seeds, it, per_iteration, wall_s, iter_s)
      log.write(records)
      tb.write(records)
      history.extend(records)
      # Only now is iteration `it` fully recorded: a Ctrl-C from here on
      # checkpoints it, before here the previous one.
      done = (it, new_state, new_metrics)
      mean_iter = statistics.fmean(steady[-20:]) if steady else iter_s
      metric_values = [r[exp.task_metric] for r in records]
      metric_label = exp.task_metric
      if not metrics_log.measured(records[0]):
        metric_label += f' (it {records[0][metrics_log.EVAL_ITERATION]})'
      progress.update(it, start + 1, it * per_iteration,
                      len(seeds) * per_iteration / max(iter_s, 1e-9),
                      metric_label, statistics.fmean(metric_values),
                      (total - it) * mean_iter)
      if stop_after is not None and it >= stop_after:
        status = 'stopped'
        break
      if (options.time_budget_s is not None and it < total
          and time.perf_counter() - begin.t_launch + mean_iter
          > options.time_budget_s):
        status = 'paused'
        break
      if due(options.checkpoint_every, it) and it != total:
        log.sync()
        # Set first: a save cut short by Ctrl-C is never retried for the same
        # step (resume then uses the one before, still consistent).
        last_saved = it
        ckpts.save(it, new_state)
        tb.flush()
      if due(options.plot_every, it) and it != total:
        _plot(exp, preset, run_dir, history, new_metrics, array_keys, seeds,
              warned)
      if due(options.video_every, it):
        _video(exp, run_dir, it, new_state, len(seeds), warned)
  except KeyboardInterrupt:
    status = 'interrupted'
    progress.message(f'[{preset}] interrupted after iteration {done[0]}; '
                     'checkpointing it')
  except BaseException:
    status = 'failed'
    raise
  finally:
    try:
      if status != 'stopped':
        # A stop request from here on changes nothing: the run ends anyway.
        # `done` is always a fully recorded iteration (see above), so it is
        # safe to checkpoint even after a failure.
        if done[0] > last_saved:
          log.sync()
          last_saved = done[0]
          ckpts.save(done[0], done[1])
        ckpts.wait()
      if status in ('completed', 'interrupted', 'paused'):
        _plot(exp, preset, run_dir, history, done[2], array_keys, seeds,
              warned)
    finally:
      log.close()
      tb.close()
      progress.close()
  steady_iter_s = statistics.median(steady) if steady else None
  if status != 'stopped' and primary:
    run_folder.append_jsonl(run_dir / run_folder.TIMING, {
        'start_iteration': start, 'end_iteration': done[0], 'status': status,
        'seeds': len(seeds), 'init_s': round(init_s, 4),
        'compile_s': None if compile_s is None else round(compile_s, 4),
        'steady_iter_s': steady_iter_s,
        'steady_env_steps_per_s': (len(seeds) * per_iteration / steady_iter_s
                                   if steady_iter_s else None),
    })
    rate = ''
    if steady_iter_s:
      steady_rate = len(seeds) * per_iteration / steady_iter_s
      rate = f', steady {progress_lib.si(steady_rate)} steps/s'
    said = ('stopped by NaN or Inf in the next iteration'
            if status == 'non-finite' else status)
    progress.message(f'[{preset}] {said} at iteration {done[0]}/{total}'
                     f'{rate}; run folder {run_dir}')
  if status == 'interrupted':
    raise KeyboardInterrupt
  if non_finite is not None:
    it, what, bad_seeds = non_finite
    which = (f'seed {bad_seeds[0]}' if len(bad_seeds) == 1 else
             f'seeds {", ".join(map(str, bad_seeds))} of {len(seeds)}')
    raise NonFiniteError(f'non-finite {what} at iteration {it}, {which}; '
                         f'the last finite checkpoint is {last_saved}')
  return RunResult(run_dir, start, done[0], status, init_s, compile_s,
                   steady_iter_s)
