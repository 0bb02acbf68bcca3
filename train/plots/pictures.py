"""`python -m train pictures RUN_DIR`: the thesis's hierarchy pictures from a run's checkpoint.

What is drawn depends on the run's preset:
  skill pretraining (snn_*, single_policy_*): Fig. 2.5's visitation, the
    CoM paths of `--episodes` episodes per skill coloured by the skill
    (skills.png), and Fig. 2.6's exploration of a random manager over these
    skills (exploration.png, train/plots/skill_exploration.py; `--exploration-steps
    0` skips it);
  HiPPO (hippo_*) and managers over skills (hier_*): the skill-switch
    timeline, which latent is active at each step of each episode, ticks
    where the manager chose (switches.png), and each episode's CoM path
    coloured by the active skill (skill_path_K.png);
  goalGAIL (HER presets with a discriminator): Fig. 4.6's map of the
    state-only discriminator D(s, g) over the (x, y) plane for one goal
    (discriminator.png): the point's over a maze; the point's and the
    block's for the block pusher (the other body held at its start); block
    0's over the table for the Fetch tasks.
Files go into --out (default RUN_DIR/plots), named after the checkpoint.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
from typing import Any, Sequence

from train import arguments
from train import gl_backend

gl_backend.choose()  # before MuJoCo is imported

import jax  # noqa: E402
import jax.numpy as jp  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from train import configs, evaluate, run_folder, video  # noqa: E402
from train.errors import UsageError  # noqa: E402
from train.plots import learning_curve, skill_plots  # noqa: E402


def _parser() -> argparse.ArgumentParser:
  parser = arguments.OneLineParser(
      prog='python -m train pictures',
      description='The thesis\'s hierarchy pictures (Figs. 2.5, 2.6, '
      'HiPPO\'s skill switches, Fig. 4.6) from a run\'s checkpoint.')
  parser.add_argument('run_dir', help='a run folder')
  parser.add_argument('--out', default=None,
                      help='the folder to write into (default RUN_DIR/plots)')
  parser.add_argument('--checkpoint', type=int, default=None,
                      help='the iteration to restore (default: the latest)')
  parser.add_argument('--seed-index', type=int, default=0,
                      help='which seed of a sweep (0: the first)')
  parser.add_argument('--episodes', type=int, default=4,
                      help='episodes (per skill, for the visitation)')
  parser.add_argument('--horizon', type=int, default=0,
                      help='steps per episode (default: the preset\'s)')
  parser.add_argument('--exploration-steps', type=int, default=100_000,
                      help="Fig. 2.6's rollout length (0: skip it)")
  parser.add_argument('--switch-time', type=int, default=500,
                      help="Fig. 2.6's random manager's commitment")
  parser.add_argument('--goal', default='',
                      help='Fig. 4.6\'s goal, comma-separated (a maze: "x,y"; '
                      'the block pusher: "x,y,a,b"; default: the first test '
                      'goal)')
  parser.add_argument('--key', type=int, default=0,
                      help='PRNG seed of the episodes')
  return parser


def skill_visitation(path, acting, state, num_skills: int, episodes: int,
                     key, horizon: int | None, title: str) -> None:
  """Fig. 2.5: `episodes` episodes per skill (episode b plays skill
  b mod K), CoM paths coloured by skill."""
  played = video.play(acting, state, key, episodes * num_skills,
                      horizon=horizon)
  paths = _com_paths(played)
  skill_plots.plot_visitation(path, paths, played['latent'][0], num_skills,
                              title)


def _com_paths(played: dict) -> np.ndarray:
  """[T, B, 2] CoM after each step, held at its last valid value once an
  episode has ended (the engine zeroes masked steps)."""
  xy = np.stack([played['com_x'], played['com_y']], -1)
  valid = played['valid'] > 0
  last = np.maximum.accumulate(np.where(valid, np.arange(len(valid))[:, None],
                                        0), axis=0)
  return np.take_along_axis(xy, last[..., None], 0)


def plot_switch_timeline(path, latent, decision, valid, num_skills: int,
                         dt: float, title: str) -> None:
  """One row per episode: the active latent [T, B] at each step (colour),
  blank after the episode ended, a tick where the manager chose."""
  latent, decision = np.asarray(latent), np.asarray(decision)
  valid = np.asarray(valid) > 0
  steps, batch = latent.shape
  colors = plt.get_cmap('tab10')
  image = np.ones((batch, steps, 4))
  for z in range(num_skills):
    image[(latent.T == z) & valid.T] = colors(z % 10)
  fig, ax = plt.subplots(figsize=(8, 0.5 + 0.45 * batch))
  extent = (0, steps * dt, batch - 0.5, -0.5)
  ax.imshow(image, aspect='auto', interpolation='nearest', extent=extent)
  rows, times = np.nonzero((decision.T > 0) & valid.T)
  ax.vlines(times * dt, rows - 0.45, rows + 0.45, colors='k', lw=0.6)
  for z in range(num_skills):
    ax.plot([], [], color=colors(z % 10), lw=6, label=f'z = {z}')
  ax.set_yticks(range(batch))
  ax.set_yticklabels([f'episode {b + 1}' for b in range(batch)], fontsize=7)
  ax.set_xlabel('time (s)')
  ax.set_title(title, fontsize=9)
  ax.legend(loc='upper left', bbox_to_anchor=(1.0, 1.0), fontsize=7)
  fig.tight_layout()
  learning_curve.save_figure(fig, path)
  plt.close(fig)


@dataclasses.dataclass(frozen=True)
class Plane:
  """A slice of state space Fig. 4.6's map sweeps: one body's (x, y).

  Attributes:
    label: what moves, for the panel's title.
    qpos_index: qpos[i], qpos[i + 1] are that body's x, y.
    goal_index: goal[j], goal[j + 1] are its target's x, y (None: it has
      none; the map then marks no goal).
    low, high: the swept box's corners (x, y).
    other_index: qpos of a body that stays at its start, drawn as a square
      of half-side `clearance`; the body cannot be within `clearance` of it
      (per axis), so such cells are left blank.
  """

  label: str
  qpos_index: int
  goal_index: int | None
  low: tuple[float, float]
  high: tuple[float, float]
  other_index: int | None = None
  clearance: float = 0.0


def discriminator_planes(env) -> list[Plane]:
  """The (x, y) planes Fig. 4.6's map is drawn over for `env`'s task."""
  from envs import block_pusher, fetch  # pylint: disable=import-outside-toplevel
  if hasattr(env, 'maze'):
    low, high = env.goal_bounds()
    return [Plane('the point', 0, 0, tuple(low[:2]), tuple(high[:2]))]
  if isinstance(env, block_pusher.BlockPusher):
    # qpos: point xy, block xy; goal: block xy, point xy.
    reach = block_pusher.ARENA_HALF - block_pusher.POINT_RADIUS
    block = block_pusher.ARENA_HALF - block_pusher.BLOCK_HALF
    gap = block_pusher.BLOCK_HALF + block_pusher.POINT_RADIUS
    return [Plane('the point, block at its start', 0, 2, (-reach, -reach),
                  (reach, reach), other_index=2, clearance=gap),
            Plane('the block, point at its start', 2, 0, (-block, -block),
                  (block, block), other_index=0, clearance=gap)]
  if isinstance(env, fetch.FetchTask):
    # qpos: gripper xyz, fingers, then each block's free joint (xyz first).
    low, high = env.goal_bounds()
    return [Plane('block 0 on the table, the gripper at its start', 5, 0,
                  tuple(low[:2]), tuple(high[:2]))]
  raise UsageError(f'no (x, y) plane is known for {type(env).__name__}\'s '
                   'discriminator map (point mazes, the block pusher and '
                   'the Fetch tasks have one)')


def plot_discriminator_map(path, env, planes, maps, goal, starts,
                           title: str) -> None:
  """Fig. 4.6: D(s, g) = exp(log D) over each plane's grid (`maps`: one
  (xs, ys, log D [len(ys), len(xs)]) per plane; NaN cells blank), the goal
  a white dot, the start a white cross, a maze's walls or the body that
  stays put."""
  fig, axes = plt.subplots(1, len(planes), figsize=(5 * len(planes), 4.4),
                           squeeze=False)
  for ax, plane, (xs, ys, log_d), start in zip(axes[0], planes, maps,
                                               starts):
    mesh = ax.pcolormesh(xs, ys, np.exp(np.asarray(log_d)), shading='auto',
                         cmap='viridis', vmin=0.0, vmax=1.0)
    fig.colorbar(mesh, ax=ax, label='D(s, g)')
    # Over the map: no state lies inside a wall.
    maze = getattr(env, 'maze', None)
    for (cx, cy, hx, hy) in (maze.wall_boxes if maze is not None else ()):
      ax.add_patch(plt.Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy,
                                 color='0.3', zorder=2))
    if plane.other_index is not None:
      ox, oy = start[1]
      c = plane.clearance
      ax.add_patch(plt.Rectangle((ox - c, oy - c), 2 * c, 2 * c, fill=False,
                                 ec='white', lw=1.5, zorder=2))
    if plane.goal_index is not None:
      j = plane.goal_index
      ax.plot(goal[j], goal[j + 1], 'o', color='white', ms=8, mec='k')
    ax.plot(start[0][0], start[0][1], 'x', color='white', ms=8, mew=2)
    ax.set_aspect('equal')
    ax.set_xlim(xs[0], xs[-1])
    ax.set_ylim(ys[0], ys[-1])
    ax.set_title(plane.label, fontsize=9)
  fig.suptitle(title, fontsize=9)
  fig.tight_layout()
  learning_curve.save_figure(fig, path)
  plt.close(fig)


def discriminator_map(env, config, state, goal, plane: Plane | None = None,
                      resolution: int = 60, key=None):
  """(xs, ys, log D [ny, nx], start qpos) of goalGAIL's discriminator at rest
  states s = s' on a grid over `plane` (default: the task's first), for
  `goal`.

  Every other coordinate is the start of the test task for `goal`
  (`env.make_tasks`), velocities zero. The features are what training
  feeds D: the learner's normalised observations (s, s') with s' = s, or
  (s, a) with a = 0 for the action variant. Cells where the moving body
  would overlap the one that stays put are NaN.
  """
  from mjx_scales import discriminator as discriminator_lib  # pylint: disable=import-outside-toplevel
  from mjx_scales import normalizer  # pylint: disable=import-outside-toplevel
  from train.presets import her as her_presets  # pylint: disable=import-outside-toplevel
  plane = plane or discriminator_planes(env)[0]
  disc_config = her_presets.discriminator_config(config)
  _, _, log_d = discriminator_lib.make_discriminator(
      discriminator_lib.feature_size(env.observation_size, env.action_size,
                                     disc_config.use_next_state),
      disc_config)
  xs = np.linspace(plane.low[0], plane.high[0], resolution)
  ys = np.linspace(plane.low[1], plane.high[1], resolution)
  grid = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
  goal = jp.asarray(goal, jp.float32)
  key = jax.random.PRNGKey(0) if key is None else key
  start = jax.device_get(env.make_tasks(key, goal[None]).qpos[0])
  i = plane.qpos_index

  @jax.jit
  def run(state, points):
    qpos = jp.broadcast_to(jp.asarray(start, jp.float32),
                           (points.shape[0], start.shape[0]))
    qpos = qpos.at[:, i:i + 2].set(points)
    tasks = env.make_start_tasks(qpos, goal=jp.broadcast_to(
        goal, (points.shape[0], env.goal_size)))
    keys = jax.random.split(jax.random.PRNGKey(0), points.shape[0])
    obs = jax.vmap(env.reset)(keys, tasks).obs
    obs = normalizer.normalize(state.params.obs_stats, obs)
    second = (obs if disc_config.use_next_state
              else jp.zeros((obs.shape[0], env.action_size)))
    return log_d(state.discriminator.params, jp.concatenate([obs, second],
                                                           -1))

  values = np.asarray(jax.device_get(run(state, jp.asarray(grid,
                                                           jp.float32))),
                      np.float64)
  if plane.other_index is not None:
    other = start[plane.other_index:plane.other_index + 2]
    values[np.max(np.abs(grid - other), -1) < plane.clearance] = np.nan
  return xs, ys, values.reshape(resolution, resolution), np.asarray(start)


def draw(run_dir: pathlib.Path, out: pathlib.Path, args,
         registry: Any = None) -> list[pathlib.Path]:
  """Draws the pictures that apply to the run; returns their paths."""
  from train.presets import her as her_presets  # pylint: disable=import-outside-toplevel
  from train.presets import hier as hier_presets  # pylint: disable=import-outside-toplevel
  from train.presets import hippo as hippo_presets  # pylint: disable=import-outside-toplevel
  from train.presets import skill as skill_presets  # pylint: disable=import-outside-toplevel
  record, exp, step, state = evaluate.load_acting(
      run_dir, args.checkpoint, args.seed_index, 'draw pictures of',
      registry)
  config, acting = exp.config, exp.acting
  preset = record['preset']
  key = jax.random.PRNGKey(args.key)
  horizon = args.horizon or None
  out.mkdir(parents=True, exist_ok=True)
  written = []
  if isinstance(config, skill_presets.SkillExperiment):
    num_skills = config.training.num_skills
    path = out / f'skills_{step:05d}.png'
    skill_visitation(path, acting, state, num_skills, args.episodes,
                     key, horizon, f'{preset}: {args.episodes} episodes per '
                     f'skill, checkpoint {step}')
    written.append(path)
    if args.exploration_steps and num_skills > 1:
      from train.plots import skill_exploration  # pylint: disable=import-outside-toplevel
      path = out / f'exploration_{step:05d}.png'
      skill_exploration.main([
          '--skill-run', str(run_dir), '--out', str(path),
          '--steps', str(args.exploration_steps),
          '--switch-time', str(min(args.switch_time,
                                   args.exploration_steps)),
          '--rollouts', '1', '--seed', str(args.key)])
      written.append(path)
  elif (isinstance(config, hier_presets.HierExperiment)
        or (isinstance(config, hippo_presets.HiPPOExperiment)
            and config.method == 'hippo')):
    played = video.play(acting, state, key, args.episodes, horizon=horizon)
    num_skills = int(np.max(played['latent'])) + 1
    num_skills = configs.value_of(config, 'num_skills', num_skills)
    path = out / f'switches_{step:05d}.png'
    plot_switch_timeline(path, played['latent'], played['decision'],
                         played['valid'], num_skills, acting.env.dt,
                         f'{preset}: active skill per step, checkpoint '
                         f'{step} (ticks: manager decisions)')
    written.append(path)
    if 'com_x' in played:
      paths = _com_paths(played)
      for b in range(args.episodes):
        steps = int(np.sum(played['valid'][:, b] > 0))
        path = out / f'skill_path_{step:05d}_{b + 1}.png'
        skill_plots.plot_skill_path(
            path, paths[:steps, b], played['latent'][:steps, b], num_skills,
            f'{preset}: episode {b + 1}, CoM coloured by the active skill')
        written.append(path)
  elif (isinstance(config, her_presets.HERExperiment)
        and her_presets.discriminator_config(config) is not None):
    env = acting.env
    if args.goal:
      goal = np.array([float(v) for v in args.goal.split(',')], np.float32)
      if goal.shape != (env.goal_size,):
        raise UsageError(f'--goal needs {env.goal_size} numbers for '
                         f'{config.task}, got {args.goal!r}')
    else:
      goal = np.asarray(acting.test_tasks(key, 1).goal[0])
    planes = discriminator_planes(env)
    maps, starts = [], []
    for plane in planes:
      xs, ys, log_d, start = discriminator_map(env, config, state, goal,
                                               plane, key=key)
      maps.append((xs, ys, log_d))
      i, o = plane.qpos_index, plane.other_index
      starts.append((start[i:i + 2],
                     None if o is None else start[o:o + 2]))
    path = out / f'discriminator_{step:05d}.png'
    goal_text = ', '.join(f'{v:.2f}' for v in goal)
    plot_discriminator_map(path, env, planes, maps, goal, starts,
                           f'{preset}: D(s, g), g = ({goal_text}), '
                           f'checkpoint {step}')
    written.append(path)
  else:
    raise UsageError(f'preset {preset!r} has no hierarchy pictures (they '
                     'are drawn for snn_*, hippo_*, hier_* and goalGAIL '
                     'runs)')
  return written


def main(argv: Sequence[str], registry: Any = None) -> int:
  args = _parser().parse_args(list(argv))
  if args.episodes < 1:
    raise UsageError(f'--episodes must be at least 1, got {args.episodes}')
  run_dir = pathlib.Path(args.run_dir)
  out = pathlib.Path(args.out) if args.out else run_dir / run_folder.PLOTS
  for path in draw(run_dir, out, args, registry):
    print(f'wrote {path}')
  sys.stdout.flush()
  return 0
