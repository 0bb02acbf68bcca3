"""Draws docs/figures/fig_4_3a_four_rooms_cpu_session25.png from a CSV here.

Fig. 4.3a / 4.4 in the four rooms: coverage (256 fixed uniform feasible
goals) against outer iteration (one HER epoch) for DDPG+HER, BC+HER with
expert relabelling and goalGAIL, each its preset's defaults, and DDPG+HER
with --gamma 0.98 --learning_rate 1e-3; seed 0, every iteration, from the
run folders of session 25 (CPU, one core each). The
dashed band is environments.md's 'her' range at iteration 10 (0.44-0.62),
read from the original code's logs. Run from the repository root:
  python docs/results/plot_fig_4_3a.py docs/figures/fig_4_3a_four_rooms_cpu_session25.png
"""
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position

from plot_fig_3_7_oracle import load, seeds_label  # pylint: disable=wrong-import-position

DATA = 'fig_4_3a_four_rooms_cpu_session25.csv'
CURVES = (
    ('her_four_rooms', 'DDPG+HER', 'C0'),
    ('bc_her_four_rooms', 'BC+HER, expert relabelling', 'C1'),
    ('goalgail_four_rooms', 'goalGAIL', 'C2'),
    ('her_four_rooms_gamma098_lr1e3', 'DDPG+HER, gamma 0.98, lr 1e-3', 'C3'),
)


def main(out):
  fig, ax = plt.subplots(figsize=(6.4, 4.2))
  for run, label, color in CURVES:
    try:
      its, mean, _, counts = load(DATA, run)
    except SystemExit:
      continue  # a method not run yet
    ax.plot(its, mean, color=color, marker='o', ms=2,
            label=f'{label}, {seeds_label(its, counts)}')
  ax.axvspan(9.6, 10.4, ymin=0.44 / 1.05, ymax=0.62 / 1.05, color='C0',
             alpha=0.25, label="original code's HER at 10 (environments.md)")
  ax.set_xlabel('outer iteration (HER epoch)')
  ax.set_ylabel('coverage')
  ax.set_ylim(0, 1.05)
  ax.grid(alpha=0.3)
  ax.legend(fontsize=8, loc='upper left')
  ax.set_title('Fig. 4.3a / 4.4, four rooms (CPU)')
  fig.tight_layout()
  fig.savefig(out, dpi=110)


if __name__ == '__main__':
  main(sys.argv[1])
