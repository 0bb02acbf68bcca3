"""GUAPO's figure, drawn from a run's metrics as a PNG: Fig. 4.9, insertion
success and steps to insert against iteration."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from train.plots import learning_curve


def plot_fig_4_9(path, history) -> None:
  """Fig. 4.9: insertion success and steps to insert against iteration
  (greedy trials solid, training episodes dashed; steps only where some
  trial inserted), one line a seed."""
  fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
  for prefix, style in (('', '-'), ('train_', '--')):
    for seed, records in sorted(learning_curve.measured_series(
        history, prefix + 'success').items()):
      its = np.array([r['iteration'] for r in records])
      success = np.array([r[prefix + 'success'] for r in records])
      steps = np.array([r[prefix + 'steps'] for r in records], float)
      label = f'{"trials" if not prefix else "training"} seed {seed}'
      axes[0].plot(its, success, style, label=label)
      axes[1].plot(its, np.where(success > 0, steps, np.nan), style,
                   label=label)
  axes[0].set_ylim(-0.05, 1.05)
  for ax, title in zip(axes, ('task success', 'steps to insert')):
    ax.set_xlabel('iteration')
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
  axes[0].legend(fontsize=7)
  fig.tight_layout()
  learning_curve.save_figure(fig, path)
  plt.close(fig)
