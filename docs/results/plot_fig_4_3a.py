"""Draws docs/figures/fig_4_3a_four_rooms_seed0_cpu.png from a CSV here.

Fig. 4.3a / 4.4 in the four rooms: coverage (256 fixed uniform feasible
goals) against outer iteration (one HER epoch) for DDPG+HER, BC+HER with
expert relabelling and goalGAIL. Solid: the presets (gamma 0.98, lr 1e-3);
dashed: the original code's gamma 1 - 1/300 and lr 1e-4
(docs/reference-facts.md; the presets before these
runs). Seed 0, every iteration, from run folders of 2026-12-18 (CPU, one
core each). The bars are the original code's HER (0.44-0.62) and
goalGAIL (0.83-0.86) at iteration 10 (docs/reference-facts.md). Run from the
repository root:
  python docs/results/plot_fig_4_3a.py docs/figures/fig_4_3a_four_rooms_seed0_cpu.png
"""
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position

from plot_fig_3_7_oracle import load, seeds_label  # pylint: disable=wrong-import-position

DATA = 'fig_4_3a_four_rooms_seed0_cpu.csv'
CURVES = (
    ('her_four_rooms', 'DDPG+HER', 'C0'),
    ('bc_her_four_rooms', 'BC+HER, expert relabelling', 'C1'),
    ('goalgail_four_rooms', 'goalGAIL', 'C2'),
)


def main(out):
  fig, ax = plt.subplots(figsize=(6.4, 4.2))
  for run, label, color in CURVES:
    for suffix, style, note in (('', '-', 'gamma 0.98, lr 1e-3'),
                                ('_envmd', '--', 'gamma 1-1/300, lr 1e-4')):
      its, mean, _, counts = load(DATA, run + suffix)
      ax.plot(its, mean, color=color, ls=style, marker='o', ms=2,
              label=f'{label}, {note}, {seeds_label(its, counts)}')
  for low, high, color in ((0.44, 0.62, 'C0'), (0.83, 0.86, 'C2')):
    ax.plot([10, 10], [low, high], color=color, lw=6, alpha=0.35)
  ax.set_xlabel('outer iteration (HER epoch)')
  ax.set_ylabel('coverage')
  ax.set_ylim(0, 1.05)
  ax.grid(alpha=0.3)
  ax.legend(fontsize=7, loc='upper right')
  ax.set_title('Fig. 4.3a / 4.4, four rooms (CPU); bars: original code at 10')
  fig.tight_layout()
  fig.savefig(out, dpi=110)


if __name__ == '__main__':
  main(sys.argv[1])
