"""The thesis's figures for goal tasks, drawn from a run's metrics as PNGs."""

from __future__ import annotations

import os

import matplotlib.pyplot as plt
import numpy as np

from train.plots import learning_curve

R_MIN, R_MAX = 0.1, 0.9


def _draw_walls(ax, env) -> None:
  maze = getattr(env, 'maze', None)
  for (cx, cy, hx, hy) in (maze.wall_boxes if maze is not None else []):
    ax.add_patch(plt.Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy,
                               color='0.3', zorder=0))


def _frame(ax, env) -> None:
  low, high = env.goal_bounds()
  ax.set_xlim(low[0], high[0])
  ax.set_ylim(low[1], high[1])
  ax.set_aspect('equal')
  _draw_walls(ax, env)


def plot_goal_labels(path, env, goals, returns, iteration) -> None:
  """Fig. 3.3 / 3.5: goals trained on, green R >= R_max, blue GOID, red low."""
  goals, returns = np.asarray(goals), np.asarray(returns)
  fig, ax = plt.subplots(figsize=(5, 5))
  _frame(ax, env)
  groups = [(returns >= R_MAX, 'green', 'high reward'),
            ((returns >= R_MIN) & (returns < R_MAX), 'blue', 'GOID'),
            (returns < R_MIN, 'red', 'low reward')]
  for mask, color, label in groups:
    ax.scatter(goals[mask, 0], goals[mask, 1], s=8, c=color, label=label)
  ax.legend(loc='upper right', fontsize=7)
  ax.set_title(f'goals, iteration {iteration}')
  learning_curve.save_figure(fig, path)
  plt.close(fig)


def plot_coverage_map(path, env, eval_success, iteration,
                      goals=None) -> None:
  """Fig. 3.4 / 3.6: each evaluation goal coloured by success (red = 1).

  goals: the evaluation goals [K, 2] (default: the env's eval_goals())."""
  goals = np.asarray(env.eval_goals() if goals is None else goals)
  success = np.asarray(eval_success)
  fig, ax = plt.subplots(figsize=(5.6, 5))
  _frame(ax, env)
  points = ax.scatter(goals[:, 0], goals[:, 1], c=success, cmap='coolwarm',
                      vmin=0.0, vmax=1.0, marker='s', s=40)
  fig.colorbar(points, ax=ax, label='success')
  ax.set_title(f'iteration {iteration}: coverage = {success.mean():.2f}')
  learning_curve.save_figure(fig, path)
  plt.close(fig)


def plot_curve(path, history, key='coverage') -> None:
  """The task metric against outer iteration, where it was measured.

  One line a seed: a sweep's history holds every seed's records.
  """
  fig, ax = plt.subplots(figsize=(5, 3.5))
  for _, records in sorted(learning_curve.measured_series(history,
                                                           key).items()):
    ax.plot([r['iteration'] for r in records], [r[key] for r in records])
  ax.set_xlabel('outer iteration')
  ax.set_ylabel(key)
  ax.set_ylim(0.0, 1.0)
  ax.grid(alpha=0.3)
  fig.tight_layout()
  learning_curve.save_figure(fig, path)
  plt.close(fig)


def goal_plotter(env, eval_goals=None):
  """The Experiment.plot callback for goal-conditioned runs (eval_goals:
  the coverage metric's goals, if not the env's eval_goals())."""

  def plot(out, history, arrays) -> None:
    plot_curve(os.path.join(out, 'coverage.png'), history)
    if not arrays or env.goal_size < 2:
      return
    iteration = int(history[-1]['iteration']) if history else 0
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    if 'goals' in arrays:
      plot_goal_labels(os.path.join(out, f'goals_{iteration:05d}.png'), env,
                       arrays['goals'], arrays['goal_returns'], iteration)
    if 'eval_success' in arrays:
      plot_coverage_map(os.path.join(out, f'coverage_map_{iteration:05d}.png'),
                        env, arrays['eval_success'], iteration, eval_goals)

  return plot
