"""Draws docs/figures/fig_4_3a_4_5_four_rooms_cpu.png from CSVs here.

Four rooms, coverage against outer iteration (one HER epoch):
- left, Fig. 4.3a with the planner's exact demonstrations, mean +- std over
  seeds 0 (fig_4_3a_four_rooms_seed0_cpu.csv), 1 and 2 of DDPG+HER,
  BC+HER and goalGAIL;
- right, Fig. 4.5 with a sub-optimal expert (seed 0): Gaussian
  action noise sigma 1 and a uniform random action with probability 0.5
  (the thesis gives no values; this expert reaches 47% of goals, in 241
  steps on average against the planner's 89), beside seed 0's exact-expert
  curves (dotted); dashed, a milder expert (sigma 0.5, eps 0.3: 97% of
  goals in 160 steps; goalGAIL's from fig_4_3a_4_5_four_rooms_seeds_1_2_cpu.csv).
Run from the repository root:
  python docs/results/plot_fig_4_5.py docs/figures/fig_4_3a_4_5_four_rooms_cpu.png
"""
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position

from plot_fig_3_7_oracle import load, seeds_label  # pylint: disable=wrong-import-position

EXACT = ('fig_4_3a_four_rooms_seed0_cpu.csv',
         'fig_4_3a_4_5_four_rooms_seeds_0_1_cpu.csv',
         'fig_4_3a_4_5_four_rooms_seeds_1_2_cpu.csv')
NOISY = EXACT[1:]
CURVES = (
    ('her_four_rooms', 'DDPG+HER', 'C0'),
    ('bc_her_four_rooms', 'BC+HER', 'C1'),
    ('goalgail_four_rooms', 'goalGAIL', 'C2'),
)


def _first_ten(curve):
  """Iterations 1-10 of load's (its, mean, std, counts)."""
  keep = (curve[0] >= 1) & (curve[0] <= 10)
  return tuple(a[keep] for a in curve)


def main(out):
  fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
  for run, label, color in CURVES:
    its, mean, std, counts = _first_ten(load(EXACT, run))
    left.plot(its, mean, color=color, marker='o', ms=2,
              label=f'{label}, {seeds_label(its, counts)}')
    left.fill_between(its, mean - std, mean + std, color=color, alpha=0.2)
    if run == 'her_four_rooms':
      continue
    exact = _first_ten(load(EXACT[0], run))
    right.plot(exact[0], exact[1], color=color, ls=':',
               label=f'{label}, exact expert, seed 0')
    noisy = load(NOISY, run + '_noisy')
    right.plot(noisy[0], noisy[1], color=color, marker='o', ms=2,
               label=f'{label}, noisy expert, seed 0')
    try:
      mild = load(NOISY, run + '_mild')
    except SystemExit:  # not every method ran the milder expert
      continue
    right.plot(mild[0], mild[1], color=color, ls='--', marker='x', ms=3,
               label=f'{label}, milder expert (sigma 0.5, eps 0.3), seed 0')
  her = _first_ten(load(EXACT[0], 'her_four_rooms'))
  right.plot(her[0], her[1], color='C0', ls=':',
             label='DDPG+HER (no demonstrations), seed 0')
  for ax, title in ((left, 'Fig. 4.3a: exact planner demonstrations'),
                    (right, 'Fig. 4.5: noisy expert (sigma 1, eps 0.5)')):
    ax.set_xlabel('outer iteration (HER epoch)')
    ax.set_ylim(0, 1.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='upper left')
    ax.set_title(title + ' (CPU)', fontsize=9)
  left.set_ylabel('coverage')
  fig.tight_layout()
  fig.savefig(out, dpi=110)


if __name__ == '__main__':
  main(sys.argv[1])
