"""Gather (envs/gather.py): object draws, collection, sensors, walls.

Compiling dominates on CPU, so the float32 tests share one jitted program
(reset a batch, optionally swap in hand-built objects, step twice with zero
actions) and its results, computed once per module.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jp
import numpy as np
import pytest

import envs
from envs import base

import wall_contacts

NAME = 'swimmer_gather'
STEPS = 2
NUM_STEPS = 100  # MJX against C
HOLD = 10  # random controls are held for HOLD steps
FAR = (5.0, 5.0)  # an odd point, away from every test's CoM
TURNED = (1.0, -0.5, 0.7)  # a start's slide x, slide y, heading


@functools.cache
def _env():
  return envs.make(NAME)


def _layouts(env):
  """(tasks [B], objects [B, N, 2], alive [B, N], given [B]).

  Rows 0, 1, 5 keep reset's draw (1 and 5 share a key; 1 starts turned and
  shifted); 2: an apple on the CoM among live objects; 3: a lone bomb on the
  CoM; 4: two apples and a bomb within catch range at once.
  """
  n, batch, com = env.num_objects, 6, np.zeros(2)  # the rest pose's CoM: 0
  objects = np.broadcast_to(np.array(FAR, np.float32), (batch, n, 2)).copy()
  alive = np.ones((batch, n), bool)
  objects[2, 0] = com
  alive[3] = False
  objects[3, 8], alive[3, 8] = com, True
  objects[4, [0, 1, 8]] = com + [[0.5, 0.0], [0.0, -0.5], [-0.3, 0.3]]
  given = np.arange(batch) % 5 >= 2
  qpos = np.tile(np.asarray(env.mj_model.qpos0, np.float32), (batch, 1))
  qpos[1, :3] = TURNED
  tasks = base.Task(goal=np.zeros((batch, 0), np.float32), qpos=qpos,
                    qvel=np.zeros((batch, env.mj_model.nv), np.float32))
  return tasks, objects, alive, given


def _run(env, keys, tasks, objects, alive, given, actions):
  def start(key, task, obj, live, use):
    state = env.reset(key, task)
    return jax.lax.cond(use, lambda s: env.with_objects(s, obj, live),
                        lambda s: s, state)

  s0 = jax.vmap(start)(keys, tasks, objects, alive, given)

  def body(s, a):
    s = jax.vmap(env.step)(s, a)
    return s, (s.obs, s.reward, s.done, s.info['object_alive'],
               s.info['success'], s.metrics)

  return s0, jax.lax.scan(body, s0, actions)[1]


@functools.cache
def _results() -> dict:
  """The shared program's numpy results, plus the inputs it ran."""
  env = _env()
  tasks, objects, alive, given = _layouts(env)
  keys = jax.random.split(jax.random.PRNGKey(0), len(given))
  keys = keys.at[5].set(keys[1])
  actions = jp.zeros((STEPS, len(given), env.action_size))
  s0, (obs, reward, done, live, success, metrics) = jax.device_get(
      jax.jit(functools.partial(_run, env))(keys, tasks, objects, alive,
                                            given, actions))
  return dict(tasks=tasks, objects=objects, alive=alive, s0=s0, obs=obs,
              reward=reward, done=done, live=live, success=success,
              metrics=metrics)


def _straight_chain_com(root) -> np.ndarray:
  """The unbent chain's CoM for slide x, slide y, heading `root`."""
  x, y, heading = root
  links = _env().config.num_links
  # The torso's centre sits (links - 1) / 2 ahead of the CoM at rest, and
  # the heading hinge turns the chain about that centre.
  centre = np.array([x + 0.5 * (links - 1), y])
  return centre - 0.5 * (links - 1) * np.array([np.cos(heading),
                                                np.sin(heading)])


@functools.cache
def _sensor():
  return jax.jit(_env().sensor_readings)


def _check_layout(env, objects: np.ndarray) -> None:
  assert objects.shape == (env.num_objects, 2)
  r = env.config.activity_range
  np.testing.assert_array_equal(objects % 2, 0)  # even integers
  assert (objects >= -r).all() and (objects < r).all()
  assert (np.linalg.norm(objects, axis=-1) >= 2.0).all()
  assert len({tuple(p) for p in objects}) == env.num_objects  # distinct


def test_objects_are_distinct_valid_points():
  env = _env()
  draw = jax.jit(jax.vmap(env.sample_objects))
  layouts = np.asarray(draw(jax.random.split(jax.random.PRNGKey(5), 200)))
  for objects in layouts:
    _check_layout(env, objects)
  assert len({objects.tobytes() for objects in layouts}) == len(layouts)
  # The whole candidate set is used: (+-2, 0) is kept (as the original's
  # strict `< spacing`), the origin never is.
  used = {tuple(p) for p in layouts.reshape(-1, 2)}
  assert used == {tuple(p) for p in env.candidate_points}
  assert len(used) == 6 * 6 - 1 and (2.0, 0.0) in used

  res = _results()
  drawn = res['s0'].info['objects']
  for objects in drawn[[0, 1, 5]]:
    _check_layout(env, objects)
  assert not np.array_equal(drawn[0], drawn[1])
  # The objects come from the reset key alone, whatever the task.
  np.testing.assert_array_equal(drawn[1], drawn[5])
  np.testing.assert_array_equal(res['s0'].info['object_alive'][[0, 1, 5]],
                                True)


def test_reset_to_a_task_and_the_observation():
  env, res = _env(), _results()
  s0, tasks = res['s0'], res['tasks']
  qpos, qvel = s0.pipeline_state.qpos, s0.pipeline_state.qvel
  np.testing.assert_array_equal(qpos, tasks.qpos)
  np.testing.assert_array_equal(qvel, tasks.qvel)
  assert not np.array_equal(qpos[1], qpos[5])
  # The robot's egocentric observation first, then the sensors.
  agent = env.agent_obs_size
  assert s0.obs.shape == (6, env.observation_size)
  assert env.observation_size == agent + 2 * env.config.n_bins
  np.testing.assert_array_equal(s0.obs[:, :agent],
                                np.concatenate([qpos[:, 2:], qvel], -1))
  sensor = _sensor()
  for row in (0, 1):
    com = np.array([s0.metrics['com_x'][row], s0.metrics['com_y'][row]])
    want = sensor(com, qpos[row, 2], s0.info['objects'][row],
                  s0.info['object_alive'][row])
    np.testing.assert_allclose(s0.obs[row, agent:], want, atol=1e-6)
    assert np.asarray(want).max() > 0  # some object is in range
  # The turned start's CoM moved with its root (the straight chain's CoM is
  # its middle, as at rest).
  np.testing.assert_allclose([s0.metrics['com_x'][1], s0.metrics['com_y'][1]],
                             _straight_chain_com(TURNED), atol=1e-5)


def test_snake_gathers_of_hippo_and_snn4hrl():
  # HiPPO (A.2): R 6, 8000 steps; SNN4HRL (A.1): R 10, horizon in proportion.
  cfg = envs.get_config('snake_gather')
  assert (cfg.num_links, cfg.activity_range, cfg.episode_length) == (
      5, 6.0, 8000)
  cfg = envs.get_config('snake_gather_10')
  assert (cfg.num_links, cfg.activity_range, cfg.episode_length) == (
      5, 10.0, 8333)
  assert envs.get_config('swimmer_gather').episode_length == 5000


def test_collecting_apples_and_bombs():
  env, res = _env(), _results()
  reward, live, metrics = res['reward'], res['live'], res['metrics']
  # Row 2: the apple on the CoM is collected on the first step, once.
  np.testing.assert_array_equal(reward[:, 2], [1.0, 0.0])
  np.testing.assert_array_equal(metrics['apples'][:, 2], [1.0, 0.0])
  np.testing.assert_array_equal(metrics['bombs'][:, 2], [0.0, 0.0])
  np.testing.assert_array_equal(live[0, 2], np.arange(env.num_objects) != 0)
  # Row 3: the bomb.
  np.testing.assert_array_equal(reward[0, 3], -1.0)
  np.testing.assert_array_equal(metrics['bombs'][0, 3], 1.0)
  assert not live[0, 3].any()
  # Row 4: catches in one step sum.
  np.testing.assert_array_equal(reward[0, 4], 2.0 - 1.0)
  np.testing.assert_array_equal(metrics['apples'][0, 4], 2.0)
  np.testing.assert_array_equal(metrics['bombs'][0, 4], 1.0)
  np.testing.assert_array_equal(reward[:, [0, 1, 5]], 0.0)  # none near

  # The sensors see the object on the CoM (distance 0: reading 1) before the
  # step and not after.
  n, agent = env.config.n_bins, env.agent_obs_size
  obs0 = res['s0'].obs
  assert obs0.shape[-1] == agent + 2 * n == env.observation_size
  apples0, bombs0 = obs0[2, agent:agent + n], obs0[3, agent + n:]
  assert np.isclose(apples0.max(), 1.0) and np.isclose(bombs0.max(), 1.0)
  assert res['obs'][0, 2, agent:agent + n].max() < 0.5
  np.testing.assert_array_equal(res['obs'][0, 3, agent:], 0.0)
  for k in ('com_x', 'com_y', 'com_speed'):
    assert np.isfinite(metrics[k]).all()


def test_episode_ends_when_no_object_is_left():
  res = _results()
  done, success = res['done'], res['success']
  np.testing.assert_array_equal(done[:, 3], 1.0)  # the bomb was the last
  np.testing.assert_array_equal(done[:, [0, 1, 2, 4, 5]], 0.0)
  # Success means every apple collected: a lone bomb left none to get.
  np.testing.assert_array_equal(success[0], [0, 0, 0, 1, 0, 0])
  assert res['s0'].info['success'].shape == (6,)
  assert res['s0'].info['achieved_goal'].shape == (6, 0)


@pytest.mark.parametrize('bearing,want_bin', [
    (0.05, 5), (-0.05, 4),  # just left / right of straight ahead
    (np.pi - 0.05, 9), (-np.pi + 0.05, 0),  # behind, either side
    (np.pi / 2, 7), (-np.pi / 2, 2)])  # left, right
def test_sensor_bins(bearing, want_bin):
  env, sensor = _env(), _sensor()
  n = env.config.n_bins
  com, heading, dist = np.array([1.0, -2.0]), 0.7, 3.0
  point = com + dist * np.array([np.cos(heading + bearing),
                                 np.sin(heading + bearing)])
  for index in (0, 8):  # an apple, then a bomb
    objects = np.tile(np.array(FAR, np.float32) + 40.0, (env.num_objects, 1))
    objects[index] = point
    alive = np.zeros(env.num_objects, bool)
    alive[index] = True
    got = np.asarray(sensor(com, heading, objects, alive))
    want = np.zeros(2 * n)
    want[want_bin + (n if index == 8 else 0)] = 1.0 - dist / 6.0
    np.testing.assert_allclose(got, want, atol=1e-6)


def test_sensor_range_occlusion_and_alive_mask():
  env, sensor = _env(), _sensor()
  n, heading, com = env.config.n_bins, -2.0, np.array([0.5, 0.5])
  ahead = np.array([np.cos(heading + 0.3), np.sin(heading + 0.3)])
  objects = np.zeros((env.num_objects, 2), np.float32)
  objects[:] = com + 6.5 * ahead  # beyond the range of 6
  objects[1] = com + 2.0 * ahead  # two apples in bin 5: the closer wins
  objects[2] = com + 4.0 * ahead
  objects[9] = com + 1.0 * ahead  # a collected bomb is not sensed
  alive = np.ones(env.num_objects, bool)
  alive[9] = False
  got = np.asarray(sensor(com, heading, objects, alive))
  want = np.zeros(2 * n)
  want[5] = 1.0 - 2.0 / 6.0
  np.testing.assert_allclose(got, want, atol=1e-6)


# -- MJX against MuJoCo C beside the walls -----------------------------------


@pytest.mark.parametrize('name', ['swimmer_gather', 'snake_gather'])
def test_mjx_matches_mujoco_c_at_the_walls(name, x64):
  """Head-on into the +x wall and side-on against the -y wall, random
  velocity and controls (float64)."""
  del x64
  env = envs.make(name)  # under x64: a float64 MJX model
  d7 = env.config.activity_range + 1
  # The straight chain's CoM is its middle, its head's tip 0.5 m a link
  # plus the capsule radius ahead: 2 cm from the wall.
  tip = 0.5 * env.config.num_links + 0.1
  starts = [([d7 - tip - 0.02, 0.0, 0.0], [1.0, 0.0]),
            ([0.0, -d7 + 0.12, 0.0], [0.0, -1.0])]
  for seed, (err, touching) in enumerate(wall_contacts.wall_errors(
      env, starts, NUM_STEPS, HOLD)):
    print(f'{name} start {seed}: max |dqpos| {err:.2e}, {touching} steps '
          'touching')
    assert touching > 0
    assert err <= 1e-6


def test_fig_a5_larger_snake_gather_spreads_the_objects():
  """Fig. A.5b's Gather of size 15: "size" is the activity range R (A.1:
  the Snake's Gather grows "from 6 to 10"); objects, walls and horizon
  scale with it."""
  cfg = envs.get_config('snake_gather_15')
  assert (cfg.num_links, cfg.activity_range, cfg.episode_length) == (
      5, 15.0, 12_500)
  small, large = envs.make('snake_gather_10'), envs.make('snake_gather_15')
  for env, r, (low, high) in ((small, 10.0, (-10, 8)),
                              (large, 15.0, (-14, 14))):
    points = env.candidate_points
    # The even integers of [-R, R).
    assert (points.min(), points.max()) == (low, high)
    walls = {env.mj_model.geom(g).name: env.mj_model.geom_pos[g]
             for g in range(env.mj_model.ngeom)
             if env.mj_model.geom(g).name.startswith('wall_')}
    np.testing.assert_allclose(walls['wall_px'][:2], [r + 1, 0.0])
    np.testing.assert_allclose(walls['wall_ny'][:2], [0.0, -(r + 1)])
  assert len(large.candidate_points) > len(small.candidate_points)


def test_the_com_penalty_charges_each_metre_the_com_moves():
  # Fig. 2.12's cautious Gather: reward - com_penalty * |v| * ctrl_dt.
  plain = envs.make('swimmer_gather', sim_dt=0.01)
  cautious = envs.make('swimmer_gather', sim_dt=0.01, com_penalty=0.5)
  key, action = jax.random.PRNGKey(0), jp.array([0.9, -0.5])
  step = lambda env: jax.jit(env.step)(jax.jit(env.reset)(key), action)
  a, b = step(plain), step(cautious)
  assert float(a.reward) == 0.0  # no object within reach
  metres = float(a.metrics['com_speed']) * plain.config.ctrl_dt
  assert metres > 0.0
  np.testing.assert_allclose(float(b.reward), -0.5 * metres, rtol=1e-5)
