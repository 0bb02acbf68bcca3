"""The results store: runs that accumulate across machines.

  STORE/plan.json                        which runs make up each thesis result
  STORE/<experiment>/<preset>/           run folders, as --run-dir writes them
  STORE/README.md                        the table `report` writes

`python -m train campaign STORE --budget 2h` starts each planned run that has
no folder yet and resumes each unfinished one, least advanced first, each
with a share of what is left of the budget (`--time-budget`, so every run
stops checkpointed). Run it again, on this machine or another with the store
checked out, and the runs go on where they stopped.

`python -m train report STORE` writes STORE/README.md: per thesis result, the
thesis's number beside ours (mean +- std over seeds at the last iteration
reached), the iteration reached out of the thesis's, seeds, devices, env
steps, wall time and the preset's departures from the thesis.

A stored run keeps one checkpoint (`--keep-checkpoints 1`), and the store's
.gitignore leaves TensorBoard events out of git (metrics.jsonl holds the
same numbers). Each launch draws its pictures when it stops; after it the
campaign deletes those of iterations off the run's `plot_every` grid but
the latest (`prune_plots`), so a run resumed many times keeps the pictures
of one run. A committed run folder is then its config, metrics, plots and
one state: tens of kB to a few MB for on-policy methods (the 3-seed Ant
U-maze Goal GAN at 300 iterations: 4.3 MB). An off-policy run
(HER, goalGAIL, SAC) checkpoints its replay buffer with the rest of the
state, as exact resume needs: a few hundred kB per iteration until the
buffer is full, 10-100 MB at the thesis's 1e6 transitions, more than a git
store should hold, so those runs belong in a store kept outside git (or
with fewer `--replay_episodes`, named in the run's departures).

Plan entries (plan.json, a list under "runs"):
  experiment   the thesis result, e.g. "fig_3_2b_ant_u_maze" (a folder name)
  figure       what the thesis calls it, e.g. "Fig. 3.2b"
  preset       a preset name (`python -m train list`)
  seeds        seeds, run as one vmapped program
  iterations   outer iterations to reach (the thesis's)
  args         further launcher arguments, e.g. ["--physics", "c"]
  thesis       the thesis's number for the task metric (a float or a text)
  departures   how the preset departs from the thesis ("" if it does not)
  after        runs ("experiment/preset") that must be complete first, e.g.
               the skill pretraining a manager loads (optional)
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pathlib
import shutil
import statistics
import subprocess
import sys
import time
from typing import Any, Sequence

from train import configs
from train.errors import UsageError

PLAN = 'plan.json'
REPORT = 'README.md'
# A launch needs at least this long to compile and run an iteration.
MIN_SHARE_S = 120.0

USAGE = """\
usage: python -m train campaign STORE --budget T [--only TEXT] [--dry-run]
       python -m train report STORE

campaign: start or resume every unfinished run of STORE/plan.json, least
advanced first, until the budget T (seconds, or 90s, 20m, 2h) is spent.
report: write STORE/README.md from the store.
"""


@dataclasses.dataclass(frozen=True)
class PlannedRun:
  experiment: str
  figure: str
  preset: str
  seeds: int
  iterations: int
  args: tuple[str, ...] = ()
  thesis: Any = None
  departures: str = ''
  after: tuple[str, ...] = ()

  def folder(self, store: pathlib.Path) -> pathlib.Path:
    return store / self.experiment / self.preset


def read_plan(store: pathlib.Path) -> list[PlannedRun]:
  """STORE/plan.json's runs; one-line errors for a bad file."""
  path = store / PLAN
  try:
    data = json.loads(path.read_text())
  except FileNotFoundError:
    raise UsageError(f'{store} is not a results store: no {PLAN}') from None
  except (OSError, ValueError) as e:
    raise UsageError(f'cannot read {path}: {e}') from None
  runs = data.get('runs') if isinstance(data, dict) else None
  if not isinstance(runs, list):
    raise UsageError(f'{path} must hold {{"runs": [...]}}')
  fields = {f.name for f in dataclasses.fields(PlannedRun)}
  out = []
  for i, entry in enumerate(runs):
    if not isinstance(entry, dict) or set(entry) - fields:
      raise UsageError(f'{path}: run {i} must be an object with fields '
                       f'{sorted(fields)}')
    try:
      run = PlannedRun(**dict(entry, args=tuple(entry.get('args', ())),
                              after=tuple(entry.get('after', ()))))
    except TypeError as e:
      raise UsageError(f'{path}: run {i}: {e}') from None
    if not (isinstance(run.seeds, int) and run.seeds >= 1
            and isinstance(run.iterations, int) and run.iterations >= 1):
      raise UsageError(f'{path}: run {i}: seeds and iterations must be '
                       'positive integers')
    out.append(run)
  names = [f'{r.experiment}/{r.preset}' for r in out]
  if len(set(names)) != len(names):
    raise UsageError(f'{path}: two runs share an experiment and preset')
  for run in out:
    for name in run.after:
      if name not in names:
        raise UsageError(f'{path}: {run.experiment}/{run.preset} runs after '
                         f'{name!r}, which the plan lacks')
  return out


def _read_jsonl(path: pathlib.Path) -> list[dict[str, Any]]:
  if not path.exists():
    return []
  records = []
  for line in path.read_text().splitlines():
    try:
      records.append(json.loads(line))
    except ValueError:
      break  # a torn last line: the resume truncates it
  return records


def _read_json(path: pathlib.Path) -> Any:
  """The file's JSON; None if it is missing or torn."""
  try:
    return json.loads(path.read_text())
  except (OSError, ValueError):
    return None


def checkpointed_iteration(folder: pathlib.Path) -> int | None:
  """The latest complete checkpoint's iteration, None if there is none.

  Reads the folder names Orbax writes (one integer-named folder per step;
  unfinished saves carry a tmp suffix), so no JAX is needed.
  """
  steps = [int(p.name) for p in (folder / 'checkpoints').glob('*')
           if p.is_dir() and p.name.isdigit()]
  return max(steps) if steps else None


@dataclasses.dataclass
class RunStatus:
  run: PlannedRun
  folder: pathlib.Path
  iteration: int  # the checkpointed iteration (0: not started)
  records: list[dict[str, Any]]
  config: dict[str, Any] | None

  @property
  def done(self) -> bool:
    return self.iteration >= self.run.iterations

  @property
  def fraction(self) -> float:
    return self.iteration / self.run.iterations


def status(store: pathlib.Path, run: PlannedRun) -> RunStatus:
  folder = run.folder(store)
  config = _read_json(folder / 'config.json')
  iteration = checkpointed_iteration(folder) or 0
  records = [r for r in _read_jsonl(folder / 'metrics.jsonl')
             if r.get('iteration', 0) <= iteration]
  return RunStatus(run, folder, iteration, records, config)


LAUNCHER = (sys.executable, '-m', 'train')


def launch_cost_s(folder: pathlib.Path) -> float:
  """Seconds the run's last launch took to compile and run two iterations."""
  timings = _read_jsonl(folder / 'timing.jsonl')
  for timing in reversed(timings):
    if timing.get('compile_s') is not None:
      return (float(timing.get('init_s') or 0.0) + float(timing['compile_s'])
              + float(timing.get('steady_iter_s') or timing['compile_s']))
  return 0.0


# A host may stop without warning (a lent machine is taken back): a stored
# run checkpoints often enough to lose at most about this much work.
MAX_LOST_S = 300.0


def checkpoint_every(folder: pathlib.Path) -> int:
  """Iterations between checkpoints: about MAX_LOST_S of the last launch's.

  10 (the launcher's default) when no launch has been timed yet.
  """
  for timing in reversed(_read_jsonl(folder / 'timing.jsonl')):
    if timing.get('steady_iter_s'):
      return int(max(1, min(10, MAX_LOST_S // float(timing['steady_iter_s']))))
  return 10


def prune_plots(folder: pathlib.Path) -> list[pathlib.Path]:
  """Deletes the run's numbered pictures (`<name>_<iteration>.png`) of
  iterations off its `plot_every` grid, but the latest; returns them."""
  config = _read_json(folder / 'config.json') or {}
  every = int(config.get('plot_every') or 0)
  pictures = []
  for path in (folder / 'plots').rglob('*.png'):
    stem, _, number = path.stem.rpartition('_')
    if stem and number.isdigit():
      pictures.append((int(number), path))
  if not pictures:
    return []
  latest = max(it for it, _ in pictures)
  doomed = [path for it, path in pictures
            if it != latest and (every <= 0 or it % every)]
  for path in doomed:
    path.unlink()
  return sorted(doomed)


def launch_command(state: RunStatus, budget_s: float,
                   launcher: Sequence[str] = LAUNCHER) -> list[str]:
  """The `python -m train` command that starts or resumes one run."""
  run = state.run
  common = ['--iterations', str(run.iterations), '--keep-checkpoints', '1',
            '--checkpoint-every', str(checkpoint_every(state.folder)),
            '--time-budget', f'{budget_s:.0f}']
  if state.iteration > 0:
    return [*launcher, '--resume', str(state.folder), *common]
  return [*launcher, run.preset, '--run-dir', str(state.folder), '--seeds',
          str(run.seeds), *common, *run.args]


def campaign(store: pathlib.Path, budget_s: float, only: str | None = None,
             dry_run: bool = False, launcher: Sequence[str] = LAUNCHER,
             min_share_s: float = MIN_SHARE_S) -> int:
  """Starts or resumes the store's unfinished runs until the budget ends.

  Args:
    store: the results store.
    budget_s: seconds for the whole campaign; each run gets an equal share
      of what is left when its turn comes.
    only: run only plan entries whose experiment or preset contains this.
    dry_run: print the commands without running them.
    launcher: the command before the launcher's arguments.
    min_share_s: a share below this starts nothing.

  Returns:
    The exit code: 0, 1 if a launch failed, or 130 if a signal stopped one
    (checkpointed).
  """
  deadline = time.monotonic() + budget_s
  states = {f'{r.experiment}/{r.preset}': status(store, r)
            for r in read_plan(store)}
  todo = sorted((s for s in states.values() if not s.done and (
      only is None or only in s.run.experiment or only in s.run.preset)),
                key=lambda s: s.fraction)
  waiting = [s for s in todo
             if not all(states[name].done for name in s.run.after)]
  for state in waiting:
    print(f'campaign: {state.run.experiment}/{state.run.preset} waits for '
          + ', '.join(state.run.after))
  todo = [s for s in todo if s not in waiting]
  if not todo:
    print(f'campaign: every planned run in {store} is complete'
          if not waiting else 'campaign: nothing can start yet')
    return 0
  failed, interrupted = [], None
  for k, state in enumerate(todo):
    left = deadline - time.monotonic()
    # A launch pays its compile before its first iteration: a share too
    # small for that would be spent on nothing.
    needed = max(min_share_s, launch_cost_s(state.folder))
    share = max(left / (len(todo) - k), needed)
    if left < needed:
      print(f'campaign: {left:.0f}s left, less than the {needed:.0f}s '
            f'{state.folder} needs to run an iteration; skipping it')
      continue
    if state.iteration == 0 and state.folder.exists() and any(
        state.folder.iterdir()):
      # A launch killed before its first checkpoint past the initial state:
      # nothing in it is worth resuming, so the run starts again.
      print(f'campaign: {state.folder} has no checkpoint past iteration 0; '
            'starting it again')
      if not dry_run:
        shutil.rmtree(state.folder)
    command = launch_command(state, share, launcher)
    print(f'campaign: {state.run.experiment}/{state.run.preset} at '
          f'{state.iteration}/{state.run.iterations}, {share:.0f}s: '
          + ' '.join(command[len(launcher):]), flush=True)
    if dry_run:
      continue
    code = subprocess.call(command)
    prune_plots(state.folder)
    if code == 130:
      # A signal stopped the launch, which checkpointed: not a failure.
      interrupted = state.folder
      break
    if code != 0:
      failed.append(f'{state.folder} (exit {code})')
  report(store)
  if failed:
    print('campaign: failed: ' + ', '.join(failed), file=sys.stderr)
  if interrupted:
    print(f'campaign: interrupted: {interrupted} (checkpointed; the same '
          'command resumes it)', file=sys.stderr)
    return 130
  return 1 if failed else 0


def _mean_std(values: Sequence[float]) -> str:
  finite = [v for v in values if isinstance(v, (int, float))
            and math.isfinite(v)]
  if not finite:
    return 'n/a'
  if len(finite) == 1:
    return f'{finite[0]:.3f}'
  return f'{statistics.fmean(finite):.3f} ± {statistics.stdev(finite):.3f}'


def _devices(config: dict[str, Any] | None) -> str:
  if not config:
    return ''
  names = []
  for launch in config.get('launches', []):
    device = launch.get('device') or {}
    if device.get('platform') == 'cpu':
      cpus = device.get('host_cpus')
      name = (f'CPU, {cpus} core{"s" * (cpus != 1)}' if cpus else 'CPU')
    else:
      count = device.get('count', 1)
      name = (f"{count}x " if count > 1 else '') + device.get('name', '?')
    if name not in names:
      names.append(name)
  if 'CPU' in names and any(n.startswith('CPU, ') for n in names):
    names.remove('CPU')  # a launch recorded before host_cpus was
  saved = config.get('config') or {}
  # A config tree keeps it in its env group.
  physics = saved.get('physics') or (saved.get('env') or {}).get('physics')
  return ', '.join(names) + (f' (physics {physics})' if physics else '')


def _wall(records: list[dict[str, Any]]) -> str:
  seconds = max((r.get('wall_s', 0.0) for r in records), default=0.0)
  if seconds >= 3600:
    return f'{seconds / 3600:.1f} h'
  return f'{seconds / 60:.0f} min'


def report_rows(store: pathlib.Path) -> list[dict[str, str]]:
  rows = []
  for run in read_plan(store):
    state = status(store, run)
    metric = (state.config or {}).get('task_metric')
    last = [r for r in state.records if r.get('iteration') == state.iteration]
    ours = _mean_std([r.get(metric) for r in last]) if metric else 'n/a'
    env_steps = max((r.get('env_steps', 0) for r in last), default=0)
    rows.append({
        'figure': run.figure,
        'run': (f'[{run.preset}]({run.experiment}/{run.preset}/)'
                if state.folder.is_dir() else run.preset),
        'metric': metric or '',
        'thesis': '' if run.thesis is None else str(run.thesis),
        'ours': ours if state.iteration else 'not started',
        'iteration': f'{state.iteration} / {run.iterations}',
        'seeds': str(len(last) or run.seeds),
        'env_steps': f'{env_steps / 1e6:.1f}M' if env_steps else '',
        'device': _devices(state.config),
        'wall': _wall(state.records) if state.records else '',
        'departures': run.departures,
    })
  return rows


def report(store: pathlib.Path) -> pathlib.Path:
  """Writes STORE/README.md from plan.json and the run folders."""
  rows = report_rows(store)
  header = ('| result | run | metric | thesis | ours (mean ± std) | '
            'iteration | seeds | env steps | device | wall time | '
            'departures from the thesis |')
  lines = [
      '# Results store',
      '',
      'Written by `python -m train report results/` from `plan.json` and '
      'the run folders beside it; do not edit by hand. "ours" is the task '
      'metric at the last checkpointed iteration, over seeds. Continue every '
      'unfinished run with `python -m train campaign results/ --budget 2h`.',
      '',
      header,
      '|' + '---|' * header.count(' | ') + '---|',
  ]
  keys = ('figure', 'run', 'metric', 'thesis', 'ours', 'iteration', 'seeds',
          'env_steps', 'device', 'wall', 'departures')
  for row in rows:
    lines.append('| ' + ' | '.join(row[k] for k in keys) + ' |')
  path = store / REPORT
  tmp = path.with_suffix('.tmp')
  tmp.write_text('\n'.join(lines) + '\n')
  os.replace(tmp, path)
  return path


def main(argv: Sequence[str], verb: str) -> int:
  """`campaign` and `report` (train/cli.py hands over argv after the verb)."""
  args = list(argv)
  if not args or args[0] in ('-h', '--help'):
    print(USAGE, end='')
    return 0 if args else 2
  store = pathlib.Path(args.pop(0))
  if verb == 'report':
    if args:
      raise UsageError(f'report takes only STORE, got {args[0]!r}')
    print(f'report: wrote {report(store)}')
    return 0
  budget, only, dry_run = None, None, False
  while args:
    flag = args.pop(0)
    if flag == '--dry-run':
      dry_run = True
    elif flag in ('--budget', '--only') and args:
      value = args.pop(0)
      if flag == '--budget':
        budget = configs.parse_duration(value, '--budget')
      else:
        only = value
    else:
      raise UsageError(f'campaign: unknown or incomplete option {flag!r}; '
                       'see `python -m train campaign --help`')
  if budget is None:
    raise UsageError('campaign needs --budget T (e.g. 2h)')
  return campaign(store, budget, only, dry_run)
