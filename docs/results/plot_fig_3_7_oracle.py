"""Draws docs/figures/fig_3_7_rejection_oracle_cpu.png from the CSVs here.

Fig. 3.7 with the rejection oracle: coverage against outer iteration at
N = 4, 5, 6, mean +- std over seeds. The oracle's seeds come from several
CSVs (N = 4: seeds 0-1 from fig_3_7_rejection_oracle_seeds_0_1_cpu.csv,
2-4 from fig_3_7_rejection_oracle_n4_seeds_2_4_cpu.csv, whose seeds 2-3
replace the shorter runs of fig_3_7_rejection_oracle_n4_seeds_2_3_cpu.csv;
N = 5, 6: seeds 0-1 from the first, 2-4 from
fig_3_7_rejection_oracle_n56_cpu.csv). Run from the repository root:
  python docs/results/plot_fig_3_7_oracle.py docs/figures/fig_3_7_rejection_oracle_cpu.png
"""
import collections
import csv
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position
import numpy as np

RESULTS = 'docs/results/'
ORACLE_SEEDS_0_1 = 'fig_3_7_rejection_oracle_seeds_0_1_cpu.csv'
ORACLE_N4 = ('Rejection oracle (CPU)', 'C3',
             (ORACLE_SEEDS_0_1, 'fig_3_7_rejection_oracle_n4_seeds_2_4_cpu.csv'))
ORACLE_N56 = ('Rejection oracle (CPU)', 'C3',
              (ORACLE_SEEDS_0_1, 'fig_3_7_rejection_oracle_n56_cpu.csv'))
BASELINES_CPU = 'fig_3_7_baselines_point4d_3seeds_cpu.csv'
GOAL_GAN_H200 = 'goalgan_point456d_generator_target_h200.csv'
UNIFORM_H200 = 'uniform_point456d_h200.csv'
# (label, colour, csv, run, seeds kept (None: all)) per dimension.
CURVES = {
    4: [(*ORACLE_N4, 'rejection_n4', None),
        ('Goal GAN, unit noise (CPU)', 'C0', BASELINES_CPU, 'goalgan_noise1', 3),
        ('GAN fit all, unit noise (CPU)', 'C2', BASELINES_CPU, 'gan_fit_all_noise1', None),
        ('Uniform, L2 reward (CPU)', 'C1', BASELINES_CPU, 'uniform_l2', None),
        ('Uniform (H200)', 'C7', UNIFORM_H200, 'h200_N4', None)],
    5: [(*ORACLE_N56, 'rejection_n5', None),
        ('Goal GAN, noise 0.1 (H200)', 'C0', GOAL_GAN_H200, 'n5_c0', None),
        ('GAN fit all, noise 0.1 (CPU)', 'C2', BASELINES_CPU, 'gan_fit_all_n5_noise0.1', None),
        ('Uniform (H200)', 'C7', UNIFORM_H200, 'h200_N5', None)],
    6: [(*ORACLE_N56, 'rejection_n6', None),
        ('Goal GAN, noise 0.1 (H200)', 'C0', GOAL_GAN_H200, 'n6_c0', None),
        ('GAN fit all, noise 0.1 (CPU)', 'C2', BASELINES_CPU, 'gan_fit_all_n6_noise0.1', None),
        ('Uniform (H200)', 'C7', UNIFORM_H200, 'h200_N6', None)],
}


def load(paths, run, seeds=None, metric='coverage'):
  """(iterations, mean, std, seeds at each iteration) of one run's `metric`,
  from one CSV or a tuple of them (each holding other seeds)."""
  by_iteration = collections.defaultdict(list)
  for path in (paths,) if isinstance(paths, str) else paths:
    with open(RESULTS + path) as f:
      for row in csv.DictReader(f):
        if row['run'] == run and (seeds is None or int(row['seed']) < seeds):
          by_iteration[int(row['iteration'])].append(float(row[metric]))
  if not by_iteration:
    raise SystemExit(f'error: no run {run!r} in {paths}')
  its = sorted(by_iteration)
  values = [by_iteration[i] for i in its]
  return (np.array(its), np.array([np.mean(v) for v in values]),
          np.array([np.std(v) for v in values]),
          np.array([len(v) for v in values]))


def seeds_label(its, counts):
  """'3 seeds', or '3 seeds to 20, 1 after' where later seeds stopped early."""
  # Iteration 0 is left out: only some of the CSVs hold it.
  most, least = int(counts.max()), int(counts[its > 0].min())
  text = f'{most} seed{"s" * (most > 1)}'
  if least < most:
    text += f' to {its[counts == most].max()}, {least} after'
  return text


def main(out):
  fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharey=True)
  for ax, (n, curves) in zip(axes, CURVES.items()):
    for label, color, path, run, seeds in curves:
      its, mean, std, counts = load(path, run, seeds)
      ax.plot(its, mean, color=color,
              label=f'{label}, {seeds_label(its, counts)}')
      ax.fill_between(its, mean - std, mean + std, color=color, alpha=0.2)
    ax.set_title(f'N = {n} point mass')
    ax.set_xlabel('outer iteration')
    ax.set_xlim(0, 200)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='lower right')
  axes[0].set_ylabel('coverage')
  fig.suptitle('Fig. 3.7 baselines with the Rejection Sampling oracle '
               '(mean +- std over seeds)')
  fig.tight_layout()
  fig.savefig(out, dpi=110)


if __name__ == '__main__':
  main(sys.argv[1])
