"""Draws docs/figures/fig_3_7_goal_noise_eq35_h200.png from the CSVs here.

Fig. 3.7 at N = 4, 5, 6 with Eq. 3.5's generator target c = 0: Goal GAN
with A.3's unit goal noise and with the original implementation's 0.5,
GAN fit all with unit noise (and at N = 5 with 0.5, on the CPU), and
Uniform, coverage against outer iteration
(mean +- std over 5 seeds, one H200). The bottom row is the share of the
generator's goals (after the noise) inside the feasible set. Run from the
repository root:
  python docs/results/plot_fig_3_7_eq35.py docs/figures/fig_3_7_goal_noise_eq35_h200.png
"""
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position

# The sibling script's reader: (iterations, mean, std, seeds per iteration).
from plot_fig_3_7_oracle import load  # pylint: disable=wrong-import-position

SWEEP = 'fig_3_7_goal_noise_eq35_h200.csv'
UNIFORM = 'uniform_point456d_h200.csv'
FIT_ALL_05 = 'fig_3_7_fit_all_noise05_n5_cpu.csv'  # CPU, 3 seeds, to 100
# (label, colour, csv, run, dimensions); {n} is the dimension.
CURVES = [
    ('Goal GAN, unit noise', 'C0', SWEEP, 'n{n}_goalgan_noise1', (4, 5, 6)),
    ('Goal GAN, noise 0.5', 'C4', SWEEP, 'n{n}_goalgan_noise05', (5, 6)),
    ('GAN fit all, unit noise', 'C2', SWEEP, 'n{n}_fit_all_noise1', (4, 5, 6)),
    ('GAN fit all, noise 0.5 (CPU)', 'C3', FIT_ALL_05, 'n{n}_fit_all_noise05',
     (5,)),
    ('Uniform', 'C7', UNIFORM, 'h200_N{n}', (4, 5, 6)),
]


def main(out):
  fig, axes = plt.subplots(2, 3, figsize=(15, 7.5), sharex=True,
                           gridspec_kw={'height_ratios': [2, 1]})
  for col, n in enumerate((4, 5, 6)):
    for row, metric in enumerate(('coverage', 'new_frac_feasible')):
      ax = axes[row, col]
      for label, color, path, run, dims in CURVES:
        if n not in dims or (metric != 'coverage' and path == UNIFORM):
          continue  # the Uniform CSV has no feasibility column
        its, mean, std, counts = load(path, run.format(n=n), metric=metric)
        seeds = counts[-1]
        until = f' to {its[-1]}' if its[-1] < 200 else ''
        ax.plot(its, mean, color=color, label=f'{label}, {seeds} seeds{until}')
        ax.fill_between(its, mean - std, mean + std, color=color, alpha=0.2)
      ax.grid(alpha=0.3)
      ax.set_xlim(0, 200)
    axes[0, col].set_title(f'N = {n} point mass')
    axes[0, col].set_ylim(0, 1.02)
    axes[0, col].legend(fontsize=7, loc='upper left')
    axes[1, col].set_xlabel('outer iteration')
  axes[0, 0].set_ylabel('coverage')
  axes[1, 0].set_ylabel('generated goals feasible')
  fig.suptitle("Fig. 3.7 with Eq. 3.5's c = 0: goal noise 1 (A.3) against "
               '0.5 (the original implementation), mean +- std over seeds')
  fig.tight_layout()
  fig.savefig(out, dpi=110)


if __name__ == '__main__':
  main(sys.argv[1])
