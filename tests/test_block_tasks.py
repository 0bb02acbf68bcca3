"""Block Hopper and Block Half-Cheetah (envs/blocks.py): walls, observation,
reward, termination.

The envs step with their default physics (MuJoCo C on a CPU host, which
tests/test_physics_backends.py checks against MJX for every registered
task), so each program here compiles in seconds.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest
from brax.envs.wrappers import training as brax_training

import envs
from envs import blocks

NAMES = ('block_hopper', 'block_half_cheetah')


@functools.cache
def _env(name: str):
  return envs.make(name)


def _task(env, heights, x: float, z_lift: float = 0.0, pitch: float = 0.0,
          vx: float = 0.0) -> blocks.BlockTask:
  """The rest pose with the torso at `x`, raised by `z_lift`, pitched by
  `pitch`, moving at `vx`."""
  qpos = np.asarray(env.mj_model.qpos0, np.float32).copy()
  qpos[:3] = x, qpos[1] + z_lift, pitch
  qvel = np.zeros((env.mj_model.nv,), np.float32)
  qvel[0] = vx
  return blocks.BlockTask(goal=np.zeros((0,), np.float32), qpos=qpos,
                          qvel=qvel,
                          wall_heights=np.asarray(heights, np.float32))


def _stack(tasks):
  return jax.tree.map(lambda *a: np.stack(a), *tasks)


def _hand_walls(env, heights, x: float) -> np.ndarray:
  """[8] the next and previous walls' height, length, x, x - torso x."""
  cfg = env.config
  passed = int(np.sum(env.wall_x <= x))

  def wall(k):
    centre = cfg.first_wall + cfg.wall_spacing * k
    h = heights[k] if 0 <= k < cfg.num_walls else 0.0
    return [h, cfg.wall_length, centre, centre - x]

  return np.array(wall(passed) + wall(passed - 1))


def _xs(env) -> tuple[float, ...]:
  """Torso x of the rows of `_placed`: at the start, on wall 0's centre,
  between walls 1 and 2, past the last wall."""
  f, s = env.config.first_wall, env.config.wall_spacing
  return (0.0, f, f + 1.5 * s, 1000.0)


@functools.cache
def _placed(name: str):
  """Reset rows at the torso xs of `_xs` with fixed heights (the state after
  reset's forward pass)."""
  env = _env(name)
  heights = np.linspace(0.12, 0.28, env.config.num_walls)
  xs = _xs(env)
  tasks = _stack([_task(env, heights, x) for x in xs])
  keys = jax.random.split(jax.random.PRNGKey(0), len(xs))
  state = jax.device_get(jax.jit(jax.vmap(env.reset))(keys, tasks))
  return env, heights, state


@pytest.mark.parametrize('name,agent_size', [('block_hopper', 14),
                                             ('block_half_cheetah', 20)])
def test_registered_sizes_and_horizon(name, agent_size):
  env = _env(name)
  assert env.config.episode_length == 1000  # A.2
  assert env.agent_obs_size == agent_size  # A.2's robot observation
  assert env.observation_size == agent_size + 8
  assert env.action_size == {'block_hopper': 3, 'block_half_cheetah': 6}[name]
  assert env.mj_model.nmocap == 2


@pytest.mark.parametrize('name', NAMES)
def test_observation_against_hand_computation(name):
  env, heights, state = _placed(name)
  obs, data = state.obs, state.pipeline_state
  n = env.agent_obs_size
  for row, x in enumerate(_xs(env)):
    qpos, qvel = data.qpos[row], data.qvel[row]
    assert qpos[0] == pytest.approx(x)
    np.testing.assert_allclose(obs[row, n:], _hand_walls(env, heights, x),
                               rtol=1e-6, atol=1e-5)
    # The robot's part: qpos[1:], qvel, then the whole robot's CoM.
    nq = env.mj_model.nq
    np.testing.assert_allclose(obs[row, :nq - 1], qpos[1:], atol=1e-6)
    np.testing.assert_allclose(obs[row, nq - 1:n - 3], qvel, atol=1e-6)
    masses = env.mj_model.body_mass[:, None]
    com = np.sum(masses * data.xipos[row], 0) / masses.sum()
    np.testing.assert_allclose(obs[row, n - 3:n], com, atol=1e-5)
  # At the start the previous wall is the empty one before wall 0; on a
  # wall's centre that wall counts as passed; past the last, the next is
  # empty.
  assert obs[0, n + 4] == 0.0 and obs[0, n] == pytest.approx(heights[0])
  assert obs[1, n + 4] == pytest.approx(heights[0])
  assert obs[3, n] == 0.0
  assert obs[3, n + 4] == pytest.approx(heights[-1])


@pytest.mark.parametrize('name', NAMES)
def test_mocap_walls_stand_at_the_previous_and_next_wall(name):
  env, heights, state = _placed(name)
  data, cfg = state.pipeline_state, env.config
  full = cfg.wall_height_range[1]
  row = 2  # between walls 1 and 2
  for k in (1, 2):
    slot = k % 2
    centre = cfg.first_wall + cfg.wall_spacing * k
    np.testing.assert_allclose(data.mocap_pos[row, slot],
                               [centre, 0.0, heights[k] - 0.5 * full],
                               atol=1e-6)
    # The box's top, after reset's forward pass, is the wall's height.
    geom = env.mj_model.geom(f'wall{slot}').id
    top = data.geom_xpos[row, geom, 2] + env.mj_model.geom_size[geom, 2]
    assert top == pytest.approx(heights[k], abs=1e-6)
  # Walls that do not exist are buried.
  assert (data.mocap_pos[0, 1, 2] + 0.5 * full) < 0  # wall -1
  assert (data.mocap_pos[3, :, 2] + 0.5 * full < 0).sum() == 1  # past last


@pytest.mark.parametrize('name', NAMES)
def test_walls_differ_across_envs_and_episodes(name):
  env = _env(name)
  low, high = env.config.wall_height_range
  reset = jax.jit(jax.vmap(env.reset))
  keys = jax.random.split(jax.random.PRNGKey(1), 4)
  a = jax.device_get(reset(keys))
  b = jax.device_get(reset(keys.at[:2].set(jax.random.split(
      jax.random.PRNGKey(2), 2))))
  walls = a.info['task'].wall_heights
  assert walls.shape == (4, env.config.num_walls)
  assert (walls >= low).all() and (walls <= high).all()
  assert len({w.tobytes() for w in walls}) == 4  # every env its own
  np.testing.assert_array_equal(b.info['task'].wall_heights[2:], walls[2:])
  assert not np.isin(b.info['task'].wall_heights[:2], walls).any()
  # Each env's physical walls are its own draw.
  full = env.config.wall_height_range[1]
  np.testing.assert_allclose(a.pipeline_state.mocap_pos[:, 0, 2],
                             walls[:, 0] - 0.5 * full, atol=1e-6)


def _teleported(env, task, xs):
  """Rewards, obs and mocap poses of zero-action steps, each after the
  torso is moved to the next x of `xs` (high above the walls)."""

  def run(key, task, xs):
    state = env.reset(key, task)

    def body(s, x):
      data = s.pipeline_state
      # At rest, so that the robot barely falls during the step.
      s = s.replace(pipeline_state=data.replace(
          qpos=data.qpos.at[0].set(x), qvel=jp.zeros_like(data.qvel)))
      s = env.step(s, jp.zeros(env.action_size))
      return s, (s.reward, s.obs, s.pipeline_state.qpos[0],
                 s.pipeline_state.mocap_pos,
                 env.walls_cleared(s.pipeline_state),
                 s.metrics['walls'])

    return jax.lax.scan(body, state, xs)[1]

  return jax.device_get(jax.jit(run)(jax.random.PRNGKey(0), task,
                                     jp.asarray(xs, jp.float32)))


@pytest.mark.parametrize('name', NAMES)
def test_reward_fires_once_per_wall_cleared(name):
  env = _env(name)
  heights = np.full(env.config.num_walls, 0.2)
  # Walls at 3, 6, 9, ... (Hopper) or 4, 8, 12, ... (Cheetah).
  s, f = env.config.wall_spacing, env.config.first_wall
  xs = [f - 0.1, f + 0.1, f - 0.1, f + 0.1, f + 0.2, f + s + 0.1,
        f + s - 0.1, f + s + 0.1, f + 3 * s + 0.1, f + 2 * s + 0.1]
  want = [0, 1, 0, 0, 0, 1, 0, 0, 2, 0]
  reward, obs, x, mocap, cleared, metric = _teleported(
      env, _task(env, heights, f - 1.0, z_lift=1.0), xs)
  np.testing.assert_array_equal(reward, want)
  np.testing.assert_array_equal(metric, want)
  np.testing.assert_array_equal(cleared, np.cumsum(want))
  n = env.agent_obs_size
  full = env.config.wall_height_range[1]
  for t in range(len(xs)):
    assert abs(x[t] - xs[t]) < 0.02  # a step barely moves the torso
    np.testing.assert_allclose(obs[t, n:], _hand_walls(env, heights, x[t]),
                               atol=1e-5)
    # The slots hold the previous and next walls after every step.
    passed = int(np.sum(env.wall_x <= x[t]))
    for k in (passed - 1, passed):
      if 0 <= k < env.config.num_walls:
        np.testing.assert_allclose(
            mocap[t, k % 2], [f + s * k, 0.0, 0.2 - 0.5 * full], atol=1e-6)


def test_walls_stop_the_hopper():
  env = _env('block_hopper')
  cfg = env.config
  heights = np.full(cfg.num_walls, cfg.wall_height_range[1])
  # Standing 0.4 m before wall 0's face, sliding at it at 3 m/s.
  task = _task(env, heights, cfg.first_wall - 0.5 * cfg.wall_length - 0.4,
               vx=3.0)

  def run(key, task):
    state = env.reset(key, task)

    def body(s, _):
      s = env.step(s, jp.zeros(env.action_size))
      return s, (s.pipeline_state.geom_xpos, s.pipeline_state.qpos)

    return jax.lax.scan(body, state, None, length=60)[1]

  xpos, qpos = jax.device_get(jax.jit(run)(jax.random.PRNGKey(0), task))
  model = env.mj_model
  spheres = np.array([g for g in range(model.ngeom)
                      if model.geom_contype[g] & 2])
  radius = model.geom_size[spheres, 0]
  full = cfg.wall_height_range[1]
  centre = np.array([cfg.first_wall, 0.0, 0.5 * full])
  half = np.array([0.5 * cfg.wall_length, 1.0, 0.5 * full])
  # Each sphere's distance to the wall box (0 inside), minus its radius.
  outside = np.maximum(np.abs(xpos[:, spheres] - centre) - half, 0.0)
  gap = np.linalg.norm(outside, axis=-1) - radius
  # The hopper hits the wall (its foot) and topples over it: the torso
  # passes wall 0, no sphere passes through it. Gym's soft contacts (solimp
  # 0.8) let a sphere in by about 2 cm.
  assert gap.min() > -0.03
  assert (gap.min(axis=1) < 0.0).sum() >= 5  # touching for 5+ steps
  assert qpos[-1, 0] > cfg.first_wall
  foot = [i for i, g in enumerate(spheres)
          if model.geom(g).name.startswith('foot')]
  assert xpos[:, spheres[foot], 0].max() < cfg.first_wall


@pytest.mark.parametrize('name,fails', [('block_hopper', True),
                                        ('block_half_cheetah', False)])
def test_unhealthy_termination(name, fails):
  env = _env(name)
  heights = np.full(env.config.num_walls, 0.2)
  tasks = [_task(env, heights, 0.0),
           _task(env, heights, 0.0, z_lift=-0.8),  # torso low
           _task(env, heights, 0.0, pitch=0.3)]
  keys = jax.random.split(jax.random.PRNGKey(0), 3)

  def run(keys, tasks):
    state = jax.vmap(env.reset)(keys, tasks)
    return jax.vmap(env.step)(state, jp.zeros((3, env.action_size))).done

  done = np.asarray(jax.jit(run)(keys, _stack(tasks)))
  np.testing.assert_array_equal(done, [0.0, float(fails), float(fails)])


# -- MJX against MuJoCo C at a wall (float64; compiling MJX takes minutes) --


def _wall_contact_steps(env, task, actions) -> int:
  """Control steps of a plain mj_step loop from `task` that end touching a
  wall (the walls where reset puts them)."""
  m = env.mj_model
  d = mujoco.MjData(m)
  d.qpos[:], d.qvel[:] = task.qpos, task.qvel
  d.mocap_pos[:] = np.asarray(env.wall_mocap(task, env.walls_behind(
      task.qpos[0])))
  walls = {m.geom('wall0').id, m.geom('wall1').id}
  touching = 0
  for a in np.asarray(actions):
    d.ctrl[:] = a
    mujoco.mj_step(m, d, env.config.n_substeps)
    touching += any(c.geom1 in walls or c.geom2 in walls
                    for c in d.contact[:d.ncon])
  return touching


@pytest.mark.slow
@pytest.mark.parametrize('name', NAMES)
def test_mjx_matches_mujoco_c_at_a_wall(name, x64):
  """The robot running into wall 0 (the tallest) under random held
  controls, and a teleport over it: 100 steps, qpos within 1e-6."""
  del x64
  from envs import mjx_import  # pylint: disable=g-import-not-at-top
  steps, hold = 100, 10
  results = []
  with mjx_import.unbiased_segment_points():
    for physics in ('c', 'mjx'):
      env = envs.make(name, physics=physics)
      cfg = env.config
      heights = np.full(cfg.num_walls, cfg.wall_height_range[1])
      task = _task(env, heights, cfg.first_wall - 1.0, vx=4.0)
      task = jax.tree.map(lambda a: jp.asarray(a, jp.float64), task)
      actions = jp.repeat(jax.random.uniform(
          jax.random.PRNGKey(4), (steps // hold, env.action_size),
          minval=-1.0, maxval=1.0), hold, axis=0)

      def run(key, task, actions, env=env):
        state = env.reset(key, task)

        def body(s, a):
          s = jax.tree.map(lambda new, old: new.astype(old.dtype),
                           env.step(s, a), s)
          return s, (s.pipeline_state.qpos, s.obs, s.reward)

        return jax.lax.scan(body, state, actions)[1]

      results.append(jax.device_get(jax.jit(run)(jax.random.PRNGKey(3),
                                                 task, actions)))
  (qpos_c, obs_c, reward_c), (qpos_m, obs_m, reward_m) = results
  assert _wall_contact_steps(env, task, actions) >= 5
  assert qpos_c.dtype == np.float64
  err = np.abs(qpos_c - qpos_m).max()
  print(f'{name}: max |qpos_c - qpos_mjx| at the wall = {err:.2e}')
  assert err <= 1e-6
  np.testing.assert_allclose(obs_c, obs_m, rtol=1e-6, atol=1e-6)
  np.testing.assert_array_equal(reward_c, reward_m)


def test_brax_auto_reset_restores_the_count():
  """Under Brax's wrappers a finished episode restarts from its first
  state, walls cleared included: wall 0 pays again."""
  env = _env('block_hopper')
  f = env.config.first_wall
  wrapped = brax_training.wrap(env, episode_length=env.config.episode_length)
  task = _stack([_task(env, np.full(env.config.num_walls, 0.2), f - 0.1,
                       z_lift=1.0)])

  def run(keys, tasks):
    # The wrappers' reset draws its own task; start from the chosen one.
    state = wrapped.reset(keys)
    first = jax.vmap(env.reset)(keys, tasks)
    info = dict(state.info, task=first.info['task'],
                first_pipeline_state=first.pipeline_state,
                first_obs=first.obs)
    state = state.replace(pipeline_state=first.pipeline_state,
                          obs=first.obs, info=info)

    def step(s, x, pitch):
      data = s.pipeline_state
      qpos = data.qpos.at[:, 0].set(x).at[:, 2].set(pitch)
      s = s.replace(pipeline_state=data.replace(
          qpos=qpos, qvel=jp.zeros_like(data.qvel)))
      s = wrapped.step(s, jp.zeros((1, env.action_size)))
      return s, (s.reward[0], s.done[0],
                 env.walls_cleared(jax.tree.map(lambda a: a[0],
                                                s.pipeline_state)))

    out = []
    # Over wall 0; then pitched over (unhealthy: the episode ends and the
    # first state comes back); then over wall 0 again.
    for x, pitch in ((f + 0.1, 0.0), (f + 0.1, 1.0), (f + 0.1, 0.0)):
      state, o = step(state, x, pitch)
      out.append(o)
    return out

  keys = jax.random.split(jax.random.PRNGKey(0), 1)
  (r0, d0, c0), (r1, d1, c1), (r2, d2, c2) = jax.device_get(
      jax.jit(run)(keys, task))
  assert (r0, d0, c0) == (1.0, 0.0, 1)
  assert d1 == 1.0 and c1 == 0  # restored with the first state
  assert (r2, d2, c2) == (1.0, 0.0, 1)


@pytest.mark.parametrize('name', NAMES)
def test_walls_are_placed_beyond_the_robots_reach(name):
  """No collision sphere gets `reach` from the torso along x, in any pose
  within the joint ranges and any pitch: the walls re-placed a spacing
  away are out of reach."""
  env = _env(name)
  m = env.mj_model
  d = mujoco.MjData(m)
  rng = np.random.default_rng(0)
  spheres = np.array([g for g in range(m.ngeom) if m.geom_contype[g] & 2])
  low, high = m.jnt_range[3:].T
  far = 0.0
  for _ in range(2000):
    d.qpos[:] = 0.0
    d.qpos[2] = rng.uniform(-np.pi, np.pi)
    # Joints at random, often at their limits (the longest reach).
    d.qpos[3:] = np.clip(rng.uniform(low - 0.3 * (high - low),
                                     high + 0.3 * (high - low)), low, high)
    mujoco.mj_kinematics(m, d)
    far = max(far, np.max(np.abs(d.geom_xpos[spheres, 0])
                          + m.geom_size[spheres, 0]))
  assert far < env.reach
  assert far > 0.8 * env.reach  # the bound is not loose
  print(f'{name}: reach {far:.3f} m, bound {env.reach} m')


@pytest.mark.parametrize('name', NAMES)
def test_the_wall_less_planes_bury_every_wall(name):
  # Fig. 2.12's DIAYN pretraining: "an environment without any walls".
  env = envs.make(f'{name}_no_walls')
  assert not env.config.walls and envs.make(name).config.walls
  heights = env.sample_task(jax.random.PRNGKey(0)).wall_heights
  np.testing.assert_array_equal(heights, np.zeros(env.config.num_walls))
  assert float(jp.min(envs.make(name).sample_task(
      jax.random.PRNGKey(0)).wall_heights)) > 0
  state = jax.jit(env.reset)(jax.random.PRNGKey(1))
  full = env.config.wall_height_range[1]
  # Both mocap boxes' tops are below the floor.
  assert (np.asarray(state.pipeline_state.mocap_pos[:, 2]) + 0.5 * full
          < 0).all()
  assert env.agent_obs_size == envs.make(name).agent_obs_size
