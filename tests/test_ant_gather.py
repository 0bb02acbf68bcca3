"""HiPPO's Ant Gather and its low-gear Ant (envs/gather.py, envs/ego_ant.py).

Gather's objects, catches and sensors are tested on the Swimmer
(tests/test_gather.py); this module checks what the Ant brings: the 27-D
egocentric observation of A.2, bearings from the torso's yaw, the -10 of a
fall, and walls that its spheres (not its thighs) meet. One float32 program
(reset hand-built starts, step twice) serves the default tests.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jp
import numpy as np
import pytest

import envs
from envs import ant, base

import wall_contacts

NAME = 'ant_gather'
YAW = 0.8  # a start's torso yaw (rad)
FALLEN_Z = 0.2  # below the Ant's z_range: the episode fails at once


@functools.cache
def _env():
  return envs.make(NAME)


def _yawed(qpos: np.ndarray, yaw: float) -> np.ndarray:
  qpos = qpos.copy()
  qpos[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
  return qpos


@functools.cache
def _results() -> dict:
  """Rows: 0 the rest pose; 1 yawed and shifted; 2 an apple under the CoM;
  3 fallen onto an apple (the fall's -10 replaces the catch)."""
  env = _env()
  rest = np.asarray(env.mj_model.key_qpos[0], np.float32)
  qpos = np.stack([rest, _yawed(rest, YAW), rest, rest])
  qpos[1, :2] = (1.5, -1.0)
  qpos[3, 2] = FALLEN_Z
  batch = len(qpos)
  tasks = base.Task(goal=np.zeros((batch, 0), np.float32), qpos=qpos,
                    qvel=np.zeros((batch, env.mj_model.nv), np.float32))
  far = np.full((env.num_objects, 2), 40.0, np.float32)
  apple_under = far.copy()
  apple_under[0] = 0.0
  objects = np.stack([far, far, apple_under, apple_under])
  given = np.array([False, False, True, True])

  def run(keys, tasks, objects, given):
    def start(key, task, obj, use):
      s = env.reset(key, task)
      alive = jp.ones((env.num_objects,), bool)
      return jax.lax.cond(use, lambda s: env.with_objects(s, obj, alive),
                          lambda s: s, s)

    s0 = jax.vmap(start)(keys, tasks, objects, given)
    zero = jp.zeros((batch, env.action_size))

    def body(s, a):
      s = jax.vmap(env.step)(s, a)
      return s, (s.reward, s.done, s.metrics['apples'])

    heading = jax.vmap(env.heading)(s0.pipeline_state)
    return s0, heading, jax.lax.scan(body, s0, jp.stack([zero, zero]))[1]

  keys = jax.random.split(jax.random.PRNGKey(0), batch)
  s0, heading, (reward, done, apples) = jax.device_get(
      jax.jit(run)(keys, tasks, objects, given))
  return dict(qpos=qpos, s0=s0, heading=heading, reward=reward, done=done,
              apples=apples)


def test_registered_settings_follow_a2_and_reference_facts():
  cfg = envs.get_config(NAME)
  # docs/reference-facts.md: gear 30, timestep 0.01 (frame skip 1);
  # A.2: 5000 steps.
  assert (cfg.gear, cfg.sim_dt, cfg.ctrl_dt, cfg.episode_length) == (
      30.0, 0.01, 0.01, 5000)
  assert (cfg.activity_range, cfg.n_bins, cfg.death_reward) == (6.0, 10, -10.0)
  env = _env()
  np.testing.assert_array_equal(env.mj_model.actuator_gear[:, 0], 30.0)
  assert env.action_size == 8
  assert env.agent_obs_size == 27  # A.2: the Ant's 27-D observation
  assert envs.make('low_gear_ant').observation_size == 27


def test_walls_meet_the_spheres_not_the_thighs():
  import mujoco
  m = _env().mj_model
  name = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ''
  walls = [g for g in range(m.ngeom) if name(g).startswith('wall')]
  assert len(walls) == 4
  meets = lambda a, b: bool(m.geom_contype[a] & m.geom_conaffinity[b]
                            or m.geom_contype[b] & m.geom_conaffinity[a])
  for wall in walls:
    touching = {name(g).rstrip('0123456789') for g in range(m.ngeom)
                if meets(wall, g)}
    assert touching == {'torso', 'knee', 'foot'}


def test_observation_is_egocentric_and_sensors_turn_with_the_torso():
  env, res = _env(), _results()
  s0, qpos = res['s0'], res['qpos']
  agent = env.agent_obs_size
  assert s0.obs.shape == (4, agent + 2 * env.config.n_bins)
  np.testing.assert_allclose(
      s0.obs[:, :agent],
      np.concatenate([qpos[:, 2:], np.zeros((4, env.mj_model.nv))], -1),
      atol=1e-6)
  np.testing.assert_allclose(res['heading'][:2], [0.0, YAW], atol=1e-5)
  sensor = jax.jit(env.sensor_readings)
  com = np.stack([s0.metrics['com_x'], s0.metrics['com_y']], -1)
  np.testing.assert_allclose(com[1], (1.5, -1.0), atol=1e-4)  # symmetric
  want = sensor(com[1], YAW, s0.info['objects'][1],
                s0.info['object_alive'][1])
  np.testing.assert_allclose(s0.obs[1, agent:], want, atol=1e-5)
  unturned = sensor(com[1], 0.0, s0.info['objects'][1],
                    s0.info['object_alive'][1])
  assert not np.allclose(want, unturned)


def test_catches_and_the_fall():
  res = _results()
  reward, done, apples = res['reward'], res['done'], res['apples']
  np.testing.assert_array_equal(reward[:, :2], 0.0)  # nothing near, upright
  np.testing.assert_array_equal(done[:, :3], 0.0)
  np.testing.assert_array_equal(reward[:, 2], [1.0, 0.0])  # caught once
  # The fallen Ant catches its apple too, but the fall's -10 is the reward
  # and the episode ends.
  assert apples[0, 3] == 1.0
  assert reward[0, 3] == -10.0 and done[0, 3] == 1.0


@pytest.mark.slow
def test_mjx_matches_mujoco_c_at_the_walls(x64):
  """Pushed into the +x wall and the -y wall, random velocity and controls."""
  del x64
  env = envs.make(NAME)  # under x64: a float64 MJX model
  d7 = env.config.activity_range + 1
  z = float(env.mj_model.key_qpos[0][2])
  starts = [([d7 - ant.FOOTPRINT - 0.02, 0.0, z], [1.0, 0.0]),
            ([0.0, -d7 + ant.FOOTPRINT + 0.02, z], [0.0, -1.0])]
  for seed, (err, touching) in enumerate(wall_contacts.wall_errors(
      env, starts, 100, 10, pose=env.mj_model.key_qpos[0])):
    print(f'{NAME} start {seed}: max |dqpos| {err:.2e}, {touching} steps '
          'touching')
    assert touching > 0
    assert err <= 1e-6
