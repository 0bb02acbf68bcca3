"""Tuned against untuned MJX models: behaviour under fixed policies, and speed.

For each task, in one process, the model before (`mjx_tuning=False`) and
after (`mjx_tuning=True`) its MJX performance settings (envs/tuning.py):

  behaviour  `--seeds` runs of `--batch` episodes of `--steps` control steps
             from the task's default reset, per policy:
               zero      zero action from the default start with joint
                         velocities qvel ~ N(0, 0.1^2), so runs differ (the
                         Ant's resting stance, the arm held in the lock);
               random    uniform actions in [-1, 1];
               scripted  peg insertion's model-based insertion (hover over
                         the estimated hole, then push), or the block
                         pusher's and the Fetch tasks' scripted experts
                         (`envs.experts`), from their default tasks.
             Statistics per run, then mean and standard deviation over runs:
               height_p05/p50/p95  torso height (qpos[2]) over the steps
                         before the first fall (the Ant family);
               fall      fraction of episodes whose torso left z_range;
               success   fraction of episodes that reached success;
               success_steps  fraction of steps in success (the arm tasks
                         start in the goal set; the peg stays inserted);
               travel    mean |x_T - x_0| of the task's point (CoM, tool
                         site, peg tip) after `--steps` steps;
               contacts  mean number of touching contacts (dist < 0).
             `z` is the tuned-minus-untuned difference over its standard
             error, sqrt((s_a^2 + s_b^2) / seeds): |z| < 3 is within noise.
  speed      physics steps/s of vmapped raw `mjx.step` under uniform random
             controls at `--speed-batch` envs from the default start
             (median of 3 timed calls, before's and after's interleaved).

Usage (CPU, 2 cores; a GPU takes e.g. --batch 4096 --steps 500):
  python benchmarks/physics_tuning.py --tasks ant_u_maze,arm_key \
      --batch 32 --steps 100 --seeds 4 --speed-batch 128 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from train import xla_workarounds  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jp  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import mjx  # noqa: E402

import envs  # noqa: E402
from envs import ant, arm, block_pusher, ego_ant, experts, fetch  # noqa: E402
from envs import peg_insertion, tuning  # noqa: E402
from train import runner  # noqa: E402

DEFAULT_TASKS = ('ant_u_maze', 'ant_free', 'low_gear_ant', 'ant_gather',
                 'arm_key', 'arm_ring_peg', 'peg_insertion', 'swimmer',
                 'snake', 'snake_gather', 'swimmer_maze0')
POLICIES = ('zero', 'random', 'scripted')
STATS = ('height_p05', 'height_p50', 'height_p95', 'fall', 'success',
         'success_steps', 'travel', 'contacts')
Z_NOISE = 3.0
START_QVEL_SD = 0.1


def _has_height(env) -> bool:
  return isinstance(env, (ant.Ant, ego_ant.EgoAnt))


def _has_expert(env) -> bool:
  return isinstance(env, (block_pusher.BlockPusher, fetch.FetchTask))


def policies(env) -> tuple[str, ...]:
  if isinstance(env, peg_insertion.PegInsertion) or _has_expert(env):
    return ('random', 'scripted')
  if _has_height(env) or isinstance(env, arm.ArmTask):
    return ('zero', 'random')
  return ('random',)  # the Swimmer and Snake lie still under zero torque


def _point(env, data: mjx.Data) -> jax.Array:
  """[3] the point whose travel is measured."""
  if isinstance(env, arm.ArmTask):
    return env.tracked_point(data)
  if isinstance(env, peg_insertion.PegInsertion):
    return data.qpos[:3]
  com = data.subtree_com[1]  # the robot's root body: the whole robot's CoM
  return com


def _touching(data: mjx.Data) -> jax.Array:
  dist = data._impl.contact.dist  # pylint: disable=protected-access
  return jp.sum(dist < 0) if dist.shape[0] else jp.zeros((), jp.int32)


def rollout_program(env, batch: int, steps: int):
  """jit(key, policy index) -> per-step [T, B] arrays and [B, 3] points."""
  height = _has_height(env)
  z_low, z_high = getattr(env.config, 'z_range', (-np.inf, np.inf))
  scripted = isinstance(env, peg_insertion.PegInsertion)
  expert = experts.expert_for(env) if _has_expert(env) else None

  def act(kind, key, state):
    shape = (batch, env.action_size)
    zero = lambda: jp.zeros(shape)
    rand = lambda: jax.random.uniform(key, shape, minval=-1.0, maxval=1.0)
    if scripted:
      script = lambda: env.insertion_action(state.pipeline_state.qpos[:, :3],
                                            state.info['estimate'])
    elif expert is not None:
      script = lambda: expert.act_on_obs(state.obs)
    else:
      script = zero
    return jax.lax.switch(kind, (zero, rand, script))

  @jax.jit
  def run(key, kind):
    reset_key, task_key, noise_key, key = jax.random.split(key, 4)
    tasks = jax.vmap(env.sample_task)(jax.random.split(task_key, batch))
    noise = START_QVEL_SD * jax.random.normal(noise_key, tasks.qvel.shape)
    tasks = tasks.replace(qvel=tasks.qvel + jp.where(kind == 0, noise, 0.0))
    state = jax.vmap(env.reset)(jax.random.split(reset_key, batch), tasks)
    start = jax.vmap(lambda d: _point(env, d))(state.pipeline_state)

    def body(state, k):
      state = jax.vmap(env.step)(state, act(kind, k, state))
      d = state.pipeline_state
      z = d.qpos[:, 2] if height else jp.zeros(batch)
      out = (z, (z < z_low) | (z > z_high), state.info['success'],
             jax.vmap(_touching)(d))
      return state, out

    state, (z, fell, success, touching) = jax.lax.scan(
        body, state, jax.random.split(key, steps))
    end = jax.vmap(lambda d: _point(env, d))(state.pipeline_state)
    return z, fell, success, touching, start, end

  return run


def episode_stats(z, fell, success, touching, start, end,
                  height: bool) -> dict[str, float]:
  """One run's statistics (module docstring) from [T, B] step arrays."""
  z, fell, success = np.asarray(z), np.asarray(fell), np.asarray(success)
  out = {}
  if height:
    alive = np.cumsum(fell, 0) == 0  # steps before the first fall
    heights = z[alive]
    for q in (5, 50, 95):
      out[f'height_p{q:02d}'] = float(np.percentile(heights, q))
    out['fall'] = float(fell.any(0).mean())
  out['success'] = float((success > 0).any(0).mean())
  out['success_steps'] = float((success > 0).mean())
  out['travel'] = float(np.linalg.norm(np.asarray(end) - np.asarray(start),
                                       axis=-1).mean())
  out['contacts'] = float(np.asarray(touching).mean())
  return out


def behaviour(env, batch: int, steps: int, seeds: int) -> dict:
  """{policy: {stat: [per-seed values]}} and compile seconds."""
  run = rollout_program(env, batch, steps)
  height = _has_height(env)
  result, compile_s = {}, None
  for policy in policies(env):
    per_seed = {}
    for seed in range(seeds):
      begin = time.perf_counter()
      out = jax.block_until_ready(
          run(jax.random.PRNGKey(seed), POLICIES.index(policy)))
      if compile_s is None:
        compile_s = time.perf_counter() - begin
      for k, v in episode_stats(*out, height=height).items():
        per_seed.setdefault(k, []).append(v)
    result[policy] = per_seed
  return result, compile_s


def raw_speed_program(env, batch: int, unroll: int, key):
  """(compiled call, its first data) of `unroll` control steps of vmapped
  raw `mjx.step` under uniform random controls; compiles it."""
  model = env.mjx_model
  n_sub = env.config.n_substeps
  # The default start, built eagerly: a jitted reset would be one more
  # compile of the model's forward pass.
  qpos, qvel = env.sample_start(key)
  data = mjx.make_data(model).replace(qpos=qpos, qvel=qvel)
  data = jax.tree.map(lambda x: jp.broadcast_to(x, (batch,) + x.shape), data)
  low = jp.asarray(env.mj_model.actuator_ctrlrange[:, 0])
  high = jp.asarray(env.mj_model.actuator_ctrlrange[:, 1])

  @jax.jit
  def run(data, key):
    def body(d, k):
      u = jax.random.uniform(k, (batch, env.mj_model.nu), minval=low,
                             maxval=high)
      d = d.replace(ctrl=u)
      def sub(d, _):
        return jax.vmap(mjx.step, in_axes=(None, 0))(model, d), None
      return jax.lax.scan(sub, d, None, length=n_sub)[0], None
    return jax.lax.scan(body, data, jax.random.split(key, unroll))[0]

  begin = time.perf_counter()
  data = jax.block_until_ready(run(data, key))
  return run, data, time.perf_counter() - begin


def raw_speeds(programs, batch: int, unroll: int, key,
               repeats: int = 3) -> list[float]:
  """Physics steps/s of each (run, data, n_substeps), median of `repeats`,
  the programs' calls interleaved so that load on a shared host falls on
  all of them alike."""
  times = [[] for _ in programs]
  datas = [data for _, data, _ in programs]
  for _ in range(repeats):
    for k, (run, _, _) in enumerate(programs):
      begin = time.perf_counter()
      datas[k] = jax.block_until_ready(run(datas[k], key))
      times[k].append(time.perf_counter() - begin)
  return [batch * unroll * n_sub / sorted(t)[len(t) // 2]
          for t, (_, _, n_sub) in zip(times, programs)]


def model_settings(env) -> dict:
  m = env.mj_model
  data = mjx.make_data(env.mjx_model)
  return {
      'iterations': int(m.opt.iterations),
      'ls_iterations': int(m.opt.ls_iterations),
      'tolerance': float(m.opt.tolerance),
      'eulerdamp': not bool(m.opt.disableflags & 32768),
      'max_contact_points': tuning.numeric(m, 'max_contact_points'),
      'contact_slots': int(data._impl.contact.dist.shape[0]),  # pylint: disable=protected-access
      'constraint_rows': int(data._impl.efc_J.shape[0]),  # pylint: disable=protected-access
  }


def compare(before: dict, after: dict, seeds: int) -> dict:
  """{policy: {stat: {before, before_sd, after, after_sd, z}}}."""
  out = {}
  for policy, stats in before.items():
    rows = {}
    for stat, a in stats.items():
      b = after[policy][stat]
      ma, sa, mb, sb = np.mean(a), np.std(a, ddof=1), np.mean(b), np.std(
          b, ddof=1)
      se = np.sqrt((sa ** 2 + sb ** 2) / seeds)
      z = (mb - ma) / se if se > 0 else (0.0 if mb == ma else np.inf)
      rows[stat] = {'before': float(ma), 'before_sd': float(sa),
                    'after': float(mb), 'after_sd': float(sb), 'z': float(z)}
    out[policy] = rows
  return out


def run_task(name: str, args) -> dict:
  row = {'task': name}
  # MJX by default: its contact caps are the settings C does not apply, and
  # the contact counts are read from MJX's own data.
  models = {tag: envs.make(name, mjx_tuning=tag == 'after',
                           physics=args.physics)
            for tag in ('before', 'after')}
  programs = []
  for tag, env in models.items():
    row[f'model_{tag}'] = model_settings(env)
    print(f'{name} {tag}: {row[f"model_{tag}"]}', flush=True)
    if args.speed_batch:
      run, data, compile_s = raw_speed_program(
          env, args.speed_batch, args.speed_unroll, jax.random.PRNGKey(0))
      programs.append((run, data, env.config.n_substeps))
      row[f'speed_compile_s_{tag}'] = compile_s
  if args.speed_batch:
    speeds = raw_speeds(programs, args.speed_batch, args.speed_unroll,
                        jax.random.PRNGKey(1))
    for tag, sps in zip(models, speeds):
      row[f'physics_sps_{tag}'] = sps
    row['speedup'] = row['physics_sps_after'] / row['physics_sps_before']
    print(f"{name}: {row['physics_sps_before']:,.0f} -> "
          f"{row['physics_sps_after']:,.0f} physics steps/s", flush=True)
    del programs
  if args.steps:
    for tag, env in models.items():
      # Statistics, not timings: XLA's slow optimisation passes are off
      # (compiles take minutes on a loaded CPU otherwise), for both models.
      jax.config.update('jax_disable_most_optimizations', args.fast_compile)
      try:
        stats, compile_s = behaviour(env, args.batch, args.steps, args.seeds)
      finally:
        jax.config.update('jax_disable_most_optimizations', False)
      row[f'behaviour_{tag}'] = stats
      row[f'behaviour_compile_s_{tag}'] = compile_s
    row['compare'] = compare(row['behaviour_before'], row['behaviour_after'],
                             args.seeds)
    row['within_noise'] = all(
        abs(s['z']) < Z_NOISE or s['before'] == s['after']
        for p in row['compare'].values() for s in p.values())
  return row


def table(rows) -> str:
  lines = ['| task | physics steps/s before | after | speedup | policy | '
           'statistic | before (sd) | after (sd) | z |',
           '|---|---|---|---|---|---|---|---|---|']
  for row in rows:
    speed = ('{:,.0f} | {:,.0f} | {:.2f}x'.format(
        row['physics_sps_before'], row['physics_sps_after'], row['speedup'])
             if 'speedup' in row else ' | | ')
    first = True
    for policy, stats in row.get('compare', {'': {}}).items():
      for stat in STATS:
        if stat not in stats:
          continue
        s = stats[stat]
        lines.append(
            f"| {row['task'] if first else ''} | {speed if first else ' | | '}"
            f" | {policy} | {stat} | {s['before']:.3f} ({s['before_sd']:.3f}) "
            f"| {s['after']:.3f} ({s['after_sd']:.3f}) | {s['z']:+.1f} |")
        first = False
    if first:
      lines.append(f"| {row['task']} | {speed} | | | | | |")
  return '\n'.join(lines)


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument('--tasks', default=','.join(DEFAULT_TASKS))
  parser.add_argument('--batch', type=int, default=32,
                      help='episodes per behaviour run')
  parser.add_argument('--steps', type=int, default=100,
                      help='control steps per episode (0: no behaviour)')
  parser.add_argument('--seeds', type=int, default=4)
  parser.add_argument('--speed-batch', type=int, default=-1,
                      help='envs of the raw mjx.step timing (-1: --batch; '
                      '0: no timing)')
  parser.add_argument('--speed-unroll', type=int, default=10,
                      help='control steps per timed call')
  parser.add_argument('--fast-compile', type=int, default=1,
                      help='1: behaviour programs compile without XLA\'s '
                      'slow optimisations (timed programs always use them)')
  parser.add_argument('--physics', default='mjx', choices=('mjx', 'c'),
                      help="who steps the behaviour runs ('c' ignores the "
                      'contact caps and counts no contacts)')
  parser.add_argument('--json', default='')
  args = parser.parse_args(argv)
  if args.speed_batch < 0:
    args.speed_batch = args.batch
  xla_workarounds.avoid_cpu_deadlock()  # before JAX starts a backend
  runner.enable_compilation_cache()
  if args.steps and args.seeds < 2:
    parser.error('--seeds must be >= 2 to measure the noise')
  begin = time.perf_counter()
  rows = []
  for name in args.tasks.split(','):
    rows.append(run_task(name, args))
    wall = time.perf_counter() - begin
    if args.json:  # after every task: a long run keeps what it measured
      _write_json(args, rows, wall)
  print(table(rows))
  print(f'{wall:.0f} s on {jax.devices()[0].device_kind} '
        f'({jax.default_backend()})')
  return 0


def _write_json(args, rows, wall: float) -> None:
  os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
  with open(args.json, 'w') as f:
    json.dump({'device': jax.devices()[0].device_kind,
               'backend': jax.default_backend(),
               'host_cpus': os.cpu_count(), 'platform': platform.platform(),
               'date': time.strftime('%Y-%m-%d'), 'wall_s': wall,
               'args': vars(args), 'rows': rows}, f, indent=1)


if __name__ == '__main__':
  sys.exit(main())
