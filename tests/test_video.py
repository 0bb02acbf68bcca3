"""Headless rendering: every task draws, and `python -m train video` writes an mp4."""

from __future__ import annotations

import contextlib
import io
import re

from train import gl_backend

gl_backend.choose()  # before MuJoCo is imported

import imageio.v2 as imageio  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import envs  # noqa: E402
from train import cli  # noqa: E402
from train import video  # noqa: E402

_NO_GL = gl_backend.unavailable()
needs_gl = pytest.mark.skipif(
    _NO_GL is not None, reason=f'no headless OpenGL backend: {_NO_GL}')

WIDTH, HEIGHT = 64, 48


def _random_steps(env, data, rng, steps):
  """`steps` control steps of the env in MuJoCo C, each holding a uniform
  random control for the env's substeps."""
  model = env.mj_model
  low, high = model.actuator_ctrlrange.T
  for _ in range(steps):
    data.ctrl[:] = rng.uniform(low, high)
    mujoco.mj_step(model, data, nstep=env.config.n_substeps)


@needs_gl
@pytest.mark.parametrize('task', envs.ALL_ENVS)
def test_every_task_renders_frames_that_change(task):
  env = envs.make(task)
  painter = video.Painter(env, WIDTH, HEIGHT)
  try:
    model = env.mj_model
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    frames = []
    for _ in range(4):
      _random_steps(env, data, rng, 10)
      assert np.all(np.isfinite(data.qpos)), task
      frames.append(painter.frame(
          data.qpos, data.mocap_pos if model.nmocap else None,
          data.mocap_quat if model.nmocap else None))
  finally:
    painter.close()
  frames = np.asarray(frames, np.float32)
  assert frames.shape == (4, HEIGHT, WIDTH, 3)
  for frame in frames:
    # Not blank: a picture of one colour has variance 0.
    assert frame.var() > 5.0, task
  # The robot moved under random controls, and the picture with it.
  change = np.abs(frames[1:] - frames[:1]).max(axis=(1, 2, 3))
  assert change.max() > 10.0, (task, change)


@needs_gl
def test_markers_and_text_are_drawn():
  env = envs.make('point_u_maze')
  painter = video.Painter(env, 160, 128)
  try:
    qpos = np.asarray(env.mj_model.qpos0)
    plain = painter.frame(qpos).astype(np.float32)
    centres, radius = video.goal_points(env, np.array([2.0, 4.0]))
    marked = painter.frame(qpos, markers=[(centres[0], radius,
                                           (1.0, 0.0, 0.0, 1.0))])
    texted = painter.frame(qpos, text='t 1  return 0.00')
  finally:
    painter.close()
  changed = np.abs(marked.astype(np.float32) - plain).max(-1) > 30
  assert changed.sum() > 10
  # The marker is red where it changed the picture.
  red = marked[changed].astype(np.float32)
  assert np.mean(red[:, 0] - red[:, 1]) > 50
  # The text stays in its band at the top-left corner.
  rows = np.flatnonzero((np.abs(texted.astype(np.float32) - plain)
                         .max(-1) > 30).any(1))
  assert rows.size and rows.max() < 128 // 4


def _launch(*argv):
  out, err = io.StringIO(), io.StringIO()
  with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
    code = cli.main(list(argv))
  return code, out.getvalue(), err.getvalue()


# point_ppo at its smallest: 8 envs of 30 steps, one policy iteration.
_TINY_POINT = dict(num_envs=8, horizon=30, policy_iterations=1, num_goals=8,
                   num_new_goals=4, eval_every=1)


@pytest.fixture(scope='module')
def tiny_run(tmp_path_factory, module_fast_compile):
  del module_fast_compile
  run_dir = tmp_path_factory.mktemp('video') / 'run'
  flags = [a for k, v in _TINY_POINT.items() for a in (f'--{k}', str(v))]
  code, _, err = _launch('point_ppo', *flags, '--iterations', '1',
                         '--video-every', '1', '--plot-every', '0',
                         '--run-dir', str(run_dir))
  assert code == 0, err
  return run_dir


# Reading an mp4 runs ffmpeg in a subprocess: a fork JAX warns about, but
# the child only execs ffmpeg.
_FFMPEG_FORK = pytest.mark.filterwarnings('ignore:os.fork:RuntimeWarning')


@needs_gl
@_FFMPEG_FORK
def test_training_writes_its_video_into_plots(tiny_run):
  path = tiny_run / 'plots' / 'video_00001.mp4'
  frames = imageio.mimread(path)
  # One episode of at most the run's 30 steps, every step a frame.
  assert 1 <= len(frames) <= 30
  assert (tiny_run / 'plots' / 'video_00001.png').is_file()


@needs_gl
@_FFMPEG_FORK
def test_video_command_writes_every_step_of_each_episode(tiny_run, tmp_path):
  out = tmp_path / 'watch.mp4'
  code, stdout, err = _launch('video', str(tiny_run), '--out', str(out),
                              '--episodes', '2', '--width', str(WIDTH),
                              '--height', str(HEIGHT), '--stride', '1')
  assert code == 0, err
  steps = [int(n) for n in re.findall(r', (\d+) steps', stdout)]
  assert len(steps) == 2 and all(1 <= n <= 30 for n in steps), stdout
  reader = imageio.get_reader(out)
  frames = [f for f in reader]
  reader.close()
  assert len(frames) == sum(steps)
  assert frames[0].shape == (HEIGHT, WIDTH, 3)
  assert out.with_suffix('.png').is_file()


def test_video_command_rejects_bad_requests(tiny_run, tmp_path):
  code, _, err = _launch('video', str(tiny_run), '--out',
                         str(tmp_path / 'x.gif'))
  assert code == 2 and 'must end in .mp4' in err
  code, _, err = _launch('video', str(tiny_run), '--out',
                         str(tmp_path / 'x.mp4'), '--width', '100')
  assert code == 2 and 'multiples of 16' in err


def test_flat_manager_policy_commits_to_each_choice_for_switch_time_steps():
  import jax
  import jax.numpy as jnp
  from mjx_scales import hierarchy, rollout
  # The manager picks z = the observation's first entry; the skill acts
  # with 10 z + its first input.
  manager = rollout.stateless(lambda params, obs, key: (
      obs[:, 0].astype(jnp.int32), {}))
  skill = lambda obs, z, key: jnp.array([10.0 * z + obs[0]])
  policy = hierarchy.flat_manager_policy(manager, skill, switch_time=3,
                                         agent_obs_size=1)
  carry = policy.init_carry(jax.random.PRNGKey(0), 2)
  latents, decisions, actions = [], [], []
  for t in range(7):
    obs = jnp.array([[t % 5, 0.5], [4 - t % 5, 0.25]], jnp.float32)
    action, carry, extras = policy.step(None, carry, obs,
                                        jax.random.PRNGKey(t))
    latents.append(np.asarray(extras['latent']))
    decisions.append(np.asarray(extras['decision']))
    actions.append(np.asarray(action[:, 0]))
  # SkillEnv's schedule: a choice at steps 0, 3, 6, held in between.
  np.testing.assert_array_equal(np.asarray(decisions)[:, 0],
                                [1, 0, 0, 1, 0, 0, 1])
  np.testing.assert_array_equal(np.asarray(latents)[:, 0],
                                [0, 0, 0, 3, 3, 3, 1])
  np.testing.assert_array_equal(np.asarray(latents)[:, 1],
                                [4, 4, 4, 1, 1, 1, 3])
  # The skill reads only the agent's part of the observation.
  want = 10.0 * np.asarray(latents)[:, 0] + np.arange(7) % 5
  np.testing.assert_allclose(np.asarray(actions)[:, 0], want)


def test_com_paths_hold_the_last_position_once_an_episode_ends():
  from train.plots import pictures
  # Episode 0 ends after 2 steps (the engine then zeroes its metrics),
  # episode 1 runs all 3.
  played = {'com_x': np.array([[1.0, 5.0], [2.0, 6.0], [0.0, 7.0]]),
            'com_y': np.array([[-1.0, 0.5], [-2.0, 0.6], [0.0, 0.7]]),
            'valid': np.array([[1.0, 1.0], [1.0, 1.0], [0.0, 1.0]])}
  paths = pictures._com_paths(played)  # pylint: disable=protected-access
  np.testing.assert_array_equal(paths[:, 0], [[1, -1], [2, -2], [2, -2]])
  np.testing.assert_array_equal(paths[:, 1], [[5, .5], [6, .6], [7, .7]])
