"""Draws docs/figures/arm_key_rho0_set.png: the key task's stored
rho_0 proxy set before and after cell seeding (2026-12-18), side view of the
heel, coloured by whether the key is in the lock. Run from the repository
root:
  git show 3adc9b1:envs/data/arm_key_starts.npz > /tmp/old_key.npz
  python docs/results/plot_arm_key_rho0_set.py /tmp/old_key.npz \
      envs/data/arm_key_starts.npz docs/figures/arm_key_rho0_set.png
"""
import sys

import jax.numpy as jp
import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position
import numpy as np  # pylint: disable=wrong-import-position

from envs import registry  # pylint: disable=wrong-import-position

SHOWN = 3000


def main(old, new, out):
  env = registry.make('arm_key')
  heel = env.key_targets[0]
  fig, axes = plt.subplots(1, 2, figsize=(9, 4.2), sharex=True, sharey=True)
  for ax, path, title in zip(
      axes, (old, new), ('seeds uniform over the pool (first set)',
                         'seeds uniform over heel cells (stored set)')):
    qpos = jp.asarray(np.load(path)['qpos'][:SHOWN])
    xz = np.asarray(env.start_plot_xy(qpos))
    inside = np.asarray(env.engaged(qpos))
    ax.scatter(*xz[~inside].T, s=2, c='C0',
               label=f'key out of the lock ({np.mean(~inside):.0%})')
    ax.scatter(*xz[inside].T, s=2, c='C3',
               label=f'key in the lock ({np.mean(inside):.0%})')
    ax.scatter(heel[0], heel[2], s=80, c='k', marker='*',
               label='heel at the goal')
    legend = ax.legend(fontsize=7, loc='lower left')
    for handle in legend.legend_handles:
      handle.set_sizes([20])
    ax.set_title(title, fontsize=9)
    ax.set_xlabel('heel x (m)')
  axes[0].set_ylabel('heel z (m)')
  fig.suptitle(f'Key insertion: stored rho_0 proxy set (A.4), {SHOWN} of '
               '20000 starts, side view')
  fig.tight_layout()
  fig.savefig(out, dpi=120)


if __name__ == '__main__':
  main(*sys.argv[1:4])
