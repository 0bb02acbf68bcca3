"""The thesis's skill figures: CoM visitation coloured by latent (Figs. 2.5, 2.6, A.3)."""

from __future__ import annotations

import os

import matplotlib.pyplot as plt
import numpy as np

from train.plots import learning_curve


def _com_axes(ax, extent: float, num_skills: int) -> None:
  """The CoM plane's square axes around the origin (marked), and the skill
  legend when there is more than one skill."""
  ax.plot(0.0, 0.0, 'k+', ms=10)
  ax.set_xlim(-extent, extent)
  ax.set_ylim(-extent, extent)
  ax.set_aspect('equal')
  ax.set_xlabel('CoM x (m)')
  ax.set_ylabel('CoM y (m)')
  if num_skills > 1:
    ax.legend(loc='upper right', fontsize=7)


def plot_visitation(path, paths, latents, num_skills: int, title: str,
                    limit: float | None = None) -> None:
  """CoM paths [T, B, 2] from the origin, each coloured by its latent [B]."""
  paths, latents = np.asarray(paths), np.asarray(latents)
  fig, ax = plt.subplots(figsize=(5, 5))
  colors = plt.get_cmap('tab10')
  for z in range(num_skills):
    chosen = paths[:, latents == z]
    if chosen.size:
      ax.plot(chosen[..., 0], chosen[..., 1], lw=0.6, alpha=0.6,
              color=colors(z % 10))
      ax.plot([], [], color=colors(z % 10), label=f'z = {z}')
  _com_axes(ax, limit or max(1.0, float(np.abs(paths).max()) * 1.05),
            num_skills)
  ax.set_title(title)
  learning_curve.save_figure(fig, path)
  plt.close(fig)


def plot_skill_path(path, xy, latents, num_skills: int, title: str) -> None:
  """One CoM path [H, 2] from the origin, segment k coloured by the skill
  [H] that drove it (Fig. 2.6)."""
  xy = np.concatenate([np.zeros((1, 2)), np.asarray(xy)], 0)
  latents = np.asarray(latents)
  fig, ax = plt.subplots(figsize=(5, 5))
  colors = plt.get_cmap('tab10')
  for k, z in enumerate(latents):
    ax.plot(xy[k:k + 2, 0], xy[k:k + 2, 1], lw=0.8, color=colors(int(z) % 10))
  for z in range(num_skills if num_skills > 1 else 0):
    ax.plot([], [], color=colors(z % 10), label=f'z = {z}')
  _com_axes(ax, max(2.0, float(np.abs(xy).max()) * 1.05), num_skills)
  ax.set_title(title, fontsize=9)
  learning_curve.save_figure(fig, path)
  plt.close(fig)


def plot_curves(path, history, keys=('mutual_information', 'proxy_return',
                                     'com_speed')) -> None:
  """One panel per metric against iteration, one line a seed."""
  fig, axes = plt.subplots(1, len(keys), figsize=(4 * len(keys), 3.2))
  for ax, key in zip(np.atleast_1d(axes), keys):
    for _, records in sorted(learning_curve.measured_series(history,
                                                             key).items()):
      ax.plot([r['iteration'] for r in records], [r[key] for r in records])
    ax.set_xlabel('iteration')
    ax.set_title(key, fontsize=9)
    ax.grid(alpha=0.3)
  fig.tight_layout()
  learning_curve.save_figure(fig, path)
  plt.close(fig)


def skill_plotter(num_skills: int):
  """The Experiment.plot callback of skill pretraining runs."""

  def plot(out, history, arrays) -> None:
    plot_curves(os.path.join(out, 'skill_curves.png'), history)
    if not arrays or 'com_paths' not in arrays:
      return
    iteration = int(history[-1]['iteration']) if history else 0
    plot_visitation(os.path.join(out, f'visitation_{iteration:05d}.png'),
                    arrays['com_paths'], arrays['latents'], num_skills,
                    f'CoM of the batch, iteration {iteration}')

  return plot
