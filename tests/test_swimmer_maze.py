"""SNN4HRL's mazes (envs/swimmer_maze.py): layouts, goal cell, rangefinders,
walls, MJX against MuJoCo C.

Compiling dominates on CPU, so the float32 tests share one jitted program
(reset four hand-built starts of Maze 0, then STEPS steps) and its results,
computed once per module.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest

import envs
from envs import base, maze as maze_lib

import wall_contacts

NAME = 'swimmer_maze0'
MAZES = ('swimmer_maze0', 'swimmer_maze1', 'swimmer_maze2', 'swimmer_maze3')
STEPS = 200  # 10 s of random swimming
HOLD = 10  # random controls are held for HOLD steps
NUM_STEPS = 100  # MJX against C
RADIUS = 0.1  # the links' and wall spheres' radius
# The float32 programs step 10 x 5 ms per control step, not 50 x 1 ms: five
# times less to run, and the contacts stay stiff (MuJoCo's time constant
# 0.02 s is twice 5 ms). MJX against C runs the registered 1 ms.
SIM_DT = 0.005


@functools.cache
def _env(name: str = NAME):
  return envs.make(name, sim_dt=SIM_DT)


def _root(com, heading, links=3):
  """qpos[:3] that puts the straight chain's CoM at `com`, turned."""
  # The heading hinge turns the chain about the torso's centre, which sits
  # (links - 1) / 2 ahead of the CoM and of the root.
  ahead = 0.5 * (links - 1)
  centre = np.asarray(com) + ahead * np.array([np.cos(heading),
                                               np.sin(heading)])
  return [centre[0] - ahead, centre[1], heading]


def _head_at(tip, heading, links=3):
  """qpos[:3] that puts the straight chain's head tip (cap included) at tip."""
  back = 0.5 * links + RADIUS  # tip to CoM
  return _root(np.asarray(tip) - back * np.array([np.cos(heading),
                                                  np.sin(heading)]), heading,
               links)


def _at_the_corner(s, links=3):
  """(qpos[:3], push velocity): the head cap's centre 3 cm east of the inner
  block's convex corner (1.5 s, s / 2), 1 cm inside the cap radius below its
  south face, the torso tilted up into it. MJX's capsule-box collider takes
  the face's normal there and MuJoCo C the edge's (4e-4 apart in 100 steps)."""
  heading = 0.2
  ahead = np.array([np.cos(heading), np.sin(heading)])
  centre = np.array([1.5 * s + 0.03, s / 2 - 0.09])
  return _head_at(centre + RADIUS * ahead, heading, links), (0.0, 0.5)


def _starts(env):
  """Rows: 0 the default start, drifting west (its tail is 0.4 m from the
  wall); 1, 2 the CoM just inside and just outside the goal cell's east
  side; 3 the head at the inner block's convex corner, pushed into it."""
  s = env.maze.scale
  qpos = np.tile(np.asarray(env.mj_model.qpos0, np.float32), (4, 1))
  qvel = np.zeros((4, env.mj_model.nv), np.float32)
  qpos[1, :3] = _root((s / 2 - 0.05, 2 * s), 0.0)
  qpos[2, :3] = _root((s / 2 + 0.05, 2 * s), 0.0)
  qpos[3, :3], qvel[3, :2] = _at_the_corner(s)
  qvel[0, 0] = -1.0
  goal = np.broadcast_to(np.asarray(env.default_goal()), (4, 2))
  return base.Task(goal=goal, qpos=qpos, qvel=qvel)


def _run(env, keys, tasks, actions):
  s0 = jax.vmap(env.reset)(keys, tasks)
  spheres = np.array(['_wall' in (mujoco.mj_id2name(
      env.mj_model, mujoco.mjtObj.mjOBJ_GEOM, g) or '')
                      for g in range(env.mj_model.ngeom)])

  def body(s, a):
    s = jax.vmap(env.step)(s, a)
    return s, (s.reward, s.done, s.info['success'], s.metrics['com_x'],
               s.metrics['com_y'], s.pipeline_state.geom_xpos[:, spheres, :2])

  return s0, jax.lax.scan(body, s0, actions)[1]


@functools.cache
def _results() -> dict:
  env = _env()
  tasks = _starts(env)
  rng = np.random.default_rng(0)
  actions = rng.uniform(-1, 1, (STEPS // HOLD, 4, env.action_size))
  actions = np.repeat(actions, HOLD, 0).astype(np.float32)
  actions[:, 1:3] = 0.0  # the goal-cell rows stay where they are put
  keys = jax.random.split(jax.random.PRNGKey(0), 4)
  s0, (reward, done, success, com_x, com_y, spheres) = jax.device_get(
      jax.jit(functools.partial(_run, env))(keys, tasks, actions))
  return dict(tasks=tasks, s0=s0, reward=reward, done=done, success=success,
              com=np.stack([com_x, com_y], -1), spheres=spheres)


@functools.cache
def _sensor(name: str = NAME):
  return jax.jit(_env(name).sensor_readings)


def _box_distance(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
  """[...] signed distance from points [..., 2] to the nearest box."""
  lo, hi = boxes[:, :2] - boxes[:, 2:], boxes[:, :2] + boxes[:, 2:]
  p = points[..., None, :]
  outside = np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0), axis=-1)
  inside = np.min(np.minimum(p - lo, hi - p), -1)
  return np.min(np.where(outside > 0, outside, -inside), -1)


# -- layouts and configs -------------------------------------------------------


def _swapped(structure):
  swap = {maze_lib.R: maze_lib.G, maze_lib.G: maze_lib.R}
  return tuple(tuple(swap.get(c, c) for c in row) for row in structure)


def test_layouts():
  m0, m1, m2, m3 = (_env(n).maze for n in MAZES)
  assert m0.structure == maze_lib.U_MAZE == (
      (1, 1, 1, 1, 1), (1, 'r', 0, 0, 1), (1, 1, 1, 0, 1), (1, 'g', 0, 0, 1),
      (1, 1, 1, 1, 1))
  # Maze 1 is Maze 0 with r and g swapped (its north-south reflection),
  # Maze 2 the east-west mirror image, Maze 3 Maze 2 with r and g swapped.
  assert m1.structure == _swapped(m0.structure) == m0.structure[::-1]
  assert m2.structure == tuple(row[::-1] for row in m0.structure)
  assert m2.robot_cell == (1, 3) and m2.structure[3][3] == 'g'
  assert m3.structure == _swapped(m2.structure)
  s = 4.0
  for m, goal_y in zip((m0, m1, m2, m3), (2, -2, 2, -2)):
    assert m.scale == s
    np.testing.assert_array_equal(m.cell_center(*m.robot_cell), [0.0, 0.0])
    np.testing.assert_array_equal(m.goal_xy(), [0.0, goal_y * s])
  # The corridor: east of the start in Mazes 0 and 1, west in 2 and 3.
  for m, side in zip((m0, m1, m2, m3), (1, 1, -1, -1)):
    free = np.asarray(m.is_free(jp.array([[side * 2 * s, 0.0],
                                          [-side * s, 0.0]])))
    np.testing.assert_array_equal(free, [True, False])


def test_registered_configs():
  for name in MAZES:
    c = envs.get_config(name)
    assert (c.num_links, c.maze_scaling, c.episode_length) == (3, 4.0, 10_000)
    assert (c.n_bins, c.sensor_range, c.sensor_span) == (20, 10.0, math.pi)
  c = envs.get_config('snake_maze0')
  assert (c.num_links, c.layout, c.maze_scaling, c.episode_length) == (
      5, 'u_maze', 7.0, 35_000)
  assert c.sensor_span == 2 * math.pi
  snake = _env('snake_maze0')
  np.testing.assert_array_equal(snake.default_goal(), [0.0, 14.0])
  assert snake.observation_size == snake.agent_obs_size + 40
  # rllab's default s = 2 cannot hold the 3.2 m straight swimmer.
  with pytest.raises(ValueError, match='touches a wall'):
    envs.make(NAME, maze_scaling=2.0)


def test_goal_helpers():
  env, s = _env(), 4.0
  goal = np.array([0.0, 2 * s])
  np.testing.assert_array_equal(env.default_goal(), goal)
  np.testing.assert_array_equal(env.eval_goals(), goal[None])
  task = env.sample_task(jax.random.PRNGKey(3))
  np.testing.assert_array_equal(task.goal, goal)
  np.testing.assert_array_equal(task.qpos, env.mj_model.qpos0)
  low, high = env.goal_bounds()
  np.testing.assert_array_equal(low, [-1.5 * s, -1.5 * s])
  np.testing.assert_array_equal(high, [3.5 * s, 3.5 * s])
  goals = np.asarray(env.sample_goals(jax.random.PRNGKey(4), 256))
  assert ((goals >= low) & (goals <= high)).all()
  assert np.asarray(env.is_feasible_goal(goals)).all()
  assert not np.asarray(env.is_feasible_goal(jp.array([[0.0, s],
                                                       [-s, 0.0]]))).any()
  # Reached means the goal's cell, whatever its distance to the goal.
  achieved = goal + np.array([[0.49, -0.49], [0.51, 0.0], [0.0, -0.51],
                              [-0.49, 0.49]]) * s
  np.testing.assert_array_equal(env.goal_reached(achieved, goal), [1, 0, 0, 1])
  with pytest.raises(NotImplementedError, match='CoM'):
    env.obs_with_goal(np.zeros(env.observation_size), goal)


# -- episodes --------------------------------------------------------------


def test_reset_and_the_observation():
  env, res = _env(), _results()
  s0, tasks = res['s0'], res['tasks']
  qpos, qvel = s0.pipeline_state.qpos, s0.pipeline_state.qvel
  np.testing.assert_array_equal(qpos, tasks.qpos)
  np.testing.assert_array_equal(qvel, tasks.qvel)
  agent, n = env.agent_obs_size, env.config.n_bins
  assert s0.obs.shape == (4, env.observation_size) and n == 20
  assert env.observation_size == agent + 2 * n
  np.testing.assert_array_equal(s0.obs[:, :agent],
                                np.concatenate([qpos[:, 2:], qvel], -1))
  sensor = _sensor()
  for row in range(4):
    com = np.array([s0.metrics['com_x'][row], s0.metrics['com_y'][row]])
    want = sensor(com, qpos[row, 2], tasks.goal[row])
    np.testing.assert_allclose(s0.obs[row, agent:], want, atol=1e-6)
  # The start cell's walls are in range of most bins.
  assert (s0.obs[0, agent:agent + n] > 0).sum() > n // 2


def test_success_in_the_goal_cell():
  env, res = _env(), _results()
  s, s0 = env.maze.scale, res['s0']
  # The hand-placed CoMs are where the rows say (the straight chain's CoM
  # moves with its root).
  com0 = np.stack([s0.metrics['com_x'], s0.metrics['com_y']], -1)
  np.testing.assert_allclose(com0[:3], [[0, 0], [s / 2 - 0.05, 2 * s],
                                        [s / 2 + 0.05, 2 * s]], atol=1e-5)
  np.testing.assert_array_equal(s0.info['success'], 0.0)
  reward, done, success = res['reward'], res['done'], res['success']
  # Row 1 is inside the goal cell (1.95 m east of its centre, 2 m half side)
  # and stays there at zero action: +1 and done on every step.
  np.testing.assert_array_equal(reward[:, 1], 1.0)
  np.testing.assert_array_equal(done[:, 1], 1.0)
  np.testing.assert_array_equal(success[:, 1], 1.0)
  # Row 2, 5 cm outside, and the swimming rows: nothing, and no end.
  for x in (reward, done, success):
    np.testing.assert_array_equal(x[:, [0, 2, 3]], 0.0)
  # Success is `goal_reached` of the CoM.
  goal = np.asarray(env.default_goal())
  np.testing.assert_array_equal(env.goal_reached(res['com'], goal), success)


def test_walls_stop_the_robot():
  env, res = _env(), _results()
  com = res['com'][:, [0, 3]]
  assert np.isfinite(com).all()
  assert np.asarray(env.maze.is_free(com)).all()
  # No wall sphere sinks more than 2 cm into a wall; both swimming rows
  # touch one.
  gap = _box_distance(res['spheres'][:, [0, 3]], env.maze.wall_boxes) - RADIUS
  print(f'deepest penetration {-gap.min():.4f} m, steps touching per row '
        f'{(gap.min(-1) < 0).sum(0)}')
  assert gap.min() > -0.02
  assert (gap.min(axis=(0, 2)) < 0).all()
  # The swimmers moved: random controls from the start, and row 3 slid off
  # the corner.
  assert (np.linalg.norm(com[-1] - com[0], axis=-1) > 0.2).all()


# -- rangefinders -----------------------------------------------------------


def _bin_offset(env, k):
  """Bin k's centre-ray angle relative to the heading."""
  c = env.config
  return -0.5 * c.sensor_span + (k + 0.5) * c.sensor_span / c.n_bins


def _marched_distances(env, com, heading, step=1e-3):
  """[n_bins] first wall hit along each bin's ray, by marching (reference)."""
  angles = heading + np.array([_bin_offset(env, k)
                               for k in range(env.config.n_bins)])
  t = np.arange(0.0, env.config.sensor_range + step, step)
  rays = np.stack([np.cos(angles), np.sin(angles)], -1)
  points = com + t[None, :, None] * rays[:, None]  # [bins, T, 2]
  in_wall = _box_distance(points, env.maze.wall_boxes) <= 0
  return np.where(in_wall.any(-1), t[np.argmax(in_wall, -1)], np.inf)


def test_wall_rangefinder_facing_a_wall():
  env, sensor = _env(), _sensor()
  n, s = env.config.n_bins, env.maze.scale
  west = np.pi - _bin_offset(env, 10)  # bin 10's ray points due west
  for com_x, d in ((0.0, 2.0), (-0.7, 1.3), (1.5, 3.5)):
    got = np.asarray(sensor(np.array([com_x, 0.3]), west, np.zeros(2)))
    np.testing.assert_allclose(got[10], 1.0 - d / 10.0, atol=1e-4)
  # Due east from x = -1 the corridor's end wall (x = 2.5 s) is 11 m away.
  east = -_bin_offset(env, 10)
  got = np.asarray(sensor(np.array([-1.0, 0.0]), east, np.zeros(2)))
  assert got[10] == 0.0
  assert 2.5 * s + 1.0 > env.config.sensor_range
  # Every bin against a marched reference, from assorted free points.
  rng = np.random.default_rng(0)
  for com, heading in zip(env.maze.free_cells + rng.uniform(-1, 1, (7, 2)),
                          rng.uniform(-np.pi, np.pi, 7)):
    d = _marched_distances(env, com, heading)
    want = np.where(d <= 10.0, 1.0 - d / 10.0, 0.0)
    got = np.asarray(sensor(com, heading, np.zeros(2)))[:n]
    np.testing.assert_allclose(got, want, atol=2e-4)
    assert (want > 0).any()


@pytest.mark.parametrize('name,bearing,want_bin', [
    (NAME, 0.05, 10), (NAME, -0.05, 9),  # just left / right of ahead
    (NAME, np.pi / 2 - 0.05, 19), (NAME, -np.pi / 2 + 0.05, 0),  # the sides
    (NAME, np.pi / 4 + 0.03, 15),
    (NAME, np.pi - 0.1, None),  # behind: outside the span of pi
    ('snake_maze0', np.pi - 0.05, 19), ('snake_maze0', -np.pi + 0.05, 0),
    ('snake_maze0', 0.05, 10)])
def test_goal_rangefinder_bins(name, bearing, want_bin):
  env, sensor = _env(name), _sensor(name)
  n, com, heading = env.config.n_bins, np.array([1.0, -0.5]), 0.7
  for dist in (3.0, 10.5):  # in and out of range
    goal = com + dist * np.array([np.cos(heading + bearing),
                                  np.sin(heading + bearing)])
    got = np.asarray(sensor(com, heading, goal))[n:]
    want = np.zeros(n)
    if want_bin is not None and dist <= 10.0:
      want[want_bin] = 1.0 - dist / 10.0
    np.testing.assert_allclose(got, want, atol=1e-6)


# -- MJX against MuJoCo C beside the walls -------------------------------------


# The Snake's differs in link count and scaling only.
@pytest.mark.parametrize('name', [
    NAME, pytest.param('snake_maze0', marks=pytest.mark.slow)])
def test_mjx_matches_mujoco_c_against_walls(name, x64):
  """Head-on into the start cell's west wall, and a head cap on the inner
  block's convex corner (`_at_the_corner`), random velocity and controls
  (float64)."""
  del x64
  env = envs.make(name)  # under x64: a float64 MJX model
  s, links = env.maze.scale, env.config.num_links
  starts = [(_head_at((-s / 2 + 0.02, 0.3), np.pi, links), (-1.0, 0.0)),
            _at_the_corner(s, links)]
  for seed, (err, touching) in enumerate(wall_contacts.wall_errors(
      env, starts, NUM_STEPS, HOLD)):
    print(f'{name} start {seed}: max |dqpos| {err:.2e}, {touching} steps '
          'touching')
    assert touching > 0
    assert err <= 1e-6


def test_fig_a5_larger_snake_maze_scales_the_layout():
  """Fig. A.5d's Maze 0 of size 9: "size" is the cell side s (A.1's maze
  grows "from 2 to 7" for the Snake); walls, goal and horizon scale."""
  c = envs.get_config('snake_maze0_9')
  assert (c.num_links, c.layout, c.maze_scaling, c.episode_length) == (
      5, 'u_maze', 9.0, 45_000)
  assert c.sensor_span == 2 * math.pi
  small, large = _env('snake_maze0'), _env('snake_maze0_9')
  np.testing.assert_allclose(large.maze.wall_boxes,
                             small.maze.wall_boxes * 9.0 / 7.0, rtol=1e-6)
  np.testing.assert_array_equal(large.default_goal(), [0.0, 18.0])
  low, high = large.goal_bounds()
  np.testing.assert_allclose(high - low, (small.goal_bounds()[1]
                                          - small.goal_bounds()[0]) * 9 / 7)
  # The MuJoCo walls are the scaled boxes.
  walls = [g for g in range(large.mj_model.ngeom)
           if large.mj_model.geom(g).name.startswith('wall')]
  assert len(walls) == len(large.maze.wall_boxes)
  sizes = np.sort(large.mj_model.geom_size[walls, :2].ravel())
  np.testing.assert_allclose(sizes, np.sort(
      large.maze.wall_boxes[:, 2:].ravel()), rtol=1e-6)


def test_the_com_reward_baseline_adds_the_proxy_reward_to_the_goals():
  # SNN4HRL's flat baseline on the mazes (Fig. 2.7a-c): success plus the
  # pretraining task's CoM-speed reward, weight com_reward.
  plain = _env()
  shaped = envs.make(NAME, sim_dt=SIM_DT, com_reward=2.0)
  key, action = jax.random.PRNGKey(0), jp.array([0.9, -0.5])
  step = lambda env: jax.jit(env.step)(jax.jit(env.reset)(key), action)
  a, b = step(plain), step(shaped)
  assert float(a.reward) == 0.0  # far from the goal
  speed = float(a.metrics['com_speed'])
  assert speed > 0.0
  proxy = speed - plain.config.ctrl_cost * float(jp.sum(action ** 2))
  np.testing.assert_allclose(float(b.reward), 2.0 * proxy, rtol=1e-5,
                             atol=1e-6)
