"""The learning curve every run gets, whatever its experiment plots."""

from __future__ import annotations

import os
import pathlib
from typing import Any, Sequence

import matplotlib.pyplot as plt  # Agg: train/plots/__init__.py

from train import metrics_log

FILENAME = 'learning_curve.png'


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 100,
                **savefig_kwargs: Any) -> None:
  """Saves so that a kill mid-write never leaves a half-written PNG."""
  path = pathlib.Path(path)
  tmp = path.with_name(path.stem + '.tmp' + path.suffix)
  fig.savefig(tmp, dpi=dpi, **savefig_kwargs)
  os.replace(tmp, path)


def measured_series(history: Sequence[dict[str, Any]],
                    metric: str) -> dict[int, list[dict[str, Any]]]:
  """{seed: records} whose `metric` was measured at their own iteration.

  A carried value would draw a flat step, so it is left out.
  """
  by_seed: dict[int, list[dict[str, Any]]] = {}
  for record in history:
    if (isinstance(record.get(metric), (int, float))
        and metrics_log.measured(record)):
      by_seed.setdefault(record.get('seed', 0), []).append(record)
  return by_seed


def plot(plots_dir: pathlib.Path, history: Sequence[dict[str, Any]],
         metric: str, title: str) -> pathlib.Path:
  """Plots `metric` against iteration and against env steps, one line a seed.

  Args:
    plots_dir: where to write learning_curve.png.
    history: metrics.jsonl records so far (those whose metric was carried
      from an earlier evaluation are skipped).
    metric: the task metric's key.
    title: figure title (the preset name).

  Returns:
    The PNG's path.
  """
  plots_dir.mkdir(parents=True, exist_ok=True)
  by_seed = measured_series(history, metric)
  fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
  for x_key, ax in zip(('iteration', 'env_steps'), axes):
    for seed, records in sorted(by_seed.items()):
      ax.plot([r[x_key] for r in records], [r[metric] for r in records],
              label=f'seed {seed}', linewidth=1.2)
    ax.set_xlabel(x_key.replace('_', ' '))
    ax.grid(alpha=0.3)
  axes[0].set_ylabel(metric)
  if 1 < len(by_seed) <= 10:
    axes[1].legend(fontsize=8)
  if not by_seed:
    axes[0].text(0.5, 0.5, 'no iterations yet', ha='center',
                 transform=axes[0].transAxes)
  fig.suptitle(title)
  path = plots_dir / FILENAME
  save_figure(fig, path, bbox_inches='tight')
  plt.close(fig)
  return path


def plot_lines(path: str | os.PathLike[str],
               history: Sequence[dict[str, Any]], keys: Sequence[str],
               labels: Sequence[str], ylabel: str) -> None:
  """One line per metric key (one run's history) in one panel, as the
  thesis draws a sweep (Fig. 4.5: one curve per expert noise level)."""
  fig, ax = plt.subplots(figsize=(5, 3.4))
  for key, label in zip(keys, labels):
    for _, records in sorted(measured_series(history, key).items()):
      ax.plot([r['iteration'] for r in records], [r[key] for r in records],
              label=label)
  ax.set_xlabel('iteration')
  ax.set_ylabel(ylabel)
  ax.grid(alpha=0.3)
  ax.legend(fontsize=8)
  fig.tight_layout()
  save_figure(fig, path)
  plt.close(fig)
