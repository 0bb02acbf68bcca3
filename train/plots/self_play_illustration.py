"""Thesis Fig. A.18: Alice against a synthetic Bob on the 2-D point mass.

  python -m train.plots.self_play_illustration --out DIR [--iterations 32 --grow-at 10]

Alice (mjx_scales.curricula.alice) starts at the point mass's default start
s_g = (0, 0) and proposes the positions where she STOPs. Bob is synthetic
(mjx_scales.curricula.synthetic_bob): t_B = |s - s_g| / v_B within r_B of s_g,
his time limit outside. r_B grows after `--grow-at` iterations, standing for
a Bob who learned faster than Alice (A.4). The thesis reports that Alice
converges just outside r_B, then, once r_B grows, earns R_A = 0 and stays
stuck.

Goal space is used because point_2d has no start space (no
`goal_state_qpos`): its `home_tasks` start Alice at the default start and its
`point_of` is the position. A start-space run would differ in names only: s_g
is where Alice starts and t_B depends on |s - s_g| alone.

Each iteration runs `--alice-updates` (default 3) rounds of propose, synthetic
Bob, PPO update, with r_B fixed; the plots and metrics are the last round's.
With one round per iteration Alice has not converged by iteration 10 (PPO's
clipped steps are the bottleneck; her proposals still spread +-1.4 around
2.2) and simply follows r_B when it grows; with 3 she has converged and the
failure of A.4 appears. (With one round, `--grow-at 20` shows it too.)

Writes DIR/metrics.jsonl (one line per iteration), DIR/alice_iter_XXX.png for
the plotted iterations (red disc: r_B; blue: Alice's proposals) and
DIR/fig_a18.png (the three panels side by side) and DIR/curves.png.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs
from mjx_scales import curricula, ppo, task_spaces
from mjx_scales.curricula import alice as alice_lib
from mjx_scales.curricula import synthetic_bob


def parse_args(argv=None):
  p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
  p.add_argument('--out', required=True)
  p.add_argument('--iterations', type=int, default=32)
  p.add_argument('--grow-at', type=int, default=10,
                 help='r_B grows after this many iterations')
  p.add_argument('--r-start', type=float, default=1.0)
  p.add_argument('--r-end', type=float, default=2.5)
  p.add_argument('--bob-speed', type=float, default=0.1,
                 help='v_B, distance per step (0.1 = the point mass top '
                      'speed, 5 m/s at dt 0.02)')
  p.add_argument('--bob-horizon', type=float, default=100.0,
                 help="t_B outside r_B (Bob's time limit)")
  p.add_argument('--alice-horizon', type=int, default=100)
  p.add_argument('--num-points', type=int, default=256)
  p.add_argument('--alice-updates', type=int, default=3,
                 help="Alice's propose/PPO-update rounds per iteration")
  p.add_argument('--learning-rate', type=float, default=3e-3)
  p.add_argument('--epochs', type=int, default=10)
  p.add_argument('--clip-eps', type=float, default=0.2)
  p.add_argument('--stop-threshold', type=float, default=2.0)
  p.add_argument('--seed', type=int, default=0)
  p.add_argument('--plot-at', type=int, nargs='*', default=None,
                 help='iterations to draw (default: 1, grow-at, last)')
  return p.parse_args(argv)


def make_iteration(cur, goal, args):
  """One jitted outer iteration: `--alice-updates` rounds of Alice proposing,
  the synthetic Bob timing her points and Alice's PPO update, r_B fixed.

  Returns the last round's points and metrics.
  """

  def round_(state, key, radius):
    propose_key, update_key = jax.random.split(key)
    points, state = cur.propose(state, propose_key)
    t_bob = synthetic_bob.bob_time(points, goal, radius, args.bob_speed,
                                   args.bob_horizon)
    returns = synthetic_bob.bob_success(points, goal, radius)
    state, metrics = cur.update(
        state, update_key, points,
        curricula.Feedback(returns, episode_steps=t_bob))
    dist = synthetic_bob.distance(points, goal)
    metrics.update({
        'dist_mean': jnp.mean(dist), 'dist_median': jnp.median(dist),
        'dist_std': jnp.std(dist),
        'frac_outside_rb': jnp.mean((dist >= radius).astype(jnp.float32)),
        'r_b': radius})
    return state, (points, metrics)

  @jax.jit
  def iteration(state, key, radius):
    state, (points, metrics) = jax.lax.scan(
        lambda s, k: round_(s, k, radius), state,
        jax.random.split(key, args.alice_updates))
    last = lambda x: x[-1]
    return state, last(points), jax.tree.map(last, metrics)

  return iteration


def plot_panel(ax, env, points, goal, radius, title):
  import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
  low, high = env.goal_bounds()
  # Goal space is [-5, 5]^2 but only |y| <= 1 is feasible: show |y| <= 3.
  low, high = np.array([low[0], -3.0]), np.array([high[0], 3.0])
  ax.set_xlim(low[0], high[0])
  ax.set_ylim(low[1], high[1])
  ax.set_aspect('equal')
  # The point mass can only be in the strip (envs.point_nd): shade the rest.
  from envs import point_nd  # pylint: disable=g-import-not-at-top
  f_low, f_high = point_nd.feasible_box(2)
  for y0, y1 in ((low[1], f_low[1]), (f_high[1], high[1])):
    ax.add_patch(plt.Rectangle((low[0], y0), high[0] - low[0], y1 - y0,
                               color='0.85', zorder=0))
  ax.add_patch(plt.Circle(tuple(goal), radius, color='red', alpha=0.4,
                          zorder=1, label='Bob knows (r_B)'))
  ax.scatter(points[:, 0], points[:, 1], s=6, c='blue', zorder=2,
             label="Alice's proposals")
  ax.plot(*goal, marker='*', color='k', ms=10, zorder=3, ls='none',
          label='goal s_g')
  ax.set_title(title, fontsize=9)


def save_plots(out, env, snapshots, goal, history):
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use('Agg')
  import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
  from train.plots import learning_curve  # pylint: disable=g-import-not-at-top
  goal = np.asarray(goal)
  for it, (points, radius) in snapshots.items():
    fig, ax = plt.subplots(figsize=(6, 2.4))
    plot_panel(ax, env, points, goal, radius,
               f'iteration {it}: r_B = {radius:g}')
    ax.legend(loc='upper right', fontsize=6, ncol=3)
    fig.tight_layout()
    learning_curve.save_figure(fig, os.path.join(out, f'alice_iter_{it:03d}.png'), dpi=110)
    plt.close(fig)
  fig, axes = plt.subplots(1, len(snapshots),
                           figsize=(4.2 * len(snapshots), 2.2))
  for ax, (tag, (it, (points, radius))) in zip(
      np.atleast_1d(axes), zip('abcdefgh', snapshots.items())):
    plot_panel(ax, env, points, goal, radius,
               f'({tag}) iteration {it}, r_B = {radius:g}')
  fig.tight_layout()
  learning_curve.save_figure(fig, os.path.join(out, 'fig_a18.png'), dpi=110)
  plt.close(fig)
  its = [h['iteration'] for h in history]
  fig, (a0, a1) = plt.subplots(1, 2, figsize=(9, 3))
  a0.plot(its, [h['alice/reward'] for h in history], label='mean R_A')
  a0.plot(its, [h['alice/zero_reward_fraction'] for h in history],
          label='fraction R_A = 0')
  a0.set_xlabel('iteration')
  a0.legend(fontsize=7)
  a1.plot(its, [h['dist_mean'] for h in history], label='mean |s - s_g|')
  a1.plot(its, [h['r_b'] for h in history], 'r--', label='r_B')
  a1.set_xlabel('iteration')
  a1.legend(fontsize=7)
  fig.tight_layout()
  learning_curve.save_figure(fig, os.path.join(out, 'curves.png'), dpi=110)
  plt.close(fig)


def main(argv=None):
  args = parse_args(argv)
  os.makedirs(args.out, exist_ok=True)
  env = envs.make('point_2d')
  space = task_spaces.goal_space(env)
  goal = jnp.asarray(jax.jit(env.achieved_goal_of_start)())
  # Alice sees position and velocity only: the env's goal in its obs is a
  # random draw of goal space's home tasks, meaningless to her.
  cur = alice_lib.make_alice(
      env, space, num_points=args.num_points,
      alice_horizon=args.alice_horizon,
      ppo_config=ppo.PPOConfig(learning_rate=args.learning_rate,
                               epochs=args.epochs, clip_eps=args.clip_eps),
      reward_scale=1.0 / args.bob_horizon,
      stop_threshold=args.stop_threshold,
      obs_fn=lambda s: jnp.concatenate([s.data.qpos, s.data.qvel]))
  iteration = make_iteration(cur, goal, args)
  key = jax.random.PRNGKey(args.seed)
  key, init_key = jax.random.split(key)
  state = jax.jit(cur.init)(init_key, jnp.zeros((1, space.point_size)))
  plot_at = set(args.plot_at or (1, args.grow_at, args.iterations))
  snapshots, history = {}, []
  start = time.time()
  with open(os.path.join(args.out, 'metrics.jsonl'), 'w') as log:
    for it in range(1, args.iterations + 1):
      radius = args.r_start if it <= args.grow_at else args.r_end
      key, it_key = jax.random.split(key)
      state, points, metrics = iteration(state, it_key, jnp.float32(radius))
      record = {k: float(v) for k, v in jax.device_get(metrics).items()}
      record.update(iteration=it, wall_s=time.time() - start)
      history.append(record)
      log.write(json.dumps(record) + '\n')
      log.flush()
      print(f"it {it:3d} r_B {radius:.2f} R_A {record['alice/reward']:.3f} "
            f"zero {record['alice/zero_reward_fraction']:.2f} "
            f"t_A {record['alice/t_alice']:.1f} t_B {record['alice/t_bob']:.1f} "
            f"dist {record['dist_mean']:.2f}+-{record['dist_std']:.2f} "
            f"outside {record['frac_outside_rb']:.2f} "
            f"std {record['alice/action_std']:.2f}", flush=True)
      if it in plot_at:
        snapshots[it] = (np.asarray(points), radius)
  save_plots(args.out, env, snapshots, goal, history)
  return 0


if __name__ == '__main__':
  raise SystemExit(main())
