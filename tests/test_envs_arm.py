"""The 7-DoF arm tasks: model, goal state, lock geometry, MJX against C.

Compiling dominates on CPU. The only MJX physics programs are one float64
env rollout per task (reset + 100 `env.step`s from two starts, vmapped),
traced by a module fixture and compiled on two background threads while the
C-only tests run; the rest are small kinematics programs. XLA's
optimisations stay on: with `jax_disable_most_optimizations` this file did
not finish in 10 minutes.
"""

from __future__ import annotations

import concurrent.futures
import functools
import json

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest
import scipy.optimize
from mujoco import mjx

import envs
from envs import arm
from train.tables import make_start_set

NAMES = ('arm_ring_peg', 'arm_key')
NUM_STEPS = 100
MAX_PENETRATION = 0.005  # m


@functools.cache
def _env(name: str) -> arm.ArmTask:
  return envs.make(name)


def _c_data(env, qpos) -> mujoco.MjData:
  d = mujoco.MjData(env.mj_model)
  d.qpos[:] = qpos
  mujoco.mj_forward(env.mj_model, d)
  return d


def _sites(env, d) -> np.ndarray:
  return d.site_xpos[env.site_ids].ravel() / arm.UNIT


# -- starts for the MJX-vs-C rollouts -----------------------------------------


def _contact_start(env) -> np.ndarray:
  """A resting qpos in contact: C pushes the tool into the task object."""
  m = env.mj_model
  d = mujoco.MjData(m)
  d.qpos[:] = env.goal_qpos
  # Ring: push sideways into the peg. Key: push down onto chamber 2's floor.
  push = ((0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0) if isinstance(env, arm.RingOnPeg)
          else (0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0))
  for _ in range(60):
    d.ctrl[:] = push
    mujoco.mj_step(m, d)
    if d.ncon and d.contact.dist[:d.ncon].min() < -1e-3 * arm.UNIT:
      break
  assert d.ncon > 0, 'the push found no contact'
  return d.qpos.copy()


def _brownian_actions(seed: int) -> np.ndarray:
  """[2, T, 7] N(0, I) actions clipped to the box (A.4), one row per start."""
  rng = np.random.default_rng(seed)
  return np.clip(rng.normal(size=(2, NUM_STEPS, 7)), -1.0, 1.0)


def _rollout_program(env):
  """(tasks [2], actions [2, T, 7]) -> per start (qpos, obs, reward, done)."""

  def run(tasks, actions):
    def one(task, acts):
      state = env.reset(jax.random.PRNGKey(0), task)

      def body(s, a):
        s = env.step(s, a)
        return s, (s.pipeline_state.qpos, s.obs, s.reward, s.done)

      return jax.lax.scan(body, state, acts)[1]

    return jax.vmap(one)(tasks, actions)

  return run


def _c_rollout(env, qpos, actions):
  """([T, nq] qpos, steps in contact) of MuJoCo C; ctrl = action (+-1)."""
  m = env.mj_model
  d = mujoco.MjData(m)
  d.qpos[:] = qpos
  out, touching = np.empty((len(actions), m.nq)), 0
  for t, a in enumerate(actions):
    d.ctrl[:] = a
    mujoco.mj_step(m, d)
    out[t] = d.qpos
    touching += d.ncon > 0
  return out, touching


class _Programs:

  def __init__(self):
    self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=2)
    self._jobs = {}

  def start(self, names) -> None:
    prev = jax.config.read('jax_enable_x64')
    jax.config.update('jax_enable_x64', True)
    try:
      for name in names:
        self._submit(name)
    finally:
      jax.config.update('jax_enable_x64', prev)

  def _submit(self, name):
    if name in self._jobs:
      return
    # Under x64: a float64 model; MJX's step is what is checked against C.
    env = envs.make(name, physics='mjx')
    nq = env.mj_model.nq
    tasks = envs.Task(goal=jp.zeros((2, env.goal_size)),
                      qpos=jp.zeros((2, nq)), qvel=jp.zeros((2, nq)))
    actions = jax.ShapeDtypeStruct((2, NUM_STEPS, env.action_size),
                                   jp.float64)
    lowered = jax.jit(_rollout_program(env)).lower(tasks, actions)
    self._jobs[name] = (env, self._pool.submit(lowered.compile))

  def get(self, name):
    """(float64 env, compiled rollout); call with x64 on."""
    self._submit(name)
    env, job = self._jobs[name]
    return env, job.result()

  def close(self):
    self._pool.shutdown(cancel_futures=True)


_PROGRAMS = _Programs()


@pytest.fixture(scope='module', autouse=True)
def _compile_all(request):
  items = [i for i in request.node.listchain()[0].items if i.module is request.module]
  names = sorted({i.callspec.params['name'] for i in items
                  if 'c_agreement' in i.name and hasattr(i, 'callspec')})
  _PROGRAMS.start(names)
  yield
  _PROGRAMS.close()


# -- the model ---------------------------------------------------------------


@pytest.mark.parametrize('name', NAMES)
def test_registered_task_settings(name):
  env = _env(name)
  cfg = env.config
  assert name in envs.ALL_ENVS
  assert cfg.ctrl_dt == cfg.sim_dt == 0.01 and cfg.n_substeps == 1
  assert cfg.episode_length == 500 and cfg.reward == 'indicator'
  assert env.goal_eps == 0.03 and cfg.start_radius == 0.4
  assert env.action_size == 7
  assert env.goal_size == 3 * len(env.site_names)
  m = env.mj_model
  assert m.opt.timestep == 0.01 and np.all(m.opt.gravity == 0)
  assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER


def test_task_targets_follow_the_original():
  ring, key = _env('arm_ring_peg'), _env('arm_key')
  np.testing.assert_allclose(ring.default_goal(), [0.0, 0.3, -0.4])
  np.testing.assert_allclose(ring.start_center, [0.0, 0.3, -0.4])
  # The key's scene is shifted 0.4 m forward (see KeyInsertionConfig).
  shift = np.array([0.4, 0.0, 0.0])
  want = np.array([[0.0, 0.3, -0.7], [0.0, 0.3, -0.4], [-0.15, 0.3, -0.55]])
  np.testing.assert_allclose(key.config.scene_shift, shift)
  np.testing.assert_allclose(key.default_goal(), (want + shift).ravel(),
                             atol=1e-7)
  np.testing.assert_allclose(key.start_center, [0.4, 0.3, -0.55])


@pytest.mark.parametrize('name', NAMES)
def test_arm_chain(name):
  """PR2's seven joints, axes and link offsets; torque motors of +-1."""
  m = _env(name).mj_model
  names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
           for j in range(m.njnt)]
  assert tuple(names) == arm.JOINTS
  axes = np.array([[0, 0, 1], [0, 1, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0],
                   [0, 1, 0], [1, 0, 0]])
  np.testing.assert_array_equal(m.jnt_axis, axes)
  assert np.all(m.jnt_limited) and np.all(m.jnt_range[:, 0] < m.jnt_range[:, 1])
  np.testing.assert_allclose(m.jnt_range, arm.RANGES)
  # Link offsets (m): lift 0.1 from pan, elbow 0.4, wrist 0.321, tool 0.18.
  offsets = np.linalg.norm(m.body_pos[2:], axis=1) / arm.UNIT
  np.testing.assert_allclose(offsets, [0.1, 0.4, 0.321], atol=1e-9)
  tool = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, 'tool')
  np.testing.assert_allclose(m.site_pos[tool] / arm.UNIT, [0.18, 0, 0])
  np.testing.assert_array_equal(m.actuator_ctrlrange, [[-1.0, 1.0]] * 7)
  np.testing.assert_array_equal(m.actuator_trnid[:, 0], np.arange(7))
  assert m.body_mass.sum() > 8.0  # kg


def _candidate_geom_pairs(m: mujoco.MjModel) -> list[tuple[int, int]]:
  """The geom pairs MuJoCo's collision filter lets through (its
  documentation, "Collision detection"): not in one welded body, not a
  welded parent and child unless one is the world (filterparent), and
  contype / conaffinity compatible; plus explicit <pair>s, minus <exclude>s.
  """
  weld, parent = m.body_weldid, m.body_parentid
  filter_parent = not (m.opt.disableflags
                       & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)
  excluded = {int(sig) for sig in m.exclude_signature}
  pairs = set()
  for g1 in range(m.ngeom):
    for g2 in range(g1 + 1, m.ngeom):
      b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
      w1, w2 = int(weld[b1]), int(weld[b2])
      if w1 == w2:
        continue
      if filter_parent and w1 and w2 and (w1 == weld[parent[w2]]
                                           or w2 == weld[parent[w1]]):
        continue
      if ((b1 << 16) + b2) in excluded or ((b2 << 16) + b1) in excluded:
        continue
      if (m.geom_contype[g1] & m.geom_conaffinity[g2]
          or m.geom_contype[g2] & m.geom_conaffinity[g1]):
        pairs.add((g1, g2))
  pairs.update((int(min(a, b)), int(max(a, b)))
               for a, b in zip(m.pair_geom1, m.pair_geom2))
  return sorted(pairs)


@pytest.mark.parametrize('name', NAMES)
def test_only_the_tool_collides_with_the_task_object(name):
  """Every candidate contact pairs a tool geom with a static one, condim 1."""
  m = _env(name).mj_model
  pairs = _candidate_geom_pairs(m)
  assert pairs
  tool_types = {int(mujoco.mjtGeom.mjGEOM_SPHERE),
                int(mujoco.mjtGeom.mjGEOM_CAPSULE)}
  for g1, g2 in pairs:
    b1, b2 = m.geom_bodyid[g1], m.geom_bodyid[g2]
    assert sorted((b1 == 0, b2 == 0)) == [False, True]  # one static geom
    moving = g2 if b1 == 0 else g1
    assert m.geom_bodyid[moving] == m.nbody - 1  # the gripper's body
    assert m.geom_type[moving] in tool_types
  assert np.all(m.geom_condim == 1)
  # Ring: 8 rim capsules x (peg + table); key: 20 spheres x 7 lock boxes.
  assert len(pairs) == (16 if name == 'arm_ring_peg' else 140)


# -- the goal state ----------------------------------------------------------


@pytest.mark.parametrize('name', NAMES)
def test_goal_state_is_in_the_goal_set(name):
  env = _env(name)
  qpos = np.asarray(env.goal_state_qpos(), float)
  np.testing.assert_array_equal(env.mj_model.key_qpos[0], env.goal_qpos)
  d = _c_data(env, qpos)
  achieved = _sites(env, d)
  goal = np.asarray(env.default_goal())
  assert np.linalg.norm(achieved - goal) < 1e-4
  low, high = env.mj_model.jnt_range.T
  assert np.all(qpos > low + 0.1) and np.all(qpos < high - 0.1)
  # At rest there, nothing penetrates (the ring floats 1 mm above the table,
  # the key's heel 2 mm above chamber 2's floor).
  depth = env.contact_depth(qpos[None])[0]
  assert depth > -MAX_PENETRATION
  assert d.ncon == 0


def _ik(env, targets, q0, ring_flat=False):
  """qpos putting the task sites on `targets` (least squares, C)."""
  m = env.mj_model
  d = mujoco.MjData(m)
  site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, env.site_names[0])

  def residual(q):
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    res = _sites(env, d) - targets
    if ring_flat:
      res = np.concatenate([res, 0.3 * d.site_xmat[site].reshape(3, 3)[:2, 2]])
    return res

  low, high = m.jnt_range.T
  sol = scipy.optimize.least_squares(residual, q0, bounds=(low, high),
                                     xtol=1e-12, ftol=1e-12, gtol=1e-12)
  assert np.abs(sol.fun).max() < 1e-6
  return sol.x


def test_key_insertion_path_is_free_and_shortcuts_are_blocked():
  """Insert along -u, turn clockwise, push, turn back: no penetration; the
  turnless push, a wrong insertion angle and a counter-clockwise first turn
  each collide with the lock (the latter checked 45 deg into the turn)."""
  env = _env('arm_key')
  path = arm.insertion_path(env, steps=6)
  q, depths = np.asarray(env.goal_qpos, float), []
  for targets in path:  # the insertion, reversed from the goal
    q = _ik(env, targets, q)
    depths.append(env.contact_depth(q[None])[0])
  assert min(depths) > -1e-4

  x, y, floor = env.key_targets[0]
  plate2 = floor + env.FLOOR_GAP + env.CHAMBER2 + env.PLATE2 / 2
  plate1 = plate2 + env.PLATE2 / 2 + env.CHAMBER1 + env.PLATE1 / 2
  chamber1 = plate2 + env.PLATE2 / 2 + env.CHAMBER1 / 2
  pose = functools.partial(arm.key_pose_targets, (x, y))
  blocked = {
      'no turn: bit through plate 2': pose(plate2 - 0.005, (-1, 0, 0)),
      'inserted along +v': pose(plate1 - 0.01, (0, 1, 0)),
      'turned counter-clockwise': pose(chamber1 - 0.012,
                                       (-np.sqrt(0.5), -np.sqrt(0.5), 0)),
  }
  for what, targets in blocked.items():
    q = _ik(env, targets, np.asarray(env.goal_qpos, float))
    depth = env.contact_depth(q[None])[0]
    assert depth < -0.003, f'{what}: deepest contact {depth:.4f} m'


def test_ring_slides_down_the_peg_but_not_through_it():
  env = _env('arm_ring_peg')
  q, depths = np.asarray(env.goal_qpos, float), []
  for targets in arm.insertion_path(env, steps=6):
    q = _ik(env, targets, q, ring_flat=True)
    depths.append(env.contact_depth(q[None])[0])
  assert min(depths) > -1e-4
  # Off the axis by more than the clearance, the ring lands on the peg.
  goal = np.asarray(env.default_goal(), float)
  for offset in ((0.012, 0, 0.05), (0, -0.012, 0.1), (0.03, 0.0, 0.1)):
    q = _ik(env, goal + offset, np.asarray(env.goal_qpos, float),
            ring_flat=True)
    assert env.contact_depth(q[None])[0] < -0.003, offset


# -- dynamics ----------------------------------------------------------------


@pytest.mark.parametrize('name', NAMES)
def test_random_torques_move_the_tool_a_few_cm(name):
  """Brownian N(0, I) torques move the free arm several cm in 50 steps and a
  held full torque does not fling it (< 2 m/s)."""
  env = _env(name)
  m = env.mj_model
  tool = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, 'tool')
  rng = np.random.default_rng(0)
  start = np.asarray(env.goal_qpos, float)
  start[1] -= 0.4  # shoulder up, away from the task object
  moved, speed = [], 0.0
  for trial in range(16):
    d = _c_data(env, start)
    p0 = d.site_xpos[tool].copy()
    held = np.sign(rng.uniform(-1, 1, 7))
    for _ in range(50):
      prev = d.site_xpos[tool].copy()
      d.ctrl[:] = (held if trial % 2 else
                   np.clip(rng.normal(size=7), -1.0, 1.0))
      mujoco.mj_step(m, d)
      mujoco.mj_kinematics(m, d)
      speed = max(speed, np.linalg.norm(d.site_xpos[tool] - prev) / 0.01)
    if trial % 2 == 0:
      moved.append(np.linalg.norm(d.site_xpos[tool] - p0))
  moved = np.array(moved) / arm.UNIT
  speed /= arm.UNIT
  print(f'{name}: Brownian tool displacement in 50 steps {moved.mean():.3f} '
        f'm (max {moved.max():.3f}), top speed {speed:.2f} m/s')
  assert 0.015 < moved.mean() < 0.1
  assert speed < 2.0


@pytest.mark.parametrize('name', NAMES)
def test_env_rollout_c_agreement(name, x64):
  """env.reset + 100 env.steps in MJX (float64) against MuJoCo C mj_step.

  From the goal state and from a resting state pressed into contact, with
  Brownian actions. Observed max |qpos_mjx - qpos_c| ~1e-8 (the ring's
  capsule-capsule contacts: MJX adds 1e-6 to 1 - cos^2 of the axes' angle)
  and ~1e-9..1e-15 (the key's sphere-box contacts).
  """
  del x64
  env, run = _PROGRAMS.get(name)
  starts = np.stack([np.asarray(env.goal_qpos, float), _contact_start(env)])
  actions = _brownian_actions(seed=1)
  goal = np.broadcast_to(np.asarray(env.default_goal(), float),
                         (2, env.goal_size))
  tasks = envs.Task(goal=jp.asarray(goal), qpos=jp.asarray(starts),
                    qvel=jp.zeros((2, env.mj_model.nv)))
  qpos, obs, reward, done = jax.device_get(run(tasks, jp.asarray(actions)))
  errs, touching = [], []
  for k in range(2):
    want, steps = _c_rollout(env, starts[k], actions[k])
    errs.append(np.abs(qpos[k] - want).max())
    touching.append(steps)
  # The start-set builder's C engine steps exactly like mj_step here.
  visited, ok = make_start_set.c_brownian_rollout(
      env, mujoco.MjData(env.mj_model), starts[1], actions[1])
  np.testing.assert_allclose(visited, want, rtol=0, atol=1e-12)
  assert ok.all()
  print(f'{name}: max |dqpos| {errs[0]:.1e} (goal start), {errs[1]:.1e} '
        f'(contact start); steps in contact {touching}')
  assert max(errs) <= 1e-6
  assert min(touching) >= 10
  # The goal start succeeds at once; the observation is qpos, qvel, sites,
  # goal, sites - goal.
  assert reward[0, 0] == 1.0 and done[0, 0] == 1.0
  g = env.goal_size
  assert obs.shape == (2, NUM_STEPS, 14 + 3 * g)
  np.testing.assert_array_equal(obs[:, :, :7], qpos)
  np.testing.assert_allclose(obs[:, :, 14 + g:14 + 2 * g],
                             np.broadcast_to(goal[:, None], (2, NUM_STEPS, g)))
  sites, goals = obs[:, :, 14:14 + g], obs[:, :, 14 + g:14 + 2 * g]
  np.testing.assert_allclose(sites - goals, obs[:, :, 14 + 2 * g:],
                             atol=1e-12)
  assert np.isfinite(obs).all()


# -- start-state API -----------------------------------------------------------


@functools.cache
def _start_api(name: str) -> dict:
  env = _env(name)

  def probe(qpos):
    data = jax.vmap(lambda q: mjx.kinematics(
        env.mjx_model, mjx.make_data(env.mjx_model).replace(qpos=q)))(qpos)
    return {'ok': jax.vmap(env.brownian_ok)(data),
            'points': jax.vmap(env.tracked_point)(data),
            'xy': env.start_plot_xy(qpos),
            'engaged': env.engaged(qpos)}

  straight = np.zeros(7)  # the arm straight forward, tool 1 m ahead
  qpos = np.stack([np.asarray(env.goal_qpos), straight]).astype(np.float32)
  return jax.device_get(jax.jit(probe)(jp.asarray(qpos)))


@pytest.mark.parametrize('name', NAMES)
def test_brownian_region_and_plot_coordinates(name):
  env, out = _env(name), _start_api(name)
  np.testing.assert_array_equal(out['ok'], [True, False])
  np.testing.assert_array_equal(out['engaged'], [True, False])
  center = np.asarray(env.start_center)
  assert np.linalg.norm(out['points'][0] - center) <= 0.16  # heel: 0.15 off
  np.testing.assert_allclose(out['xy'], out['points'][:, [0, 2]])
  assert out['xy'].shape == (2, 2)
  task = env.sample_task(jax.random.PRNGKey(0))
  np.testing.assert_array_equal(task.qpos, env.goal_state_qpos())
  np.testing.assert_array_equal(task.qvel, np.zeros(7))
  np.testing.assert_array_equal(task.goal, env.default_goal())


@pytest.mark.optimized  # runs kinematics on 300 stored starts
@pytest.mark.parametrize('name', NAMES)
def test_stored_rho0_start_set(name):
  env = _env(name)
  starts = env.rho0_starts()
  assert starts.dtype == np.float32 and starts.ndim == 2
  assert starts.shape[0] >= 5000 and starts.shape[1] == 7
  assert np.isfinite(starts).all()
  np.testing.assert_array_equal(env.rho0_starts(100), starts[:100])
  low, high = env.mj_model.jnt_range.T
  assert np.all((starts >= low - 1e-3) & (starts <= high + 1e-3))
  assert len(np.unique(starts, axis=0)) == len(starts)
  with np.load(arm.start_set_path(name)) as f:
    meta = json.loads(str(f['meta']))
  assert meta['env'] == name and 'command' in meta and 'seed' in meta
  # A sample: feasible (shallow contacts, inside the region), and spread.
  sample = starts[:300]
  assert env.contact_depth(sample).min() > -MAX_PENETRATION
  points = np.asarray(jax.jit(env.tracked_points)(jp.asarray(sample)))
  dist = np.linalg.norm(points - np.asarray(env.start_center), axis=1)
  assert dist.max() <= env.config.start_radius + 1e-6
  spread = np.linalg.norm(points - points.mean(0), axis=1).mean()
  assert spread > 0.02


@pytest.mark.optimized  # collision checks on 2000 stored starts
@pytest.mark.parametrize('name', NAMES)
def test_stored_rho0_set_mostly_leaves_the_task_object(name):
  """As A.16's sets: most starts have the tool off the task object (thesis:
  86% of the ring starts, 78% of the key starts) and few already succeed."""
  env = _env(name)
  sample = jp.asarray(env.rho0_starts(2000))
  engaged = np.asarray(jax.jit(env.engaged)(sample))
  assert np.mean(~engaged) > 0.5


def test_start_set_builder_c_engine():
  """A tiny run of train/tables/make_start_set.py's procedure with the C engine."""
  qpos, stats = make_start_set.build(
      'arm_ring_peg', num=40, horizon=100, seed=0, engine='c', rollouts=4,
      rounds=2, record_every=5, num_seeds=1, log=lambda *_: None)
  assert qpos.shape == (40, 7) and qpos.dtype == np.float32
  assert len(np.unique(qpos, axis=0)) == 40
  assert stats['kept'] == 40 and stats['feasible'] >= 40
  env = _env('arm_ring_peg')
  assert env.contact_depth(qpos).min() > -MAX_PENETRATION
  assert 0.0 <= stats['engaged_frac'] <= 1.0
  assert stats['tracked_dist_max'] <= env.config.start_radius


def test_cell_uniform_draws_a_lone_cell_as_often_as_a_crowded_one():
  points = np.concatenate([np.zeros((999, 3)), np.ones((1, 3))])
  picks = make_start_set.cell_uniform(np.random.default_rng(0), points,
                                      cell=0.02, num=4000)
  assert abs(np.mean(picks == 999) - 0.5) < 0.03


def test_start_set_cli_rejects_a_nonpositive_cell(tmp_path, capsys):
  out = tmp_path / 'set.npz'
  with pytest.raises(SystemExit):
    make_start_set.main(['arm_key', '--out', str(out), '--cell', '0'])
  assert '--cell must be > 0' in capsys.readouterr().err
  assert not out.exists()


@pytest.mark.slow  # 45-80 s on one CPU core
def test_cell_seeding_takes_the_key_out_of_the_lock():
  """Why the stored key set seeds from cells: with the same budget, seeds
  drawn uniformly from the pool keep every state in the lock, while seeds
  uniform over the heel's occupied cells find the way out."""
  def engaged_frac(seed_from):
    _, stats = make_start_set.build(
        'arm_key', num=2000, horizon=1000, seed=0, engine='c', rollouts=64,
        rounds=8, record_every=20, num_seeds=64, calls=5,
        seed_from=seed_from, log=lambda *_: None)
    return stats['engaged_frac']

  assert engaged_frac('pool') > 0.95
  assert engaged_frac('cells') < 0.85


@pytest.mark.slow
def test_start_set_builder_mjx_engine():
  """The same with the curriculum's own (MJX) SampleNearby."""
  qpos, stats = make_start_set.build(
      'arm_ring_peg', num=40, horizon=100, seed=0, engine='mjx', rollouts=4,
      rounds=2, record_every=5, num_seeds=4, log=lambda *_: None)
  assert qpos.shape == (40, 7) and stats['kept'] == 40
