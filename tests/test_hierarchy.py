"""Tests of managers over frozen skills: the hierarchized env and its presets."""

from __future__ import annotations

import contextlib
import hashlib
import io

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
import tolerances
from mjx_scales import agent, hierarchy, networks, skills
from train import cli, presets
from train.presets import hier as hier_presets
from train.errors import UsageError

T = 4


def _scripted_skill(obs, latent, key):
  """A deterministic skill: z sets the action's sign pattern."""
  del obs, key
  return jnp.where(latent % 2 == 0, 1.0, -1.0) * jnp.array([0.7, -0.4])


def test_one_manager_step_is_switch_time_skill_steps():
  robot = envs.make('swimmer', sim_dt=0.01)
  env = hierarchy.SkillEnv(robot, _scripted_skill, 2, T)
  assert env.action_size == 2 and env.dt == pytest.approx(T * robot.dt)
  state = jax.jit(env.reset)(jax.random.PRNGKey(0))
  high = jax.jit(env.step)(state, jnp.array(1))
  low, total, body_scale, q_scale = state, 0.0, 0.0, 0.0
  step = jax.jit(robot.step)
  for _ in range(T):
    low = step(low, _scripted_skill(None, 1, None))
    total += float(low.reward)
    body_scale = max(body_scale, float(jnp.max(jnp.abs(low.data.xpos))))
    q_scale = max(q_scale, float(jnp.max(jnp.abs(low.data.qpos))))
  # The two paths (one scan, T jitted steps) differ by rounding: qpos after
  # T * n_substeps integrator steps at the scale of qpos; each reward is
  # |CoM_t - CoM_(t-1)| / ctrl_dt, a difference of two CoMs that round at
  # the body positions' scale, over ctrl_dt.
  substeps = T * robot.config.n_substeps
  np.testing.assert_allclose(high.data.qpos, low.data.qpos,
                             atol=tolerances.atol(q_scale, substeps))
  np.testing.assert_allclose(
      high.reward, total,
      atol=tolerances.atol(body_scale / robot.config.ctrl_dt, 2 * T))
  assert float(high.done) == 0.0
  # Another latent, another motion.
  other = jax.jit(env.step)(state, jnp.array(0))
  assert not np.allclose(other.data.qpos, high.data.qpos)


def test_an_episode_that_ends_inside_a_manager_step_freezes():
  goal_env = envs.make('point_2d')
  env = hierarchy.SkillEnv(goal_env, _scripted_skill, 2, T,
                           agent_obs_size=4)
  qpos, qvel = goal_env.sample_start(jax.random.PRNGKey(0))
  # The goal where the point already is: the first low-level step succeeds.
  task = envs.Task(goal=qpos[:2], qpos=qpos, qvel=qvel)
  state = jax.jit(env.reset)(jax.random.PRNGKey(0), task)
  out = jax.jit(env.step)(state, jnp.array(0))
  first = jax.jit(goal_env.step)(state, _scripted_skill(None, 0, None))
  assert float(out.done) == 1.0 and float(out.reward) == 1.0
  # One low-level step inside the scan against the same step alone: the
  # same rounding chain of n_substeps integrator steps, fused differently.
  np.testing.assert_allclose(
      out.data.qpos, first.data.qpos,
      atol=tolerances.atol(float(jnp.max(jnp.abs(first.data.qpos))),
                           goal_env.config.n_substeps))


def test_snn_and_multi_policy_skills_act_as_their_networks():
  obs_size, act_size, k = 5, 2, 3
  obs = jax.random.normal(jax.random.PRNGKey(0), (obs_size,))
  snn = networks.ActorCritic(networks.snn_policy(obs_size, act_size, k),
                             networks.value_net(obs_size + k))
  params = agent.init_params(snn, obs_size + k, jax.random.PRNGKey(1))
  act = hierarchy.snn_skill(snn, params, k, deterministic=True)
  # Means of order 1 after one MLP pass (default hidden 64, 64) on the
  # bilinear input [o, z, o (x) z].
  tol = tolerances.atol(
      1.0, tolerances.mlp_ops(obs_size + k + obs_size * k, (64, 64)))
  for z in range(k):
    want = agent.dist_params(snn, params, skills.with_latent(
        obs, jnp.array(z), k))['mean']
    np.testing.assert_allclose(act(obs, jnp.array(z), None), want, atol=tol)
  single = networks.ActorCritic(networks.snn_policy(obs_size, act_size, 1),
                                networks.value_net(obs_size + 1))
  each = [agent.init_params(single, obs_size + 1, jax.random.PRNGKey(s))
          for s in range(k)]
  stacked = jax.tree.map(lambda *p: jnp.stack(p), *each)
  act = hierarchy.multi_policy_skill(single, stacked, deterministic=True)
  for z in range(k):
    want = agent.dist_params(single, each[z], skills.with_latent(
        obs, jnp.array(0), 1))['mean']
    np.testing.assert_allclose(act(obs, jnp.array(z), None), want,
                               atol=tol)


def _launch(*argv):
  out, err = io.StringIO(), io.StringIO()
  with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
    code = cli.main(list(argv))
  return code, err.getvalue()


_TINY_SNN = ('--num_envs', '4', '--horizon', '6', '--sim_dt', '0.01',
             '--hidden', '8', '--value_hidden', '8')


@pytest.fixture(scope='module')
def skill_run(tmp_path_factory, module_fast_compile):
  """A one-iteration snn_swimmer run folder."""
  del module_fast_compile
  run_dir = tmp_path_factory.mktemp('skills') / 'snn'
  code, err = _launch('snn_swimmer', *_TINY_SNN, '--iterations', '1',
                      '--run-dir', str(run_dir))
  assert code == 0, err
  return run_dir


def _folder_hashes(path):
  return {str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
          for p in sorted(path.rglob('*')) if p.is_file()}


def _skill_params(skill_run):
  from train import evaluate  # pylint: disable=import-outside-toplevel
  return evaluate.load_run_state(skill_run, 1, verb='load skills from')[
      4].params


def test_a_manager_trains_over_a_runs_frozen_skills(skill_run):
  files_before = _folder_hashes(skill_run)
  skills_before = _skill_params(skill_run)
  config = presets.PRESETS['hier_snn_swimmer_gather'](
      task='swimmer', skill_run=str(skill_run), num_envs=3, horizon=2,
      switch_time=3, hidden=(8,), value_hidden=(8,))
  exp = presets.build_experiment(config)
  # The loaded checkpoint is pinned, so a resume gets the same skills.
  assert exp.config.skills.checkpoint == 1
  assert exp.env_steps_per_iteration == 3 * 2 * 3
  state = jax.jit(exp.init)(jax.random.PRNGKey(0))
  new, metrics = jax.jit(exp.step)(state)
  assert int(new.iteration) == 1
  assert np.isfinite(float(metrics['return']))
  assert float(metrics['episode_steps']) == 2.0  # manager steps
  # `python -m train evaluate`'s measure: the task return of fresh
  # episodes of the env's own tasks, the one test point.
  fresh = jax.jit(exp.evaluate, static_argnums=(2, 3))(
      new, jax.random.PRNGKey(1), 3, True)
  assert fresh.shape == (1,) and np.isfinite(float(fresh[0]))
  logits = new.params.policy['params']['Dense_1']['kernel']
  assert logits.shape == (8, 6)  # the manager picks one of 6 skills
  # The skills stay frozen: the manager's train state holds none of their
  # weights (so no update reaches them), and the run they come from is
  # bitwise as it was.
  skill_shapes = {x.shape for x in jax.tree.leaves(skills_before.policy)
                  if x.ndim == 2}
  assert skill_shapes and not skill_shapes & {
      x.shape for x in jax.tree.leaves(new) if hasattr(x, 'shape')}
  assert _folder_hashes(skill_run) == files_before
  jax.tree.map(np.testing.assert_array_equal, _skill_params(skill_run),
               skills_before)


def test_bad_skill_runs_fail_in_one_line(skill_run, tmp_path):
  config = presets.PRESETS['hier_multi_policy_swimmer_gather'](
      task='swimmer', skill_run=str(skill_run))
  with pytest.raises(UsageError, match='sweep'):
    hier_presets.load_skills(config)
  with pytest.raises(ValueError, match='not a run folder'):
    presets.PRESETS['hier_snn_swimmer_gather'](
        skill_run=str(tmp_path)).validate()
  code, err = _launch('hier_snn_swimmer_gather', '--run-dir',
                      str(tmp_path / 'x'))
  assert code != 0 and 'skill_run' in err and len(err.strip().splitlines()) == 1


def test_fig_2_6_exploration_runs_over_a_runs_skills(skill_run, tmp_path):
  from train.plots import skill_exploration  # pylint: disable=import-outside-toplevel
  out, summary = tmp_path / 'fig.png', tmp_path / 'summary.json'
  with contextlib.redirect_stdout(io.StringIO()):
    code = skill_exploration.main([
        '--skill-run', str(skill_run), '--out', str(out), '--steps', '12',
        '--switch-time', '3', '--rollouts', '2', '--json', str(summary)])
  assert code == 0 and out.is_file()
  import json  # pylint: disable=import-outside-toplevel
  result = json.loads(summary.read_text())
  assert result['low_level_steps'] == 12 and len(result['farthest_m']) == 2
  # 12 steps barely move the swimmer: the origin's cell at least.
  assert all(c >= 1 for c in result['visited_cells_m2'])
