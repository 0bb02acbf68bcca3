"""The tasks' MJX performance settings are in effect and keep the physics.

Built models only and MuJoCo C stepping: no MJX program compiles here. MJX
steps these same MjModels to within 1e-6 of C (tests/test_envs_maze_ant.py,
tests/test_envs_arm.py), so C's behaviour on the tuned model is MJX's.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import envs
from envs import tuning

EULERDAMP = mujoco.mjtDisableBit.mjDSBL_EULERDAMP

# (task, Newton iterations, line-search steps, eulerdamp, contact cap) of the
# tuned model, then of the model as its MJCF writes it.
SETTINGS = (
    ('ant_u_maze', (4, 6, False, 18), (20, 20, True, 24)),
    ('ant_free', (4, 6, False, None), (20, 20, True, None)),
    ('low_gear_ant', (4, 6, False, 18), (20, 20, True, None)),
    ('ant_gather', (4, 6, False, 18), (20, 20, True, None)),
    ('arm_key', (8, 8, True, 32), (8, 8, True, None)),
    ('arm_ring_peg', (8, 8, True, None), (8, 8, True, None)),
    ('peg_insertion', (8, 8, True, None), (8, 8, True, None)),
    ('swimmer', (4, 6, False, None), (100, 50, True, None)),
    ('snake', (4, 6, False, None), (100, 50, True, None)),
    ('swimmer_gather', (4, 6, False, 12), (100, 50, True, None)),
    ('snake_gather', (4, 6, False, 20), (100, 50, True, None)),
    ('swimmer_maze0', (4, 6, False, 26), (10, 10, True, None)),
    ('snake_maze0', (4, 6, False, 42), (10, 10, True, None)),
)


def _settings(m: mujoco.MjModel):
  return (int(m.opt.iterations), int(m.opt.ls_iterations),
          not m.opt.disableflags & EULERDAMP,
          tuning.numeric(m, 'max_contact_points'))


@pytest.mark.parametrize('name,tuned,untuned', SETTINGS)
def test_tuned_settings_are_in_the_model(name, tuned, untuned):
  assert _settings(envs.make(name).mj_model) == tuned
  assert _settings(envs.make(name, mjx_tuning=False).mj_model) == untuned


@pytest.mark.parametrize('name', ('swimmer', 'snake', 'snake_gather',
                                  'snake_maze0'))
def test_link_chains_stop_newton_at_1e_10(name):
  # MuJoCo C and MJX part at 1e-8 when a joint limit engages mid-iteration.
  assert envs.make(name).mj_model.opt.tolerance == 1e-10
  assert envs.make(name, mjx_tuning=False).mj_model.opt.tolerance == 1e-8


def _geom_ids(m, prefix):
  return [g for g in range(m.ngeom)
          if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or '')
          .startswith(prefix)]


@pytest.mark.parametrize('name', ('ant_u_maze', 'ant_free', 'ant_gather'))
def test_ant_thighs_leave_the_floor_to_the_feet(name):
  """A torso pressed onto the floor: the untuned thighs touch it, the tuned
  ones are out of collision; everything else collides as before."""
  contacts = {}
  for tuned in (False, True):
    m = envs.make(name, mjx_tuning=tuned).mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = m.key_qpos[0]
    d.qpos[2] = 0.05  # every geom of the legs' first segments through z = 0
    mujoco.mj_kinematics(m, d)
    mujoco.mj_collision(m, d)
    thighs = set(_geom_ids(m, 'thigh'))
    touching = [(c.geom1, c.geom2) for c in d.contact[:d.ncon]]
    contacts[tuned] = (sum(g1 in thighs or g2 in thighs for g1, g2 in touching),
                       sum(g1 not in thighs and g2 not in thighs
                           for g1, g2 in touching))
  assert contacts[False][0] == 8  # 2 capsule-plane contacts per thigh
  assert contacts[True][0] == 0
  assert contacts[True][1] == contacts[False][1] > 0


def _c_heights(m: mujoco.MjModel, actions: np.ndarray, hold: int):
  """Torso heights of C rollouts from the rest pose, actions [E, T // hold,
  nu] held `hold` control steps each (2 physics steps per control step, as
  the goal Ant): ([E, T] heights, [E, T] whether the torso has left the
  goal Ant's z range by then, a fall)."""
  d = mujoco.MjData(m)
  heights = np.empty((actions.shape[0], actions.shape[1] * hold))
  for e, episode in enumerate(actions):
    mujoco.mj_resetDataKeyframe(m, d, 0)
    for t in range(heights.shape[1]):
      d.ctrl[:] = episode[t // hold]
      mujoco.mj_step(m, d, 2)
      heights[e, t] = d.qpos[2]
  fallen = np.cumsum((heights < 0.3) | (heights > 1.0), axis=1) > 0
  return heights, fallen


def test_ant_rest_height_holds():
  """Zero action: the torso settles where the untuned model's does.

  Brax's Ant settings (1 Newton iteration) fail this: the torso rises to
  ~0.76 m from its 0.56 m rest pose.
  """
  heights = {}
  for tuned in (False, True):
    m = envs.make('ant_u_maze', mjx_tuning=tuned).mj_model
    heights[tuned] = _c_heights(m, np.zeros((1, 1, m.nu)), 200)[0][0]
  assert abs(heights[True][-50:].mean() - heights[False][-50:].mean()) < 0.01
  assert np.abs(heights[True] - heights[False]).max() < 0.02


def test_ant_random_gait_height_holds():
  """Random actions held 10 of 200 control steps, 32 episodes: the torso
  height quantiles (before a fall) and the fall rate agree with the untuned
  model's within 3 standard errors (from 4 groups of 8 untuned episodes),
  and never worse than 1 cm / 1 in 8 episodes apart."""
  rng = np.random.default_rng(0)
  m0 = envs.make('ant_free', mjx_tuning=False).mj_model
  actions = rng.uniform(-1, 1, size=(32, 20, m0.nu))
  z0, fell0 = _c_heights(m0, actions, 10)
  z1, fell1 = _c_heights(envs.make('ant_free').mj_model, actions, 10)

  def tolerance(stat, floor):
    groups = [stat(slice(k, k + 8)) for k in range(0, 32, 8)]
    return max(3 * np.sqrt(2) * np.std(groups, ddof=1) / 2, floor)

  for q in (10, 50, 90):
    quantile = lambda z, fell, rows: np.percentile(z[rows][~fell[rows]], q)
    a, b = quantile(z0, fell0, slice(None)), quantile(z1, fell1, slice(None))
    tol = tolerance(lambda rows: quantile(z0, fell0, rows), 0.01)
    assert abs(a - b) < tol, (q, a, b, tol)
  a, b = fell0[:, -1].mean(), fell1[:, -1].mean()
  tol = tolerance(lambda rows: fell0[rows, -1].mean(), 1 / 8)
  assert abs(a - b) <= tol, (a, b, tol)


def test_swimmer_tuning_changes_no_trajectory():
  """The Swimmer's joints are undamped and Newton converges within the new
  caps, so C steps the tuned model as the untuned one (joint limits hit)."""
  # Full torque one way, then the other: the hinges reach their limits.
  ctrls = np.repeat([[50.0, 50.0], [-50.0, -50.0], [50.0, -50.0]], 15, 0)
  qpos = {}
  for tuned in (False, True):
    m = envs.make('swimmer', mjx_tuning=tuned).mj_model
    assert not m.dof_damping.any()
    d = mujoco.MjData(m)
    limited = 0
    for u in ctrls:
      d.ctrl[:] = u
      for _ in range(50):
        mujoco.mj_step(m, d)
        limited += d.nefc > 0
    qpos[tuned] = d.qpos.copy()
  assert limited > 0
  np.testing.assert_allclose(qpos[True], qpos[False], atol=1e-6)


def test_benchmark_statistics_mask_falls_and_score_differences():
  from benchmarks import physics_tuning  # pylint: disable=g-import-not-at-top
  # Two episodes of 4 steps: the second falls at step 2 (z 1.2 > 1).
  z = np.array([[0.5, 0.6], [0.5, 0.6], [0.5, 1.2], [0.5, 0.1]])
  fell = (z < 0.3) | (z > 1.0)
  success = np.array([[0, 0], [1, 0], [0, 0], [0, 0]], np.float32)
  start, end = np.zeros((2, 3)), np.array([[3.0, 4, 0], [0, 0, 1]])
  stats = physics_tuning.episode_stats(z, fell, success, np.ones((4, 2)),
                                       start, end, height=True)
  # Heights before the fall: 4 x 0.5, 2 x 0.6.
  assert stats['height_p50'] == 0.5 and stats['height_p95'] == 0.6
  assert stats['fall'] == 0.5 and stats['success'] == 0.5
  assert stats['success_steps'] == 1 / 8 and stats['travel'] == 3.0
  rows = physics_tuning.compare(
      {'random': {'fall': [0.1, 0.3, 0.2, 0.2]}},
      {'random': {'fall': [0.5, 0.7, 0.6, 0.6]}}, seeds=4)
  sd = np.std([0.1, 0.3, 0.2, 0.2], ddof=1)
  np.testing.assert_allclose(rows['random']['fall']['z'],
                             0.4 / np.sqrt(2 * sd ** 2 / 4))
