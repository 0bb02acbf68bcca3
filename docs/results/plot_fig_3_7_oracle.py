"""Draws docs/figures/fig_3_7_rejection_oracle_cpu_session17.png from the CSVs in docs/results/.

Fig. 3.7 with the rejection oracle: coverage against outer iteration at N = 4, 5, 6,
mean +- std over seeds. Run from the repository root:
  python docs/results/plot_fig_3_7_oracle.py docs/figures/fig_3_7_rejection_oracle_cpu_session17.png
"""
import csv, collections, sys
import numpy as np
import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt
R = 'docs/results/'
def load(path, run, max_seed=None):
  by = collections.defaultdict(list)
  for r in csv.DictReader(open(R + path)):
    if r['run'] == run and (max_seed is None or int(r['seed']) < max_seed):
      by[int(r['iteration'])].append(float(r['coverage']))
  its = sorted(by)
  return np.array(its), np.array([np.mean(by[i]) for i in its]), np.array([np.std(by[i]) for i in its]), len(by[its[0]])
curves = {
  4: [('Rejection oracle (CPU, s17)', 'fig_3_7_rejection_oracle_cpu_session17.csv', 'rejection_n4', None),
      ('Goal GAN, unit noise (CPU, s15)', 'fig_3_7_baselines_cpu_session15.csv', 'goalgan_noise1', 3),
      ('GAN fit all, unit noise (CPU, s15)', 'fig_3_7_baselines_cpu_session15.csv', 'gan_fit_all_noise1', None),
      ('Uniform, L2 reward (CPU, s15)', 'fig_3_7_baselines_cpu_session15.csv', 'uniform_l2', None),
      ('Uniform (H200, s11)', 'uniform_point456d_h200_session11.csv', 'h200_N4', None)],
  5: [('Rejection oracle (CPU, s17)', 'fig_3_7_rejection_oracle_cpu_session17.csv', 'rejection_n5', None),
      ('Goal GAN, noise 0.1 (H200, s12)', 'goalgan_point456d_h200_session12.csv', 'n5_c0', None),
      ('GAN fit all, noise 0.1 (CPU, s15)', 'fig_3_7_baselines_cpu_session15.csv', 'gan_fit_all_n5_noise0.1', None),
      ('Uniform (H200, s11)', 'uniform_point456d_h200_session11.csv', 'h200_N5', None)],
  6: [('Rejection oracle (CPU, s17)', 'fig_3_7_rejection_oracle_cpu_session17.csv', 'rejection_n6', None),
      ('Goal GAN, noise 0.1 (H200, s12)', 'goalgan_point456d_h200_session12.csv', 'n6_c0', None),
      ('GAN fit all, noise 0.1 (CPU, s15)', 'fig_3_7_baselines_cpu_session15.csv', 'gan_fit_all_n6_noise0.1', None),
      ('Uniform (H200, s11)', 'uniform_point456d_h200_session11.csv', 'h200_N6', None)],
}
COLORS = {'Rejection oracle': 'C3', 'Goal GAN': 'C0', 'GAN fit all': 'C2', 'Uniform': 'C7'}
fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharey=True)
for ax, (n, cs) in zip(axes, curves.items()):
  for label, path, run, ms in cs:
    try:
      it, m, s, k = load(path, run, ms)
    except (IndexError, KeyError):
      continue
    if len(it) == 0: continue
    color = 'C1' if 'L2' in label else COLORS[label.split(',')[0].split(' (')[0]]
    ax.plot(it, m, color=color, label=f'{label}, {k} seeds')
    ax.fill_between(it, m - s, m + s, color=color, alpha=0.2)
  ax.set_title(f'N = {n} point mass'); ax.set_xlabel('outer iteration'); ax.set_xlim(0, 200)
  ax.grid(alpha=0.3); ax.legend(fontsize=7, loc='lower right')
axes[0].set_ylabel('coverage')
fig.suptitle('Fig. 3.7 baselines with the Rejection Sampling oracle (mean +- std over seeds)')
fig.tight_layout(); fig.savefig(sys.argv[1], dpi=110)
