"""An mp4 of a trained policy, rendered headless (`python -m train video RUN_DIR`,
train/video_command.py, and `--video-every` during training).

From one seed's train state (the command restores a checkpoint with
train/run_state.py's `load_acting`) it plays
`--episodes` episodes of the preset's acting policy (`Experiment.acting`)
in one jitted rollout of the shared engine (mjx_scales/rollout.py), then,
on the host, copies each step's MJX state into MjData and draws it with
MuJoCo's own renderer. The goal (its success region) and the start are
markers in the scene, the episode's success and return so far are text in
the corner. Writes FILE.mp4 (imageio with the ffmpeg binary of the
imageio-ffmpeg package) and FILE.png, a contact sheet of its frames.

Headless OpenGL: EGL, else OSMesa (train/gl_backend.py).
"""

from __future__ import annotations

import math
import pathlib
import warnings
from typing import Any, Sequence

from train import gl_backend

gl_backend.choose()  # before MuJoCo is imported

import jax  # noqa: E402
import jax.numpy as jp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from mjx_scales import rollout  # noqa: E402
from train.errors import UsageError  # noqa: E402

TASK_SOURCES = ('eval', 'goals', 'starts')
_SCENE = 'scene/'
# Colours (RGBA) of the markers: goal region, start, apples, bombs.
_GOAL_RGBA = (0.1, 0.85, 0.2, 0.45)
_START_RGBA = (0.2, 0.4, 1.0, 0.8)
_APPLE_RGBA = (0.1, 0.8, 0.1, 1.0)
_BOMB_RGBA = (0.85, 0.1, 0.1, 1.0)
_ROBOT_RGBA = (1.0, 0.55, 0.0, 1.0)
_FLOOR_RGBA = (0.32, 0.36, 0.42, 1.0)
_GRID_RGBA = (0.55, 0.6, 0.66, 1.0)


# -- playing -----------------------------------------------------------------


class _Recorded:
  """The env with what a frame needs added to its metrics, so that the
  rollout engine keeps it for every step ([T, B, ...])."""

  def __init__(self, env):
    self.env = env

  def __getattr__(self, name: str) -> Any:
    return getattr(self.env, name)

  def _with_scene(self, state):
    data = state.pipeline_state
    scene = {'qpos': data.qpos}
    if self.env.mj_model.nmocap:
      scene.update(mocap_pos=data.mocap_pos, mocap_quat=data.mocap_quat)
    if 'objects' in state.info:  # Gather's apples and bombs
      scene.update(objects=state.info['objects'],
                   object_alive=state.info['object_alive'].astype(jp.float32))
    scene['goal'] = state.info['task'].goal
    return state.replace(metrics=dict(
        state.metrics, **{_SCENE + k: v for k, v in scene.items()}))

  def reset(self, rng, task=None):
    return self._with_scene(self.env.reset(rng, task))

  def step(self, state, action):
    return self._with_scene(self.env.step(state, action))


def make_tasks(acting, source: str, key: jax.Array, num: int):
  """`num` tasks: the preset's test points ('eval'), uniform feasible goals
  from the env's default start ('goals'), or starts from rho_0 aimed at
  the env's fixed goal ('starts')."""
  env = acting.env
  if source == 'eval':
    return acting.test_tasks(key, num)
  if source == 'goals':
    if not env.goal_size:
      raise UsageError(f'{type(env).__name__} has no goals; use --task-from '
                       'eval')
    goal_key, task_key = jax.random.split(key)
    return env.make_tasks(task_key, env.sample_goals(goal_key, num))
  if source == 'starts':
    from mjx_scales import task_spaces  # pylint: disable=import-outside-toplevel
    if not (hasattr(env, 'sample_feasible_starts')
            or hasattr(env, 'rho0_starts')):
      raise UsageError(f'{type(env).__name__} has no start distribution '
                       'rho_0; use --task-from eval')
    return env.make_start_tasks(task_spaces.rho0_sampler(env)(key, num))
  raise UsageError(f'--task-from must be one of {", ".join(TASK_SOURCES)}')


def play(acting, state, key: jax.Array, episodes: int, source: str = 'eval',
         deterministic: bool = False, horizon: int | None = None):
  """Plays `episodes` episodes from one seed's train state; returns them on
  the host: {'scene/...': [T, B, ...], 'reward', 'valid' [T, B], the
  env's metrics ('success' [T, B], 'achieved_goal' [T, B, G], ...), and
  the policy's 'latent', 'decision' [T, B] where it has them}."""
  horizon = horizon or acting.horizon
  cache_key = (id(acting), episodes, source, deterministic, horizon)
  if cache_key not in _PROGRAMS:
    _PROGRAMS[cache_key] = (acting, _play_program(acting, episodes, source,
                                                  deterministic, horizon))
  return jax.device_get(_PROGRAMS[cache_key][1](state, key))


# One jitted rollout per Acting and request: `--video-every` plays the same
# one every N iterations, traced once (the Acting is kept alive, so its id
# is never reused).
_PROGRAMS: dict[tuple, tuple[Any, Any]] = {}


def _play_program(acting, episodes: int, source: str, deterministic: bool,
                  horizon: int):
  env = _Recorded(acting.env)
  policy = acting.policy(deterministic)

  @jax.jit
  def run(state, key):
    task_key, run_key = jax.random.split(key)
    tasks = make_tasks(acting, source, task_key, episodes)
    traj, _, _ = rollout.run_episodes(env, policy,
                                      acting.params(state, episodes), tasks,
                                      run_key, horizon)
    out = dict(traj.metrics, reward=traj.reward, valid=traj.valid)
    out.update({k: traj.extras[k] for k in ('latent', 'decision')
                if k in traj.extras})
    return out

  return run


# -- drawing -----------------------------------------------------------------


def _camera(env, model: mujoco.MjModel) -> mujoco.MjvCamera:
  """A camera framing the task: a fixed one over a bounded scene (mazes,
  the Gather arena, the arm's table, the point mass's strip), a tracking
  one behind a robot free on an open floor."""
  # pylint: disable-next=import-outside-toplevel
  from envs import arm, block_pusher, fetch, gather, peg_insertion, point_nd
  cam = mujoco.MjvCamera()
  mujoco.mjv_defaultFreeCamera(model, cam)
  extent = float(model.stat.extent)
  if isinstance(env, gather.GatherTask):
    half = env.config.activity_range + 1
    cam.lookat[:] = (0.0, 0.0, 0.0)
    cam.distance, cam.elevation, cam.azimuth = 3.2 * half, -89.0, 90.0
  elif isinstance(env, point_nd.PointND):
    # Body i slides along x at y = 0.5 i: the strip of every slide.
    low, high = model.jnt_range[:, 0].min(), model.jnt_range[:, 1].max()
    cam.lookat[:] = (0.5 * (low + high), 0.25 * (model.njnt - 1), 0.0)
    cam.distance, cam.elevation, cam.azimuth = 1.6 * (high - low), -90.0, 90.0
  elif isinstance(env, block_pusher.BlockPusher):  # the walled arena
    cam.lookat[:] = (0.0, 0.0, 0.0)
    cam.distance, cam.elevation, cam.azimuth = (
        3.0 * block_pusher.ARENA_HALF, -89.0, 90.0)
  elif isinstance(env, fetch.FetchTask):  # the table's workspace
    cam.lookat[:] = (0.0, 0.0, 0.1)
    cam.distance, cam.elevation, cam.azimuth = 1.1, -30.0, 150.0
  elif isinstance(env, (arm.ArmTask, peg_insertion.PegInsertion)):
    cam.lookat[:] = model.stat.center
    cam.distance, cam.elevation, cam.azimuth = 1.2 * extent, -30.0, 150.0
  elif getattr(env.config, 'layout', ''):  # a maze
    cam.lookat[:] = model.stat.center
    cam.distance, cam.elevation, cam.azimuth = 1.5 * extent, -75.0, 90.0
  else:  # a robot on an open floor: follow its root body
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = 1
    cam.distance = max(4.0 * _robot_size(model), 2.0)
    # From above a robot in the plane (the swimmers), behind a walker.
    flat = float(model.opt.gravity[2]) == 0.0
    cam.elevation, cam.azimuth = (-85.0 if flat else -35.0), 90.0
  return cam


def _robot_size(model: mujoco.MjModel) -> float:
  """The reach of body 1's subtree from its origin at qpos0 (m)."""
  data = mujoco.MjData(model)
  mujoco.mj_forward(model, data)
  inside = [g for g in range(model.ngeom)
            if model.geom_bodyid[g] and _root(model, model.geom_bodyid[g]) == 1]
  if not inside:
    return 1.0
  offsets = data.geom_xpos[inside] - data.xpos[1]
  return float(np.max(np.linalg.norm(offsets, axis=-1)
                      + model.geom_rbound[inside]))


def _root(model: mujoco.MjModel, body: int) -> int:
  while model.body_parentid[body] != 0:
    body = model.body_parentid[body]
  return body


def goal_points(env, goal: np.ndarray) -> tuple[np.ndarray, float]:
  """([M, 3] where a goal is in the scene, the success radius there).

  2-D goals are the xy of a point just above the floor; the N-dim point
  mass's coordinate i lies on its body i's slide (y = 0.5 i); the arm's
  goal is its sites' targets (in cm, the model's unit); the block pusher's
  is the block's xy and the point's.
  """
  # pylint: disable-next=import-outside-toplevel
  from envs import arm, block_pusher, point_nd
  goal = np.asarray(goal, np.float64)
  if isinstance(env, point_nd.PointND):
    rows = np.arange(goal.shape[0])
    return np.stack([goal, 0.5 * rows, np.zeros_like(goal)], -1), env.goal_eps
  if isinstance(env, arm.ArmTask):
    return goal.reshape(-1, 3) * arm.UNIT, env.goal_eps * arm.UNIT
  if goal.shape[0] == 2:
    return np.array([[goal[0], goal[1], 0.05]]), env.goal_eps
  if isinstance(env, block_pusher.BlockPusher):  # the block's, the point's
    return np.array([[goal[0], goal[1], 0.05], [goal[2], goal[3], 0.05]]), (
        env.goal_eps)
  return goal.reshape(-1, 3), env.goal_eps


class Painter:
  """Draws an env's MjData with MuJoCo's renderer, headless."""

  def __init__(self, env, width: int = 320, height: int = 240):
    reason = gl_backend.unavailable()
    if reason:
      raise UsageError(f'cannot render: {reason}')
    self.env = env
    # A copy: the visual settings below leave the env's model untouched
    # (they never enter the physics anyway).
    model = env.mj_model.__copy__()
    model.vis.global_.offwidth = max(width, model.vis.global_.offwidth)
    model.vis.global_.offheight = max(height, model.vis.global_.offheight)
    model.vis.headlight.ambient[:] = (0.45, 0.45, 0.45)
    model.vis.headlight.diffuse[:] = (0.6, 0.6, 0.6)
    self.model = model
    self.data = mujoco.MjData(model)
    self.renderer = mujoco.Renderer(model, height, width)
    self.camera = _camera(env, model)
    self.width, self.height = width, height
    mujoco.mj_forward(model, self.data)
    # Free-moving bodies, and the size they are drawn at when too small to
    # see in the frame (a point mass, a swimmer in a maze).
    self._movers = [b for b in range(1, model.nbody)
                    if model.body_parentid[b] == 0 and model.body_jntnum[b]]
    view = float(self.camera.distance)
    self._highlight = (0.025 * view if self._movers and _robot_size(model)
                       < 0.1 * view else 0.0)
    self._floor_z = None if _has_floor(model, self.data) else float(np.min(
        self.data.geom_xpos[:, 2] - model.geom_rbound))

  def close(self) -> None:
    self.renderer.close()

  def frame(self, qpos: np.ndarray, mocap_pos: np.ndarray | None = None,
            mocap_quat: np.ndarray | None = None,
            markers: Sequence[tuple[np.ndarray, float, tuple]] = (),
            text: str = '') -> np.ndarray:
    """[H, W, 3] uint8: the state, with sphere markers (centre, radius,
    rgba) and a line of text."""
    data = self.data
    data.qpos[:] = qpos
    data.qvel[:] = 0.0
    if mocap_pos is not None:
      data.mocap_pos[:] = mocap_pos
      data.mocap_quat[:] = mocap_quat
    mujoco.mj_forward(self.model, data)
    self.renderer.update_scene(data, self.camera)
    scene = self.renderer.scene
    if self._floor_z is not None:
      self._draw_floor(scene)
    spheres = list(markers)
    if self._highlight:
      spheres += [(data.xpos[b], self._highlight, _ROBOT_RGBA)
                  for b in self._movers]
    for centre, radius, rgba in spheres:
      _add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, (radius,) * 3, centre,
                rgba)
    image = self.renderer.render().copy()
    if text:
      draw_text(image, text)
    return image


  def _draw_floor(self, scene) -> None:
    """A floor with 1 m grid lines, drawn in the scene only (the model has
    none: the swimmers' viscous plane, the point masses): a background to
    see the robot on, and a tracking camera's motion."""
    cam = self.camera
    if cam.type == mujoco.mjtCamera.mjCAMERA_TRACKING:
      centre = self.data.xpos[cam.trackbodyid]
    else:
      centre = cam.lookat
    half = max(2.0, float(np.ceil(cam.distance)))
    step = max(1.0, float(np.ceil(half / 8)))  # at most 17 lines a way
    z = self._floor_z - 0.01
    cx, cy = (np.round(np.asarray(centre[:2]) / step) * step)
    _add_geom(scene, mujoco.mjtGeom.mjGEOM_PLANE, (half * 2, half * 2, 1),
              (cx, cy, z - 0.002), _FLOOR_RGBA)
    width = 0.01 * step * max(1.0, half / 10)
    for k in np.arange(-half, half + step / 2, step):
      _add_geom(scene, mujoco.mjtGeom.mjGEOM_BOX, (width, half, 0.001),
                (cx + k, cy, z), _GRID_RGBA)
      _add_geom(scene, mujoco.mjtGeom.mjGEOM_BOX, (half, width, 0.001),
                (cx, cy + k, z), _GRID_RGBA)


def _add_geom(scene, kind, size, pos, rgba) -> None:
  """Appends a decor geom to the scene (never to the model)."""
  if scene.ngeom >= scene.maxgeom:
    return
  mujoco.mjv_initGeom(scene.geoms[scene.ngeom], kind,
                      np.asarray(size, np.float64),
                      np.asarray(pos, np.float64), np.eye(3).reshape(-1),
                      np.asarray(rgba, np.float32))
  scene.ngeom += 1


def _has_floor(model: mujoco.MjModel, data: mujoco.MjData) -> bool:
  """Whether some plane of the model faces up."""
  planes = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
  return bool(np.any(data.geom_xmat[planes].reshape(-1, 3, 3)[:, 2, 2]
                     > 0.9)) if planes.size else False


_FONT: list[Any] = []


def draw_text(image: np.ndarray, text: str, size: float = 9.0) -> None:
  """Writes `text` in the top-left corner, white on a dark band, in place
  (matplotlib's FreeType rasteriser, no figure)."""
  from matplotlib import font_manager, ft2font  # pylint: disable=import-outside-toplevel
  if not _FONT:
    _FONT.append(ft2font.FT2Font(font_manager.findfont('DejaVu Sans Mono')))
  font = _FONT[0]
  # Scaled with the frame, so a small video keeps its text legible.
  font.set_size(max(5.0, size * image.shape[0] / 240), 72)
  font.set_text(text)
  font.draw_glyphs_to_bitmap()
  glyphs = np.asarray(font.get_image(), np.float32) / 255.0
  h = min(glyphs.shape[0], image.shape[0] - 2)
  w = min(glyphs.shape[1], image.shape[1] - 2)
  band = image[:h + 2, :w + 4].astype(np.float32) * 0.4
  alpha = glyphs[:h, :w, None]
  band[1:h + 1, 2:w + 2] = band[1:h + 1, 2:w + 2] * (1 - alpha) + 255 * alpha
  image[:h + 2, :w + 4] = band.astype(np.uint8)


def episode_frames(painter: Painter, episodes: dict, b: int,
                   stride: int = 1, label: str = '') -> list[np.ndarray]:
  """The frames of episode b of `play`'s output, every `stride`-th step of
  it (and its last)."""
  env = painter.env
  valid = episodes['valid'][:, b] > 0
  steps = np.flatnonzero(valid)
  if not steps.size:
    return []
  picked = list(steps[::stride])
  if picked[-1] != steps[-1]:
    picked.append(steps[-1])
  scene = {k[len(_SCENE):]: v[:, b] for k, v in episodes.items()
           if k.startswith(_SCENE)}
  returns = np.cumsum(episodes['reward'][:, b])
  hit = np.maximum.accumulate(episodes['success'][:, b])
  markers = []
  if env.goal_size:
    centres, radius = goal_points(env, scene['goal'][steps[0]])
    markers += [(c, radius, _GOAL_RGBA) for c in centres]
  start = None
  if env.goal_size:
    start = _start_marker(env, episodes, b, steps[0])
  frames = []
  for t in picked:
    extra = []
    if start is not None:
      extra.append(start)
    if 'objects' in scene:
      for k, ((x, y), alive) in enumerate(zip(scene['objects'][t],
                                              scene['object_alive'][t])):
        if alive > 0:
          rgba = _APPLE_RGBA if k < env.config.n_apples else _BOMB_RGBA
          extra.append((np.array([x, y, 0.3]), 0.3, rgba))
    latent = (f' z {int(episodes["latent"][t, b])}' if 'latent' in episodes
              else '')
    text = (f'{label}t {t + 1:4d}  return {returns[t]:.2f}  '
            f'{"success" if hit[t] > 0 else "no success"}{latent}')
    frames.append(painter.frame(
        scene['qpos'][t], scene.get('mocap_pos', [None] * (t + 1))[t],
        scene.get('mocap_quat', [None] * (t + 1))[t], markers + extra, text))
  return frames


def _start_marker(env, episodes: dict, b: int, t: int):
  """A small marker where episode b's first drawn state is, in goal space
  (where its path to the goal starts); None for the arm, whose tool marks
  it."""
  from envs import arm  # pylint: disable=import-outside-toplevel
  if isinstance(env, arm.ArmTask):
    return None
  centres, radius = goal_points(env, episodes['achieved_goal'][t, b])
  return centres[0], 0.4 * radius, _START_RGBA


def default_stride(episodes: dict, max_frames: int = 400) -> int:
  """A stride keeping the longest episode under `max_frames` frames."""
  longest = int(np.max(np.sum(episodes['valid'] > 0, 0)))
  return max(1, math.ceil(longest / max_frames))


def write_mp4(path: pathlib.Path, frames: Sequence[np.ndarray],
              fps: float) -> None:
  import imageio.v2 as imageio  # pylint: disable=import-outside-toplevel
  path.parent.mkdir(parents=True, exist_ok=True)
  # H.264 in yuv420p: what browsers and players read; sizes are multiples
  # of 16 (macro blocks) so no frame is resized.
  with warnings.catch_warnings():
    # ffmpeg runs as a subprocess: Python warns of the fork in a process
    # with JAX's threads, but the child only execs the ffmpeg binary.
    warnings.filterwarnings('ignore', message='os.fork', category=RuntimeWarning)
    with imageio.get_writer(path, fps=fps, codec='libx264', quality=7,
                            pixelformat='yuv420p', macro_block_size=16) as w:
      for frame in frames:
        w.append_data(frame)


def write_contact_sheet(path: pathlib.Path, frames: Sequence[np.ndarray],
                        columns: int = 4, rows: int = 3) -> None:
  """A grid of frames evenly spaced over the video."""
  import matplotlib  # pylint: disable=import-outside-toplevel
  matplotlib.use('Agg')
  import matplotlib.pyplot as plt  # pylint: disable=import-outside-toplevel
  count = min(len(frames), columns * rows)
  picks = np.linspace(0, len(frames) - 1, count).round().astype(int)
  h, w = frames[0].shape[:2]
  sheet = np.full((rows * h, columns * w, 3), 255, np.uint8)
  for k, i in enumerate(picks):
    r, c = divmod(k, columns)
    sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = frames[i]
  used = math.ceil(count / columns)
  plt.imsave(path, sheet[:used * h])


def render_video(acting, state, out: pathlib.Path, key: jax.Array,
                 episodes: int = 1, source: str = 'eval',
                 deterministic: bool = False, width: int = 320,
                 height: int = 240, stride: int = 0,
                 horizon: int | None = None) -> dict[str, Any]:
  """Plays and draws `episodes` episodes into out (.mp4) and its contact
  sheet (.png); returns a summary."""
  played = play(acting, state, key, episodes, source, deterministic, horizon)
  stride = stride or default_stride(played)
  painter = Painter(acting.env, width, height)
  frames, summary = [], []
  try:
    for b in range(episodes):
      label = f'ep {b + 1}/{episodes}  ' if episodes > 1 else ''
      frames += episode_frames(painter, played, b, stride, label)
      summary.append({
          'return': float(np.sum(played['reward'][:, b])),
          'success': bool(np.max(played['success'][:, b]) > 0),
          'steps': int(np.sum(played['valid'][:, b] > 0))})
  finally:
    painter.close()
  fps = min(60.0, 1.0 / (acting.env.dt * stride))
  write_mp4(out, frames, fps)
  write_contact_sheet(out.with_suffix('.png'), frames)
  return {'out': str(out), 'frames': len(frames), 'fps': fps,
          'stride': stride, 'episodes': summary}


# -- during training -----------------------------------------------------------


def training_video(exp, plots_dir: pathlib.Path, iteration: int, state,
                   num_seeds: int, width: int = 320, height: int = 240,
                   max_steps: int = 400) -> pathlib.Path | None:
  """One episode of the first seed's policy into
  plots/video_{iteration:05d}.mp4 (`--video-every`); None for a preset
  without an acting policy. Runs on the host between iterations: its
  rollout is a program of its own, never part of the outer iteration."""
  if exp.acting is None:
    return None
  if num_seeds > 1:
    state = jax.tree.map(lambda x: x[0], state)
  out = plots_dir / f'video_{iteration:05d}.mp4'
  render_video(exp.acting, state, out, jax.random.PRNGKey(iteration),
               width=width, height=height,
               horizon=min(exp.acting.horizon, max_steps))
  return out
