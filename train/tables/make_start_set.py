"""Builds the stored rho_0 proxy start sets of the arm tasks (thesis A.4).

Uniform sampling of joint positions mostly yields infeasible states, so A.4
approximates rho_0 by "our SampleNearby procedure initialized with starts =
[s_g] with a very large M and long time horizons T_B". This script runs
SampleNearby (Procedure 6) from the goal state, call after call, each call
seeding from the pool the previous calls grew, and keeps every recorded
state that is feasible: inside the start region (`env.brownian_ok`), within
the joint ranges and not in deep penetration (every contact > -5 mm,
checked with MuJoCo C). Velocities are zero (A.4: quasi-static). It then
draws `--num` distinct states uniformly from the pool, shuffles them and
saves them with their metadata:

  python -m train.tables.make_start_set arm_key --out envs/data/arm_key_starts.npz \\
      --num 20000 --horizon 500 --seed 0

Engines. `--engine mjx` (the default) is
`mjx_scales.curricula.brownian.make_sample_nearby`, the curriculum's own
SampleNearby, vmapped; use it on an accelerator. `--engine c` runs the same
procedure (the same rollouts: N(0, std^2 I) actions clipped to the box from
zero-velocity seeds drawn uniformly from the pool, cut when leaving the
start region, every k-th visited qpos recorded, `rounds` waves per call)
with MuJoCo C, one rollout at a time: on a CPU it steps ~15x faster than
MJX (~25k vs ~1.5k steps/s on 2 cores), and MJX agrees with C on the arm
tasks to 1e-7 (tests/test_envs_arm.py). The stored sets were made with it.

Seeds. With seeds uniform over the pool the key never leaves the lock (97%
of the first stored set was in it): the few states that get out seed almost
no rollouts. The stored key set (2026-12-18) seeds uniformly over the heel's
occupied 2 cm cubes instead, and has 11% in the lock (A.16b's thesis set:
22%); it regenerates, bit for bit on one machine, in about 3 minutes on a
core:

  python -m train.tables.make_start_set arm_key --engine c \
      --out envs/data/arm_key_starts.npz --num 20000 --horizon 1000 \
      --rollouts 64 --rounds 8 --record-every 20 --num-seeds 64 --calls 40 \
      --seed-from cells --cell 0.02 --seed 0

The .npz holds `qpos` [num, nq] float32 and `meta`, a JSON string (command,
env name, seed, settings, statistics). `envs.arm.load_start_set` reads it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

import jax
import jax.numpy as jp
import mujoco
import numpy as np
from mujoco import mjx

from envs import arm, registry
from mjx_scales.curricula import brownian


def _git_commit() -> str:
  try:
    return subprocess.run(['git', 'rev-parse', 'HEAD'], capture_output=True,
                          text=True, check=True,
                          cwd=os.path.dirname(__file__)).stdout.strip()
  except (OSError, subprocess.CalledProcessError):
    return ''


# -- the MuJoCo C engine -------------------------------------------------------


def c_brownian_rollout(env, d: mujoco.MjData, qpos: np.ndarray,
                       actions: np.ndarray):
  """(visited qpos [T, nq], ok [T]): one Brownian rollout in MuJoCo C.

  What `brownian.make_brownian_rollout` does with `env.reset` and
  `env.step`: start at qpos at rest, apply `actions` [T, nu] (already
  clipped), cut the rollout once the tracked point leaves the start region.
  """
  m = env.mj_model
  if env.config.n_substeps != 1:
    raise ValueError('the C engine steps once per control step')
  low, high = m.actuator_ctrlrange.T
  site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, env.tracked_site)
  center = np.asarray(env.start_center) * arm.UNIT
  radius = env.config.start_radius * arm.UNIT
  mujoco.mj_resetData(m, d)
  d.qpos[:] = qpos
  visited = np.empty((len(actions), m.nq))
  ok = np.zeros(len(actions), bool)
  for t, a in enumerate(actions):
    d.ctrl[:] = low + (a + 1.0) * 0.5 * (high - low)
    mujoco.mj_step(m, d)
    mujoco.mj_kinematics(m, d)
    if np.sum(np.square(d.site_xpos[site] - center)) > radius ** 2:
      break
    visited[t], ok[t] = d.qpos, True
  return visited, ok


def make_c_sample_nearby(env, *, horizon: int, num_rollouts: int,
                         rounds: int, action_std: float = 1.0,
                         record_every: int = 1):
  """SampleNearby (Procedure 6) in MuJoCo C, with `make_sample_nearby`'s
  arguments; returns sample(rng, seeds [S, nq]) -> new states [N, nq]."""
  if num_rollouts % rounds or horizon % record_every:
    raise ValueError('rounds must divide num_rollouts and record_every '
                     'must divide horizon')
  d = mujoco.MjData(env.mj_model)
  nu = env.mj_model.nu

  def sample(rng: np.random.Generator, seeds: np.ndarray) -> np.ndarray:
    pool, new = list(seeds), []
    for _ in range(rounds):
      starts = [pool[i] for i in rng.integers(0, len(pool),
                                              num_rollouts // rounds)]
      wave = []
      for qpos in starts:
        actions = np.clip(action_std * rng.normal(size=(horizon, nu)),
                          -1.0, 1.0)
        visited, ok = c_brownian_rollout(env, d, qpos, actions)
        keep = slice(record_every - 1, None, record_every)
        wave.extend(visited[keep][ok[keep]])
      pool.extend(wave)
      new.extend(wave)
    return np.asarray(new, np.float32).reshape(-1, env.mj_model.nq)

  return sample


def _mjx_sample_nearby(env, *, horizon, num_rollouts, rounds, action_std,
                       record_every):
  """The curriculum's SampleNearby; sample(rng, seeds) -> states [N, nq]."""
  nearby = jax.jit(brownian.make_sample_nearby(
      env, horizon=horizon, num_rollouts=num_rollouts, rounds=rounds,
      action_std=action_std, record_every=record_every), static_argnums=3)
  per_call = num_rollouts * (horizon // record_every)

  def sample(rng: np.random.Generator, seeds: np.ndarray) -> np.ndarray:
    key = jax.random.PRNGKey(rng.integers(2 ** 31))
    starts, valid = nearby(key, jp.asarray(seeds),
                           jp.ones((len(seeds),), bool), per_call)
    return np.asarray(starts)[np.asarray(valid)].astype(np.float32)

  return sample


# -- the start set -------------------------------------------------------------


def cell_uniform(rng: np.random.Generator, points: np.ndarray, cell: float,
                 num: int) -> np.ndarray:
  """[num] indices into points [P, 3], uniform over the occupied cubes of
  side `cell` (m), then uniform within a cube."""
  cells = np.floor(points / cell).astype(np.int64)
  _, inverse, counts = np.unique(cells, axis=0, return_inverse=True,
                                 return_counts=True)
  weight = 1.0 / counts[inverse.ravel()]
  return rng.choice(len(points), num, p=weight / weight.sum())


def _tracked_points(env, qpos: np.ndarray, chunk: int = 4096) -> np.ndarray:
  """[K, 3] env.tracked_points in fixed-size chunks (one compile)."""
  out = []
  for i in range(0, len(qpos), chunk):
    part = qpos[i:i + chunk]
    padded = np.concatenate([part, np.repeat(part[-1:], chunk - len(part), 0)])
    out.append(np.asarray(env.tracked_points(padded))[:len(part)])
  return np.concatenate(out) if out else np.zeros((0, 3), np.float32)


def build(name: str, *, num: int, horizon: int, seed: int,
          engine: str = 'mjx', rollouts: int = 256, rounds: int = 8,
          record_every: int = 10, num_seeds: int = 1024, calls: int = 0,
          action_std: float = 1.0, seed_from: str = 'pool',
          cell: float = 0.02, max_penetration: float = 0.005, log=print):
  """Returns (qpos [num, nq] float32, stats dict).

  seed_from: 'pool' draws each call's seeds uniformly from every state found
    so far (Procedure 6 on the whole pool, A.4); 'recent' from the states the
    previous call found, which chains the calls into longer Brownian motions;
    'cells' uniformly over the occupied `cell`-sized cubes of the tracked
    point, so the few states that found a way out (of the lock, off the peg)
    seed as many rollouts as the crowd near the goal.
  """
  if seed_from not in ('pool', 'recent', 'cells'):
    raise ValueError("seed_from must be 'pool', 'recent' or 'cells', got "
                     f'{seed_from!r}')
  if cell <= 0:
    raise ValueError(f'cell must be > 0, got {cell}')
  env = registry.make(name)
  goal_qpos = np.asarray(env.goal_state_qpos(), np.float32)
  if calls <= 0:  # enough for ~1.5 candidates per kept state after filters
    calls = max(1, math.ceil(1.5 * num / (rollouts * horizon // record_every)))
  make = {'mjx': _mjx_sample_nearby, 'c': make_c_sample_nearby}[engine]
  sample = make(env, horizon=horizon, num_rollouts=rollouts, rounds=rounds,
                action_std=action_std, record_every=record_every)

  rng = np.random.default_rng(seed)
  pool = recent = goal_qpos[None]
  points = _tracked_points(env, pool) if seed_from == 'cells' else None
  t0 = time.time()
  for call in range(calls):
    source = recent if seed_from == 'recent' else pool
    if seed_from == 'cells':
      seeds = pool[cell_uniform(rng, points, cell, num_seeds)]
    else:
      seeds = source[rng.integers(0, len(source), num_seeds)]
    recent = sample(rng, seeds)
    if len(recent) == 0:  # every rollout left the region at once
      recent = source
    pool = np.concatenate([pool, recent])
    if seed_from == 'cells':
      points = np.concatenate([points, _tracked_points(env, recent)])
    log(f'call {call + 1}/{calls}: pool {len(pool)} states, '
        f'{time.time() - t0:.0f} s')

  pool = np.unique(pool, axis=0)
  low, high = env.mj_model.jnt_range.T
  in_range = np.all((pool >= low - 1e-3) & (pool <= high + 1e-3), axis=1)
  depth = env.contact_depth(pool)
  shallow = depth > -max_penetration
  keep = in_range & shallow
  feasible = pool[keep]
  if len(feasible) < num:
    raise RuntimeError(f'only {len(feasible)} feasible states for num={num}; '
                       'raise --calls or --rollouts')
  chosen = feasible[rng.permutation(len(feasible))[:num]]
  stats = {
      'pool_distinct': int(len(pool)),
      'dropped_out_of_range': int((~in_range).sum()),
      'dropped_penetration': int((in_range & ~shallow).sum()),
      'feasible': int(len(feasible)),
      'kept': int(num),
      'in_contact_frac': float(np.mean(np.isfinite(depth[keep]))),
      'seconds': round(time.time() - t0, 1),
      'calls': calls,
  }
  stats.update(task_stats(env, chosen))
  return chosen.astype(np.float32), stats


def task_stats(env, qpos: np.ndarray) -> dict:
  """Where the starts lie: tracked point to the target, goal distance, and
  the fraction with the tool in the task object (ring on peg, key in lock)."""

  def measure(qpos):
    data = jax.vmap(lambda q: mjx.kinematics(
        env.mjx_model, mjx.make_data(env.mjx_model).replace(qpos=q)))(qpos)
    points = jax.vmap(env.tracked_point)(data)
    sites = jax.vmap(env.achieved_goal)(data)
    return (jp.linalg.norm(points - jp.asarray(env.start_center), axis=1),
            jp.linalg.norm(sites - env.default_goal(), axis=1),
            env.engaged(qpos))

  dist, goal_dist, engaged = map(np.asarray, jax.jit(measure)(
      jp.asarray(qpos)))
  return {'tracked_dist_mean': float(dist.mean()),
          'tracked_dist_p90': float(np.quantile(dist, 0.9)),
          'tracked_dist_max': float(dist.max()),
          'success_frac': float(np.mean(goal_dist <= env.goal_eps)),
          'goal_dist_median': float(np.median(goal_dist)),
          'engaged_frac': float(np.mean(engaged))}


def main(argv=None) -> None:
  parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
  parser.add_argument('name', help='task, e.g. arm_key or arm_ring_peg')
  parser.add_argument('--out', required=True, help='.npz path')
  parser.add_argument('--num', type=int, default=20000)
  parser.add_argument('--horizon', type=int, default=500,
                      help='T_B, steps per Brownian rollout')
  parser.add_argument('--seed', type=int, default=0)
  parser.add_argument('--engine', choices=('mjx', 'c'), default='mjx')
  parser.add_argument('--rollouts', type=int, default=256,
                      help='Brownian rollouts per SampleNearby call')
  parser.add_argument('--rounds', type=int, default=8,
                      help='waves per call, each seeding from the pool')
  parser.add_argument('--record-every', type=int, default=10)
  parser.add_argument('--num-seeds', type=int, default=1024,
                      help='pool rows drawn as seeds per call')
  parser.add_argument('--calls', type=int, default=0,
                      help='SampleNearby calls (0: enough for --num)')
  parser.add_argument('--action-std', type=float, default=1.0)
  parser.add_argument('--seed-from', choices=('pool', 'recent', 'cells'),
                      default='pool',
                      help="seeds of each call: the whole pool, the "
                      "previous call's states (a longer Brownian chain), or "
                      "uniform over the tracked point's occupied cells")
  parser.add_argument('--cell', type=float, default=0.02,
                      help="cube side (m) of --seed-from cells")
  args = parser.parse_args(argv)
  if args.cell <= 0:  # a one-line error before the env compiles
    parser.error(f'--cell must be > 0, got {args.cell}')

  qpos, stats = build(
      args.name, num=args.num, horizon=args.horizon, seed=args.seed,
      engine=args.engine, rollouts=args.rollouts, rounds=args.rounds,
      record_every=args.record_every, num_seeds=args.num_seeds,
      calls=args.calls, action_std=args.action_std,
      seed_from=args.seed_from, cell=args.cell)
  meta = {
      'command': ' '.join(['python -m train.tables.make_start_set']
                          + list(sys.argv[1:] if argv is None else argv)),
      'env': args.name, 'seed': args.seed, 'num': args.num,
      'engine': args.engine, 'horizon': args.horizon,
      'rollouts': args.rollouts, 'rounds': args.rounds,
      'record_every': args.record_every, 'num_seeds': args.num_seeds,
      'action_std': args.action_std, 'seed_from': args.seed_from,
      'cell': args.cell,
      'git_commit': _git_commit(), 'jax_backend': jax.default_backend(),
      'stats': stats,
  }
  os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
  np.savez_compressed(args.out, qpos=qpos, meta=np.asarray(json.dumps(meta)))
  print(json.dumps(meta, indent=1))


if __name__ == '__main__':
  main()
