"""Every registered task: MJX against MuJoCo C, reset-to-task, batching, goals.

Compiling dominates the runtime on CPU. Each distinct model compiles one
float64 `mjx.step` rollout and one float32 reset-plus-steps program, shared
by all tests; a module fixture traces them all first and compiles them on
background threads (XLA releases the GIL) while the tests run, and XLA's
slow optimisation passes are off for the module.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest
from brax.envs.wrappers import training as brax_training
from mujoco import mjx

import envs
from envs import planner as planner_lib

# point_3d..point_5d differ from point_2d and point_6d only in how many
# slide joints they have, and the U-maze and four rooms from the G and
# multi-path mazes (which presets use) only in their wall layout: their
# compiles, four each, run with `-m slow`. So do goalGAIL's block pusher
# and Fetch tasks' (tests/test_envs_manipulation.py runs their experts).
_SLOW = ('point_3d', 'point_4d', 'point_5d', 'point_u_maze',
         'point_four_rooms', 'block_pusher', 'fetch_pick_place',
         'fetch_stack_two')


def _slow_marked(names, slow=_SLOW):
  return [pytest.param(n, marks=pytest.mark.slow) if n in slow else n
          for n in names]


# Skill-pretraining robots have no goals: the goal-task API tests skip them
# (tests/test_skills.py covers them); the MJX against C check does not.
# SNN4HRL's mazes see their goal only through a rangefinder, not as xy in
# the observation (tests/test_swimmer_maze.py covers their goal API).
# GUAPO's peg sees only a noisy estimate of its goal and plays on after
# reaching it (tests/test_guapo.py). HiPPO's Block tasks have walls, not
# goals (tests/test_block_tasks.py).
_GOALLESS = ('swimmer', 'snake', 'swimmer_gather', 'snake_gather',
             'snake_gather_10', 'swimmer_maze0', 'swimmer_maze1',
             'swimmer_maze2', 'swimmer_maze3', 'snake_maze0', 'peg_insertion',
             'low_gear_ant', 'ant_gather', 'block_hopper',
             'block_half_cheetah', 'block_hopper_no_walls',
             'block_half_cheetah_no_walls', 'snake_gather_15',
             'snake_maze0_9')
NAMES = _slow_marked([n for n in envs.ALL_ENVS if n not in _GOALLESS])
# The free Ant is the U-maze Ant without walls (envs/ant.py), whose MJX
# against C check runs by default, from its start and beside walls: the free
# one's float64 compile (the module's slowest set-up) runs with `-m slow`.
# GUAPO's peg has its own check against C, through the hole's contacts
# (tests/test_guapo.py); its float64 compile here runs with `-m slow`, as do
# HiPPO's low-gear Ant's and its Gather's (tests/test_ant_gather.py checks
# the Gather's walls against C with `-m slow`), as do HiPPO's Block tasks'
# (tests/test_block_tasks.py checks them at a wall with `-m slow`).
# The Snake and its Gathers differ from the Swimmer's in link count only,
# and the larger Gather and maze (Fig. A.5) and the wall-less Block planes
# from their defaults only in size or walls. Mazes 1-3 differ from Maze 0
# only in their walls.
C_CHECKED = _slow_marked(envs.ALL_ENVS, _SLOW + (
    'ant_free', 'peg_insertion', 'low_gear_ant', 'ant_gather',
    'block_hopper', 'block_half_cheetah', 'block_hopper_no_walls',
    'block_half_cheetah_no_walls', 'snake', 'snake_gather',
    'snake_gather_10', 'snake_gather_15', 'snake_maze0', 'snake_maze0_9',
    'swimmer_maze1', 'swimmer_maze2', 'swimmer_maze3'))
# Tasks with wall geoms; ant_maze_rc shares ant_u_maze's model.
WALLED = _slow_marked(('point_u_maze', 'point_g_maze', 'point_multi_path_maze',
                       'point_four_rooms', 'ant_u_maze'))
NUM_STEPS = 100
HOLD = 10  # random controls are held for HOLD steps so the agents travel
BATCH = 4
ROLLOUT = 3


# -- the compiled programs ---------------------------------------------------


def _mjx_rollout(model: mjx.Model, data: mjx.Data, ctrls: jax.Array):
  """[T, nq] qpos after each of T `mjx.step`s with ctrls [T, nu]."""

  def body(d, u):
    d = mjx.step(model, d.replace(ctrl=u))
    return d, d.qpos

  return jax.lax.scan(body, data, ctrls)[1]


def _task_runner(env):
  """(keys [B], tasks [B], actions [T, B, A]) -> (s0, f(s0) [B, G], traj)."""

  def run(keys, tasks, actions):
    s0 = jax.vmap(env.reset)(keys, tasks)
    achieved = jax.vmap(env.achieved_goal)(s0.pipeline_state)

    def body(s, a):
      s = jax.vmap(env.step)(s, a)
      return s, (s.obs, s.pipeline_state.qpos, s.reward, s.done,
                 s.info['success'])

    return s0, achieved, jax.lax.scan(body, s0, actions)[1]

  return run


def _model_key(env) -> tuple:
  return env.mjcf(), env.config.sim_dt


def _physics_key(env) -> tuple:
  """Envs equal up to their task distribution share the reset/step program."""
  cfg = env.config
  fields = {f: None for f in ('episode_length', 'fixed_goal')
            if hasattr(cfg, f)}
  return type(env), env.mjcf(), dataclasses.replace(cfg, **fields)


class _Programs:
  """Traces programs up front and compiles them on worker threads.

  A program not traced up front (its test was not selected) is compiled on
  first use.
  """

  def __init__(self):
    self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=2)
    self._f64, self._f32, self._brax = {}, {}, None

  def start(self, f64_names, f32_names, brax: bool) -> None:
    prev = jax.config.read('jax_enable_x64')
    jax.config.update('jax_enable_x64', True)
    try:
      for name in f64_names:
        self._submit_f64(envs.make(name))
    finally:
      jax.config.update('jax_enable_x64', prev)
    for name in f32_names:
      self._submit_f32(_env(name))
    if brax:
      self._submit_brax()

  def _submit_f64(self, env) -> None:
    if _model_key(env) in self._f64:
      return
    ctrls = jax.ShapeDtypeStruct((NUM_STEPS, env.mj_model.nu), jp.float64)
    lowered = jax.jit(_mjx_rollout).lower(
        env.mjx_model, mjx.make_data(env.mjx_model), ctrls)
    self._f64[_model_key(env)] = self._pool.submit(lowered.compile)

  def _submit_f32(self, env) -> None:
    if _physics_key(env) in self._f32:
      return
    keys = jax.ShapeDtypeStruct((BATCH, 2), jp.uint32)
    tasks = jax.eval_shape(functools.partial(_default_tasks, env),
                           jax.random.PRNGKey(0))
    actions = jax.ShapeDtypeStruct((ROLLOUT, BATCH, env.action_size),
                                   jp.float32)
    lowered = jax.jit(_task_runner(env)).lower(keys, tasks, actions)
    self._f32[_physics_key(env)] = self._pool.submit(lowered.compile)

  def _submit_brax(self) -> None:
    env = _brax_env()
    keys = jax.ShapeDtypeStruct((BATCH, 2), jp.uint32)
    state = jax.eval_shape(env.reset, keys)
    action = jax.ShapeDtypeStruct((BATCH, env.action_size), jp.float32)
    self._brax = (
        self._pool.submit(jax.jit(env.reset).lower(keys).compile),
        self._pool.submit(jax.jit(env.step).lower(state, action).compile))

  def f64(self, env):
    """The float64 rollout of env's model; call with x64 on."""
    self._submit_f64(env)
    return self._f64[_model_key(env)].result()

  def f32(self, env):
    self._submit_f32(env)
    return self._f32[_physics_key(env)].result()

  def brax(self):
    if self._brax is None:
      self._submit_brax()
    return tuple(f.result() for f in self._brax)

  def close(self) -> None:
    self._pool.shutdown(cancel_futures=True)


_PROGRAMS = _Programs()


@pytest.fixture(scope='module', autouse=True)
def _compile_all(request, module_fast_compile):
  items = [i for i in request.node.listchain()[0].items if i.module is request.module]
  def names(prefix=''):
    return sorted({i.callspec.params['name'] for i in items
                   if hasattr(i, 'callspec') and 'name' in i.callspec.params
                   and i.originalname.startswith(prefix)})

  _PROGRAMS.start(names('test_mjx_matches_mujoco_c'), names(),
                  any('brax' in i.name for i in items))
  yield
  _PROGRAMS.close()


@functools.cache
def _env(name: str) -> envs.MjxTaskEnv:
  return envs.make(name)


def _default_tasks(env, key) -> envs.Task:
  return jax.vmap(env.sample_task)(jax.random.split(key, BATCH))


# -- MJX against MuJoCo C ----------------------------------------------------


def _c_rollout(m: mujoco.MjModel, qpos, qvel, ctrls):
  """([T, nq] qpos after each `mj_step`, number of steps touching a wall)."""
  d = mujoco.MjData(m)
  d.qpos[:], d.qvel[:] = qpos, qvel
  wall = np.array([(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or '')
                   .startswith('wall') for g in range(m.ngeom)])
  out, wall_steps = np.empty((len(ctrls), m.nq)), 0
  for t, u in enumerate(ctrls):
    d.ctrl[:] = u
    mujoco.mj_step(m, d)
    out[t] = d.qpos
    pairs = np.array([[c.geom1, c.geom2] for c in d.contact[:d.ncon]], int)
    wall_steps += bool(d.ncon) and bool(wall[pairs].any())
  return out, wall_steps


def _random_ctrls(m: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
  lo, hi = m.actuator_ctrlrange.T
  u = rng.uniform(lo, hi, size=(NUM_STEPS // HOLD, m.nu))
  return np.repeat(u, HOLD, axis=0)


def _qpos_error(env, qpos, rng) -> tuple[float, int]:
  """Max |qpos_mjx - qpos_c| over NUM_STEPS steps from qpos, random qvel."""
  m = env.mj_model
  qpos = np.asarray(qpos, np.float64)
  qvel = rng.normal(size=m.nv)
  ctrls = _random_ctrls(m, rng)
  want, wall_steps = _c_rollout(m, qpos, qvel, ctrls)
  data = mjx.make_data(env.mjx_model).replace(qpos=jp.asarray(qpos),
                                              qvel=jp.asarray(qvel))
  assert data.qpos.dtype == jp.float64
  rollout = _PROGRAMS.f64(env)
  got = np.asarray(rollout(env.mjx_model, data, jp.asarray(ctrls)))
  return float(np.abs(got - want).max()), wall_steps


@pytest.mark.parametrize('name', C_CHECKED)
def test_mjx_matches_mujoco_c(name, x64):
  """From the task's default start, with random velocity and controls."""
  del x64
  env = envs.make(name)  # built under x64: a float64 MJX model
  rng = np.random.default_rng(0)
  qpos, _ = env.sample_start(jax.random.PRNGKey(0))
  err, _ = _qpos_error(env, qpos, rng)
  print(f'{name}: max |qpos_mjx - qpos_c| over {NUM_STEPS} steps = {err:.2e}')
  assert err <= 1e-6


@pytest.mark.parametrize('name', WALLED)
def test_mjx_matches_mujoco_c_against_walls(name, x64):
  """From random feasible starts, which put the agent beside walls.

  Caveat (measured, not hit by these starts): MJX's sphere-box edge contact
  finds its closest point with `closest_segment_point`, which divides by
  |edge|^2 + 1e-6, so a contact on a vertical wall corner gets a normal off
  by ~1e-7. The Ant's chaotic gait amplifies that: 3 of 16 Ant U-maze starts
  that touched the inner block's corner ended 6e-7, 1e-6 and 3e-6 apart after
  100 steps; with the epsilon patched out the same runs agree to 1e-13. The
  points' slide joints do not feel the normal's z error.
  """
  del x64
  env = envs.make(name)
  errs, wall_steps = [], 0
  for seed in range(3):
    rng = np.random.default_rng(seed)
    qpos = env.sample_feasible_starts(jax.random.PRNGKey(seed), 1)[0]
    err, touched = _qpos_error(env, qpos, rng)
    errs.append(err)
    wall_steps += touched
  print(f'{name} (walls): max |dqpos| per start {np.array(errs)}, '
        f'{wall_steps} steps in wall contact')
  assert wall_steps > 0
  assert max(errs) <= 1e-6


# -- float32 env API ---------------------------------------------------------


def _samples(env, key):
  """Everything the tests draw from the task helpers, as one program."""
  keys = jax.random.split(key, 8)
  tasks = _default_tasks(env, keys[0])
  moving = tasks.replace(
      goal=env.sample_goals(keys[1], BATCH),
      qvel=0.5 * jax.random.normal(keys[2], tasks.qvel.shape))
  goals = env.sample_goals(keys[3], 256)
  out = {'default': tasks, 'moving': moving, 'resting': tasks,
         'goals': goals, 'goals_ok': env.is_feasible_goal(goals),
         'evals_ok': env.is_feasible_goal(jp.asarray(env.eval_goals()))}
  if hasattr(env, 'sample_feasible_starts'):
    starts = env.sample_feasible_starts(keys[4], 64)
    out.update(starts=starts, starts_ok=env.is_feasible_goal(starts[:, :2]))
    for k in ('moving', 'resting'):  # starts beside walls, not the origin
      out[k] = out[k].replace(qpos=starts[:BATCH])
  return out


@functools.cache
def _api(name: str) -> dict:
  """Runs task `name` through its jitted reset + steps program, three ways.

  Returns numpy results for the tests below; cached so that each task pays
  for one compile.
  """
  env = _env(name)
  run = _PROGRAMS.f32(env)
  samples = jax.device_get(jax.jit(functools.partial(_samples, env))(
      jax.random.PRNGKey(1)))
  keys = jax.random.split(jax.random.PRNGKey(0), BATCH)
  zeros = jp.zeros((ROLLOUT, BATCH, env.action_size))
  out = dict(samples, obs_size=env.observation_size)

  # Reset to given tasks (moving starts, sampled goals).
  s0, _, _ = run(keys, samples['moving'], zeros)
  out['reset'] = jax.device_get((s0.pipeline_state.qpos,
                                 s0.pipeline_state.qvel, s0.info['task'].goal,
                                 s0.obs))

  # The default task distribution, random actions.
  actions = jax.random.uniform(jax.random.PRNGKey(3), zeros.shape,
                               minval=-1.0, maxval=1.0)
  s0, _, traj = run(keys, samples['default'], actions)
  out['random'] = jax.device_get((s0.obs, traj))

  # At rest, with the goal where the agent already is.
  tasks = samples['resting']
  _, achieved, _ = run(keys, tasks, zeros)
  out['on_goal'] = jax.device_get(run(keys, tasks.replace(goal=achieved),
                                      zeros)[2])
  return out


def _contains(vec: np.ndarray, part: np.ndarray) -> bool:
  n = len(part)
  return any(np.array_equal(vec[i:i + n], part)
             for i in range(len(vec) - n + 1))


@pytest.mark.parametrize('name', NAMES)
def test_reset_to_task(name):
  api = _api(name)
  tasks = api['moving']
  qpos, qvel, goal, obs = api['reset']
  np.testing.assert_array_equal(qpos, tasks.qpos)
  np.testing.assert_array_equal(qvel, tasks.qvel)
  np.testing.assert_array_equal(goal, tasks.goal)
  assert np.abs(tasks.qvel).max() > 0  # a moving start, not a default one
  for o, g in zip(obs, tasks.goal):
    assert _contains(o, g)


@pytest.mark.parametrize('name', NAMES)
def test_vmapped_rollout_is_finite(name):
  api = _api(name)
  obs0, (obs, qpos, reward, done, success) = api['random']
  assert obs0.shape == (BATCH, api['obs_size'])
  assert obs.shape == (ROLLOUT, BATCH, api['obs_size'])
  for x in (obs0, obs, qpos, reward, done, success):
    assert np.isfinite(x).all()


@pytest.mark.parametrize('name', NAMES)
def test_goal_helpers(name):
  env, api = _env(name), _api(name)
  low, high = env.goal_bounds()
  goals = api['goals']
  assert goals.shape == (256, env.goal_size)
  assert api['goals_ok'].all() and ((goals >= low) & (goals <= high)).all()
  assert env.eval_goals().shape[1] == env.goal_size and api['evals_ok'].all()
  if 'starts' in api:
    assert api['starts'].shape == (64, env.mj_model.nq)
    assert api['starts_ok'].all()

  # Started on its goal, the agent succeeds at once and the episode ends.
  _, _, reward, done, success = api['on_goal']
  np.testing.assert_array_equal(success[0], 1.0)
  np.testing.assert_array_equal(done[0], 1.0)
  np.testing.assert_array_equal(reward[0], 1.0)


def test_fixed_goals_and_shared_models():
  assert _env('ant_maze_rc').mjcf() == _env('ant_u_maze').mjcf()
  np.testing.assert_array_equal(_env('ant_maze_rc').default_goal(), [0., 4.])
  np.testing.assert_array_equal(_env('point_g_maze').default_goal(), [4., 4.])


@pytest.mark.parametrize('name,frm', [
    ('point_multi_path_maze', 'start'),  # Goal GAN: the start to every goal
    ('point_u_maze', 'start')])
def test_every_free_cell_is_within_an_episode_of_travel(name, frm):
  """At full speed an episode covers the longest cell-to-cell path (plus a
  cell, for where in a cell it begins) with room for turns and noise: a
  target the horizon cannot reach would cap the task's metric."""
  env = _env(name)
  where = env.default_goal() if frm == 'goal' else (0.0, 0.0)
  lengths = env.maze.path_lengths(np.asarray(where))
  longest = np.max(lengths[np.isfinite(lengths)]) + env.maze.scale
  c = env.config
  reach = c.episode_length * c.ctrl_dt * c.max_speed
  assert longest <= 0.75 * reach, (longest, reach)


def test_accelerating_point_is_a_double_integrator():
  """The G maze's point (A.3): a full action for 0.2 s from rest in open
  space gives 5 m/s^2 x 0.2 s = 1 m/s, and the speed is kept once the
  action stops (no damping)."""
  env = _env('point_g_maze')
  start = jp.asarray([[4.0, 4.0]])  # the goal cell's centre, walls 1 m off
  state = jax.jit(env.reset)(jax.random.PRNGKey(0),
                             jax.tree.map(lambda x: x[0],
                                          env.make_start_tasks(start)))
  step = jax.jit(env.step)
  for _ in range(10):
    state = step(state, jp.asarray([-1.0, 0.0]))
  np.testing.assert_allclose(state.obs[2:4], [-1.0, 0.0], atol=1e-5)
  for _ in range(5):
    state = step(state, jp.zeros(2))
  np.testing.assert_allclose(state.obs[2:4], [-1.0, 0.0], atol=1e-5)


def test_g_maze_point_reaches_the_goal_from_rho0_within_its_horizon():
  """A planner-following controller that brakes at every cell centre
  reaches s_g from most of rho_0 in 500 steps: the task's metric is not
  capped by the point's dynamics (it read 0.918 on 500 starts)."""
  env = _env('point_g_maze')
  plan = planner_lib.MazePlanner(env.maze, max_step=1.0)
  goal, accel = env.default_goal(), env.config.max_accel
  tasks = env.make_start_tasks(jp.asarray(env.rho0_starts(500))[:100])

  def control(obs):
    to_next = plan.waypoint(obs[:2], goal) - obs[:2]
    dist = jp.linalg.norm(to_next) + 1e-6
    # The speed from which half the acceleration stops at the waypoint.
    v_want = to_next / dist * jp.minimum(5.0, jp.sqrt(accel * dist))
    return jp.clip(3.0 * (v_want - obs[2:4]) / accel, -1.0, 1.0)

  def reached(task):
    def body(state, _):
      state = env.step(state, control(state.obs))
      return state, state.info['success']
    _, success = jax.lax.scan(body, env.reset(jax.random.PRNGKey(0), task),
                              None, length=env.config.episode_length)
    return jp.max(success)

  assert float(jp.mean(jax.jit(jax.vmap(reached))(tasks))) >= 0.85


def _brax_env():
  return brax_training.wrap(_env('point_2d'), episode_length=3,
                            action_repeat=1)


def test_brax_training_wrappers():
  """Brax's episode + vmap + auto-reset stack drives a task env."""
  env = _brax_env()
  reset, step = _PROGRAMS.brax()
  state = reset(jax.random.split(jax.random.PRNGKey(8), BATCH))
  first_qpos = np.asarray(state.pipeline_state.qpos)
  action = 0.5 * jp.ones((BATCH, env.action_size))
  for t in range(1, 5):
    state = step(state, action)
    assert state.obs.shape == (BATCH, env.observation_size)
    assert np.isfinite(np.asarray(state.obs)).all()
    if t == 3:  # truncated, and reset to the cached first state
      np.testing.assert_array_equal(state.done, 1.0)
      np.testing.assert_array_equal(state.pipeline_state.qpos, first_qpos)
  np.testing.assert_array_equal(state.info['steps'], 1.0)


def test_an_unknown_task_names_the_known_ones():
  with pytest.raises(KeyError, match='unknown task .point_9d.; known tasks: '
                     '.*point_g_maze'):
    envs.make('point_9d')
