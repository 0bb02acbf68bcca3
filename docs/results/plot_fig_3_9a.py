"""Draws docs/figures/fig_3_9a_gmaze_methods_cpu.png from a CSV here.

Fig. 3.9a: success from rho_0 against outer iteration in the point-mass G
maze, every start method of Sec. 3.7, mean +- std over seeds. The CSV holds
the values at every 5th iteration, gathered from the per-method CSVs here
(fig_3_9a_{oracle,uniform,brownian,brownian_all,self_play}_gmaze_*_cpu.csv,
fig_3_9a_baselines_seeds_1_2_cpu.csv) and, for the first seeds of
Brownian, Uniform and Brownian-from-all, from the tables of
docs/experiment_log.md (2026-12-15 and 2026-12-16). Run from the
repository root:
  python docs/results/plot_fig_3_9a.py docs/figures/fig_3_9a_gmaze_methods_cpu.png
"""
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position

from plot_fig_3_7_oracle import load, seeds_label  # pylint: disable=wrong-import-position

DATA = 'fig_3_9a_gmaze_methods_cpu.csv'
# (run, label, colour), in the thesis's colours where it names them.
CURVES = (
    ('brownian_gmaze', 'Brownian on good starts', 'C2'),
    ('brownian_all_gmaze', 'Brownian from all starts', 'C0'),
    ('uniform_gmaze', 'Uniform Sampling', 'C3'),
    ('oracle_gmaze', 'Oracle (rejection sampling)', 'C5'),
    ('self_play_gmaze', 'Asymmetric self-play', 'C4'),
)


def main(out):
  fig, ax = plt.subplots(figsize=(6.4, 4.2))
  for run, label, color in CURVES:
    its, mean, std, counts = load(DATA, run, metric='success_rho0')
    ax.plot(its, mean, color=color, marker='o', ms=3,
            label=f'{label}, {seeds_label(its, counts)}')
    ax.fill_between(its, mean - std, mean + std, color=color, alpha=0.2)
  ax.set_xlabel('outer iteration')
  ax.set_ylabel('success from rho_0')
  ax.set_ylim(0, 1.05)
  ax.grid(alpha=0.3)
  ax.legend(fontsize=8, loc='lower right')
  ax.set_title('Fig. 3.9a, point-mass G maze (CPU)')
  fig.tight_layout()
  fig.savefig(out, dpi=110)


if __name__ == '__main__':
  main(sys.argv[1])
