"""physics='c' (MuJoCo C behind a host callback) against physics='mjx'.

Every registered task, float64, from the same keys with the same fixed
random actions: qpos within 1e-6, and the observation, reward, success and
termination agree, as do the derived fields C fills in (body and site poses,
subtree_com, ...). The MJX side compiles a float64 reset-plus-steps program
per task, 10-40 s each on 2 CPU cores: the default suite checks one task per
robot and scene for `FEW_STEPS` steps, and `-m slow` every task for 100.
Also: C results do not depend on the thread count, the default follows the
device, C stepping works under `vmap` over seeds inside one program, MJX's
segment contacts (with envs/mjx_import.py's unbiased helpers) are MuJoCo
C's, and a SIGKILLed `physics=c` launcher resumes bit-identically (slow).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import jax
import jax.numpy as jp
import mujoco
import numpy as np
import pytest

import envs
from envs import c_physics
from envs import mjx_import
from train import cli, configs, metrics_log, presets, registry, runner

NUM_STEPS = 100
FEW_STEPS = 10
HOLD = 10  # actions are held for HOLD steps so the agents travel
BATCH = 2
# The default suite's task (the Ant's floor and wall contacts); the rest,
# and 100 steps of it, with -m slow.
DEFAULT = ('ant_u_maze',)
# Where MJX itself departs from MuJoCo C by more than 1e-6 within 100 steps
# (measured: the C backend matches a plain mj_step loop to 2e-15 there).
# The N-d points' Newton solver runs 1 iteration, whose result depends on
# the implementation once a joint limit is violated: 7e-5 apart after a
# limit hit at step 30.
MJX_DIVERGES = {n: 'MJX and C differ on a violated joint limit with 1 '
                   'Newton iteration' for n in ('point_4d', 'point_5d',
                                                'point_6d')}


def _param(name: str):
  marks = [] if name in DEFAULT else [pytest.mark.slow]
  if name in MJX_DIVERGES:
    marks.append(pytest.mark.xfail(reason=MJX_DIVERGES[name], strict=True))
  return pytest.param(name, marks=marks)


TASKS = [_param(n) for n in envs.ALL_ENVS]
REPO = pathlib.Path(__file__).resolve().parent.parent
# Fields MJX's and C's solvers reach to their own tolerance (the constraint
# force and the accelerations it sets), compared loosely; the rest tightly.
SOLVER_FIELDS = ('qacc', 'qacc_warmstart', 'qfrc_constraint', 'qfrc_smooth',
                 'qacc_smooth', 'act_dot', 'actuator_length')
# MJX adds the fluid forces into qfrc_passive and leaves qfrc_fluid zero;
# C fills both (qfrc_passive, which holds them, is compared).
MJX_LEAVES_ZERO = ('qfrc_fluid',)


def _actions(env, steps: int, key) -> jax.Array:
  held = jax.random.uniform(key, (-(-steps // HOLD), BATCH, env.action_size),
                            minval=-1.0, maxval=1.0)
  return jp.repeat(held, HOLD, axis=0)[:steps]


def _run(env, steps: int):
  """(per-step qpos, obs, reward, success, done; the final data)."""

  @jax.jit
  def run(keys, actions):
    state = jax.vmap(env.reset)(keys)

    def body(s, a):
      # Under x64 some rewards come out float64 after a float32 reset.
      s = jax.tree.map(lambda new, old: new.astype(old.dtype),
                       jax.vmap(env.step)(s, a), s)
      return s, (s.pipeline_state.qpos, s.obs, s.reward, s.info['success'],
                 s.done)

    state, out = jax.lax.scan(body, state, actions)
    return out, state.pipeline_state

  keys = jax.random.split(jax.random.PRNGKey(3), BATCH)
  return jax.device_get(run(keys, _actions(env, steps, jax.random.PRNGKey(4))))


def _compare(name: str, steps: int) -> None:
  """C against MJX with MJX's closest points on segments unbiased
  (envs/mjx_import.py): released MJX adds 1e-6 to their denominators, which
  parts the arm's capsule and sphere contacts from C's by 1.5e-6 (ring) to
  3e-6 (key) in joint speeds over 100 steps, more than this check allows."""
  prev = jax.config.read('jax_enable_x64')
  jax.config.update('jax_enable_x64', True)
  try:
    with mjx_import.unbiased_segment_points():
      (c, c_data), (m, m_data) = [_run(envs.make(name, physics=p), steps)
                                  for p in ('c', 'mjx')]
  finally:
    jax.config.update('jax_enable_x64', prev)
  qpos_c, obs_c, reward_c, success_c, done_c = c
  qpos_m, obs_m, reward_m, success_m, done_m = m
  assert qpos_c.dtype == np.float64
  err = np.abs(qpos_c - qpos_m).max()
  print(f'{name}: max |qpos_c - qpos_mjx| over {steps} steps = {err:.2e}')
  assert err <= 1e-6
  np.testing.assert_allclose(obs_c, obs_m, rtol=1e-6, atol=1e-6)
  np.testing.assert_allclose(reward_c, reward_m, rtol=1e-6, atol=1e-6)
  np.testing.assert_array_equal(success_c, success_m)
  np.testing.assert_array_equal(done_c, done_m)
  for field in c_physics.public_fields(c_data):
    if field in c_physics.NOT_COMPUTED + MJX_LEAVES_ZERO:
      continue
    a = np.asarray(getattr(c_data, field), np.float64)
    b = np.asarray(getattr(m_data, field), np.float64)
    scale = 1.0 + np.abs(b).max() if b.size else 1.0
    tol = 1e-4 * scale if field in SOLVER_FIELDS else 1e-6 * scale
    assert np.abs(a - b).max(initial=0.0) <= tol, field


@pytest.mark.parametrize('name', TASKS)
def test_c_matches_mjx(name):
  # The default suite's few steps; -m slow: all tasks, 100 steps.
  _compare(name, FEW_STEPS if name in DEFAULT else NUM_STEPS)


@pytest.mark.slow
@pytest.mark.parametrize('name', DEFAULT)
def test_c_matches_mjx_100_steps(name):
  _compare(name, NUM_STEPS)


# Mocap bodies and rays, sites, 50 substeps of fluid and walls; the rest
# with -m slow.
REPLAYED = ('peg_insertion', 'arm_key', 'swimmer_gather')


@pytest.mark.parametrize('name', [
    n if n in REPLAYED else pytest.param(n, marks=pytest.mark.slow)
    for n in envs.ALL_ENVS])
def test_c_step_is_mj_step(name):
  """Every task: each C env step, replayed from its recorded state with a
  plain MuJoCo C mj_step loop, gives the same state to float64 rounding."""
  prev = jax.config.read('jax_enable_x64')
  jax.config.update('jax_enable_x64', True)
  try:
    env = envs.make(name, physics='c')
    steps = 3

    @jax.jit
    def run(key, actions):
      state = env.reset(key)

      def body(s, a):
        s2 = jax.tree.map(lambda new, old: new.astype(old.dtype),
                          env.step(s, a), s)
        # The state that was stepped (ctrl set by the action), and after.
        return s2, (s.data, s2.data.ctrl, s2.data.qpos)

      return jax.lax.scan(body, state, actions)[1]

    actions = jax.random.uniform(jax.random.PRNGKey(1),
                                 (steps, env.action_size), minval=-1.0,
                                 maxval=1.0)
    before, ctrl, qpos = jax.device_get(run(jax.random.PRNGKey(0),
                                                  actions))
  finally:
    jax.config.update('jax_enable_x64', prev)
  m = env.mj_model
  d = mujoco.MjData(m)
  for t in range(steps):
    for field, _ in c_physics.state_layout(m):
      value = np.asarray(getattr(before, field)[t])
      if field == 'time':
        d.time = float(value)
      else:
        getattr(d, field)[...] = value
    d.ctrl[:] = ctrl[t]
    for _ in range(env.config.n_substeps):
      mujoco.mj_step(m, d)
    # qpos: _post_step hooks may change qvel (the N-d points clip it). The
    # reset casts a float32 start (the arm's) to the model's dtype.
    eps = 1e-12 if qpos.dtype == np.float64 else 1e-6
    np.testing.assert_allclose(d.qpos, qpos[t], rtol=0,
                               atol=eps * (1 + np.abs(qpos[t]).max()))


def test_state_rows_are_mj_get_state():
  """The packed row order is mj_getState's (peg insertion has mocap)."""
  m = envs.make('peg_insertion', physics='c').mj_model
  d = mujoco.MjData(m)
  rng = np.random.default_rng(0)
  for field, _ in c_physics.state_layout(m):
    if field == 'time':
      d.time = 0.5
    else:
      getattr(d, field)[...] = rng.normal(size=getattr(d, field).shape)
  row = np.empty(mujoco.mj_stateSize(m, c_physics.INTEGRATION))
  mujoco.mj_getState(m, d, row, c_physics.INTEGRATION)
  packed = np.concatenate([np.ravel(getattr(d, f))
                           for f, _ in c_physics.state_layout(m)])
  np.testing.assert_array_equal(row, packed)


def test_thread_count_does_not_change_results():
  """1 and 2 threads, bit for bit, on the Ant's contacts."""
  env = envs.make('ant_u_maze', physics='c')
  run = jax.jit(lambda keys, actions: _scan(env, keys, actions))
  keys = jax.random.split(jax.random.PRNGKey(0), 8)
  actions = jax.random.uniform(jax.random.PRNGKey(1), (30, 8, 8),
                               minval=-1.0, maxval=1.0)
  results = []
  for threads in (1, 2):
    env.c_physics.nthread = threads
    results.append(jax.device_get(run(keys, actions)))
  for a, b in zip(jax.tree.leaves(results[0]), jax.tree.leaves(results[1])):
    np.testing.assert_array_equal(a, b)
  assert np.abs(results[0][-1][-1] - results[0][-1][0]).max() > 0.01  # moved


def _scan(env, keys, actions):
  state = jax.vmap(env.reset)(keys)

  def body(s, a):
    s = jax.vmap(env.step)(s, a)
    return s, s.pipeline_state.qpos

  return jax.lax.scan(body, state, actions)[1]


def test_vmapped_seeds_match_one_by_one():
  """A vmap over seeds of a scan of vmapped C steps: one program, and each
  seed's result equals running it alone."""
  env = envs.make('point_g_maze', physics='c')
  actions = jax.random.uniform(jax.random.PRNGKey(1), (3, 20, 4, 2),
                               minval=-1.0, maxval=1.0)
  keys = jax.vmap(lambda k: jax.random.split(k, 4))(
      jax.random.split(jax.random.PRNGKey(0), 3))
  run = jax.jit(lambda k, a: _scan(env, k, a))
  swept = jax.jit(jax.vmap(lambda k, a: _scan(env, k, a)))(keys, actions)
  for seed in range(3):
    np.testing.assert_array_equal(swept[seed], run(keys[seed], actions[seed]))
  assert np.abs(swept[:, -1] - swept[:, 0]).max() > 0.1


def test_default_follows_the_device():
  want = 'c' if jax.default_backend() == 'cpu' else 'mjx'
  assert c_physics.resolve('auto') == want
  assert envs.make('point_g_maze').config.physics == want
  # The contact-free point mass keeps MJX, which is faster there.
  assert envs.make('point_2d').config.physics == 'mjx'
  assert c_physics.resolve('auto', mjx_faster_on_cpu=True) == 'mjx'
  assert envs.make('point_2d', physics='c').c_physics is not None
  assert envs.make('point_g_maze', physics='mjx').c_physics is None
  with pytest.raises(ValueError, match='unknown physics'):
    envs.make('point_2d', physics='bullet')


# -- the launcher ------------------------------------------------------------

_TINY_PPO = dict(num_envs=8, horizon=20, policy_iterations=1, num_goals=8,
                 num_new_goals=8, eval_every=2, hidden='8,8',
                 value_hidden='8,8', physics='c')


def _records(run_dir) -> list[dict]:
  lines = (run_dir / 'metrics.jsonl').read_text().splitlines()
  return [{k: v for k, v in json.loads(line).items()
           if k not in metrics_log.WALL_CLOCK_FIELDS} for line in lines]


def _launch(*argv: str) -> int:
  with contextlib.redirect_stdout(io.StringIO()):
    return cli.main(list(argv))


def test_killed_c_run_resumes_bit_identical(tmp_path):
  """A physics=c run stopped past a checkpoint as a kill would leave it,
  resumed by the launcher, writes the straight run's metrics bit for bit;
  config.json names the backend."""
  flags = [a for k, v in _TINY_PPO.items() for a in (f'--{k}', str(v))]
  common = ['--iterations', '4', '--checkpoint-every', '2', '--plot-every',
            '0']
  straight = tmp_path / 'straight'
  assert _launch('point_ppo', *flags, *common, '--run-dir', str(straight)) == 0
  record = json.loads((straight / 'config.json').read_text())
  assert record['config']['env']['physics'] == 'c'

  killed = tmp_path / 'killed'
  config = configs.apply_overrides(
      presets.PRESETS['point_ppo'](), {k: str(v) for k, v in _TINY_PPO.items()},
      'point_ppo')
  exp = presets.build_experiment(config)
  options = runner.RunOptions(iterations=4, checkpoint_every=2, plot_every=0)
  result = runner.run(exp, killed, options, preset='point_ppo', stop_after=3,
                      out=io.StringIO())
  assert result.status == 'stopped' and len(_records(killed)) == 3
  assert _launch('--resume', str(killed)) == 0
  launches = json.loads((killed / 'config.json').read_text())['launches']
  assert [l['start_iteration'] for l in launches] == [0, 2]
  assert _records(killed) == _records(straight)


def _train(*argv: str) -> subprocess.Popen:
  """`python -m train ...` in a subprocess (the repository on its path)."""
  path = os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH'))
                         if p)
  return subprocess.Popen([sys.executable, '-m', 'train', *argv], cwd=REPO,
                          env=dict(os.environ, PYTHONPATH=path),
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _final_state(run_dir) -> tuple[int, dict]:
  """(step, {leaf path: array}) of the run's latest checkpoint, read with
  Orbax directly."""
  import orbax.checkpoint as ocp  # pylint: disable=g-import-not-at-top
  step = max(int(p.name) for p in (run_dir / 'checkpoints').iterdir()
             if p.name.isdigit())
  tree = ocp.StandardCheckpointer().restore(
      run_dir / 'checkpoints' / str(step) / 'default')
  return step, {jax.tree_util.keystr(p): np.asarray(v)
                for p, v in jax.tree_util.tree_leaves_with_path(tree)}


@pytest.mark.slow
def test_sigkilled_c_launcher_resumes_bit_identical(tmp_path):
  """`python -m train point_ppo --physics c` SIGKILLed after its first
  checkpoint past the start, then resumed: its metrics and final checkpoint
  are an uninterrupted run's, bit for bit (6.5 min on 2 cores shared with
  other jobs, 2026-12-21: each launch compiles the C program again, which
  JAX does not cache)."""
  flags = [a for k, v in _TINY_PPO.items() for a in (f'--{k}', str(v))]
  common = ['point_ppo', *flags, '--iterations', '12', '--checkpoint-every',
            '2', '--plot-every', '0']
  straight, killed = tmp_path / 'straight', tmp_path / 'killed'
  # Both compile at once; the straight run is left alone.
  straight_proc = _train(*common, '--run-dir', str(straight))
  proc = _train(*common, '--run-dir', str(killed))
  first = killed / 'checkpoints' / '2'
  deadline = time.time() + 600
  try:
    while not first.exists() and proc.poll() is None:
      assert time.time() < deadline, 'no checkpoint 2 in 10 min'
      time.sleep(0.01)
    assert proc.poll() is None, proc.stderr.read().decode()
    proc.send_signal(signal.SIGKILL)
  finally:
    proc.wait()
  assert proc.returncode == -signal.SIGKILL
  lines = len(_records(killed))
  assert 2 <= lines < 12, lines  # killed mid-run
  _, err = straight_proc.communicate(timeout=600)
  assert straight_proc.returncode == 0, err.decode()
  resumed = _train('--resume', str(killed))
  _, err = resumed.communicate(timeout=600)
  assert resumed.returncode == 0, err.decode()
  launches = json.loads((killed / 'config.json').read_text())['launches']
  assert launches[1]['start_iteration'] >= 2
  assert json.loads((killed / 'config.json').read_text())['config']['env'][
      'physics'] == 'c'
  assert _records(killed) == _records(straight)
  (step_a, state_a), (step_b, state_b) = (_final_state(killed),
                                          _final_state(straight))
  assert step_a == step_b == 12 and state_a.keys() == state_b.keys()
  for name, value in state_a.items():
    np.testing.assert_array_equal(value, state_b[name], err_msg=name)


def test_every_preset_takes_physics():
  for name, cls in presets.PRESETS.items():
    config = configs.apply_overrides(cls(), {'physics': 'c'}, name)
    assert config.physics == 'c', name
  resolved = registry.resolve_physics(presets.PRESETS['point_ppo']())
  assert resolved.physics == 'mjx'
  resolved = registry.resolve_physics(presets.PRESETS['brownian_gmaze']())
  assert resolved.physics == c_physics.resolve('auto')


# -- MJX's segment closest points (envs/mjx_import.py) ------------------------


def _c_contacts(first: str, rng, count: int = 32):
  """Segment ends [count, 12] of random poses of geom `first` against a
  capsule (half-length 2, radius 0.5) where MuJoCo C finds one contact, and
  that contact's [count, 7] dist, pos and normal."""
  m = mujoco.MjModel.from_xml_string(f"""
<mujoco><worldbody>
  <body><freejoint/><geom {first}/></body>
  <body><freejoint/><geom type="capsule" size="0.5 2"/></body>
</worldbody></mujoco>""")
  d = mujoco.MjData(m)
  ends, contacts = [], []
  while len(contacts) < count:
    quats = rng.normal(size=(2, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    d.qpos[:] = np.concatenate([np.zeros(3), quats[0],
                                rng.uniform(-2, 2, 3), quats[1]])
    mujoco.mj_kinematics(m, d)
    mujoco.mj_collision(m, d)
    if d.ncon != 1:  # none, or C's two-point case of near-parallel axes
      continue
    axes = d.geom_xmat.reshape(-1, 3, 3)[:, :, 2]
    half = m.geom_size[:, 1] * (m.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE)
    ends.append(np.concatenate(
        [d.geom_xpos[g] + s * axes[g] * half[g] for g in (0, 1)
         for s in (-1, 1)]))
    c = d.contact[0]
    contacts.append(np.concatenate([[c.dist], c.pos, c.frame[:3]]))
  return np.array(ends), np.array(contacts)


@pytest.mark.parametrize('first', ('capsule', 'sphere'))
def test_segment_contacts_are_mujoco_cs(first):
  """Capsule-capsule and sphere-capsule contact points, normals and depths
  from MJX's segment helpers (unbiased ones in place, envs/mjx_import.py)
  are MuJoCo C's to float64 rounding; MJX's own are 1e-6 off relative to
  the geoms' size (what the ring's rims and the key's spheres showed)."""
  from mujoco.mjx._src import collision_primitive, math  # pylint: disable=g-import-not-at-top
  geom = ('type="capsule" size="0.5 3"' if first == 'capsule'
          else 'type="sphere" size="0.5"')
  ends, want = _c_contacts(geom, np.random.default_rng(0))
  name = ('closest_segment_to_segment_points' if first == 'capsule'
          else 'closest_segment_point')

  def contact(pose):
    a0, a1, b0, b1 = pose.reshape(4, 3)
    if first == 'capsule':
      p1, p2 = getattr(math, name)(a0, a1, b0, b1)
    else:
      p1, p2 = a0, getattr(math, name)(b0, b1, a0)
    dist, pos, normal = collision_primitive._sphere_sphere(  # pylint: disable=protected-access
        p1, 0.5, p2, 0.5)
    return jp.concatenate([dist[None], pos, normal])

  released = getattr(math, name)
  prev = jax.config.read('jax_enable_x64')
  jax.config.update('jax_enable_x64', True)
  try:
    # Traced inside the context, the helpers (and those they call) are the
    # unbiased ones; outside, MJX's own.
    with mjx_import.unbiased_segment_points() as unbiased:
      assert unbiased
      exact = np.asarray(jax.jit(jax.vmap(contact))(jp.asarray(ends)))
    assert getattr(math, name) is released  # the context puts MJX back
    own = np.asarray(jax.jit(jax.vmap(contact))(jp.asarray(ends)))
  finally:
    jax.config.update('jax_enable_x64', prev)
  got = {'exact': exact, 'mjx': own}
  errors = {k: np.abs(v - want).max() for k, v in got.items()}
  print(f'{first}-capsule contacts against C: {errors}')
  assert errors['exact'] < 1e-12
  assert errors['mjx'] > 1e-8
