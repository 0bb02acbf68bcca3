"""The thesis's reverse-curriculum figures, drawn from a run's metrics as PNGs.

Fig. 3.9 (mean success from rho_0 per iteration), Fig. 3.10 (fraction of
good starts among SampleNearby's), and the starts of each iteration coloured
by label, with the rho_0 test starts coloured by success.
"""

from __future__ import annotations

import os

import matplotlib.pyplot as plt
import numpy as np

from train.plots import goal_plots
from train.plots import learning_curve


def _frame(ax, env, points) -> None:
  maze = getattr(env, 'maze', None)
  if maze is not None and hasattr(env, 'goal_bounds'):
    goal_plots._frame(ax, env)  # pylint: disable=protected-access
    return
  ax.set_aspect('equal', adjustable='datalim')
  if len(points):
    ax.update_datalim(points)
    ax.autoscale_view()


def plot_starts(path, env, xy, returns, goal_xy, iteration, r_min=0.1,
                r_max=0.9) -> None:
  """Starts trained on: green mastered, blue good, red not yet reachable."""
  xy, returns = np.asarray(xy), np.asarray(returns)
  fig, ax = plt.subplots(figsize=(5, 5))
  _frame(ax, env, xy)
  groups = [(returns >= r_max, 'green', f'R >= {r_max:g}'),
            ((returns > r_min) & (returns < r_max), 'blue', 'good start'),
            (returns <= r_min, 'red', f'R <= {r_min:g}')]
  for mask, color, label in groups:
    ax.scatter(xy[mask, 0], xy[mask, 1], s=8, c=color, label=label)
  ax.scatter([goal_xy[0]], [goal_xy[1]], marker='*', s=150, c='gold',
             edgecolors='k', label='goal state', zorder=5)
  ax.legend(loc='upper right', fontsize=7)
  ax.set_title(f'starts, iteration {iteration}')
  learning_curve.save_figure(fig, path)
  plt.close(fig)


def plot_rho0_success(path, env, xy, success, iteration) -> None:
  """The rho_0 test starts coloured by the policy's success from them."""
  xy, success = np.asarray(xy), np.asarray(success)
  fig, ax = plt.subplots(figsize=(5.6, 5))
  _frame(ax, env, xy)
  points = ax.scatter(xy[:, 0], xy[:, 1], c=success, cmap='coolwarm',
                      vmin=0.0, vmax=1.0, s=14)
  fig.colorbar(points, ax=ax, label='success')
  ax.set_title(f'iteration {iteration}: success from rho_0 = '
               f'{success.mean():.2f}')
  learning_curve.save_figure(fig, path)
  plt.close(fig)


def plot_good_fraction(path, history) -> None:
  """Fig. 3.10: fraction of good starts among the new and replayed ones."""
  fig, ax = plt.subplots(figsize=(5, 3.5))
  for key, label in (('curriculum/frac_good_new', 'SampleNearby starts'),
                     ('curriculum/frac_good_old', 'replayed starts'),
                     ('curriculum/frac_goid', 'all starts')):
    iters = [h['iteration'] for h in history if key in h]
    if iters:
      ax.plot(iters, [h[key] for h in history if key in h], label=label)
  ax.set_xlabel('outer iteration')
  ax.set_ylabel('fraction of good starts')
  ax.set_ylim(0.0, 1.0)
  ax.grid(alpha=0.3)
  ax.legend(fontsize=8)
  fig.tight_layout()
  learning_curve.save_figure(fig, path)
  plt.close(fig)


def start_plotter(env, space):
  """The Experiment.plot callback for start-curriculum runs."""
  eval_xy = np.asarray(space.plot_xy(space.eval_points))
  goal_xy = np.asarray(space.plot_xy(space.seed_points[None]))[0]

  def plot(out, history, arrays) -> None:
    goal_plots.plot_curve(os.path.join(out, 'success_rho0.png'), history,
                          key=space.metric)
    plot_good_fraction(os.path.join(out, 'good_starts.png'), history)
    if not arrays:
      return
    iteration = int(history[-1]['iteration']) if history else 0
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    if 'starts' in arrays:
      xy = np.asarray(space.plot_xy(arrays['starts']))
      plot_starts(os.path.join(out, f'starts_{iteration:05d}.png'), env, xy,
                  arrays['start_returns'], goal_xy, iteration)
    if 'eval_success' in arrays:
      plot_rho0_success(os.path.join(out, f'rho0_{iteration:05d}.png'), env,
                        eval_xy, arrays['eval_success'], iteration)

  return plot
