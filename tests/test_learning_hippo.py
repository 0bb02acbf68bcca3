"""Chapter 2's HiPPO family learns: short runs of its presets, launched as a
user launches them (tests/learning_runs.py), with a metric that rises.

Each test trains one preset at a small size with a fixed seed and compares
a metric early in the run with the same metric late in it. Each margin was
checked against the same run with its learning rates set to 0 (the
numbers are in the docstrings): a learner that does not learn misses it.
Times are wall-clock on CPU, 2 cores (shared), 2026-12-21, compile
included; the presets step MuJoCo C physics there (physics auto).
"""

from __future__ import annotations

import pytest

from tests import learning_runs

# The tests measure learning, not the preset sizes: they run the presets'
# own code paths (networks, optimiser, task) at fewer envs and shorter
# horizons, so that a run compiles and trains within about a minute.


@pytest.mark.slow
@pytest.mark.optimized
def test_diayn_block_hopper_discriminator_tells_the_skills_apart():
  """DIAYN pretraining (Fig. 2.12, wall-less Block Hopper) learns skills
  that its discriminator tells apart. Over iterations 1-5 -> 16-20 the
  discriminator's skill accuracy on each new batch, before it trains on
  it, rose 0.17 -> 0.70 (chance: 1/6), and DIAYN's reward (the mutual
  information bound, log q(z|s') - log p(z)) -0.15 -> 0.89. With the
  discriminator's learning rate and TRPO's max_kl at 1e-12 (the configs
  refuse 0) they went 0.16 -> 0.25 and -0.17 -> -0.02. 26-51 s
  as the host's load varied, compile included.
  """
  # 8 envs of 100 steps: 800 samples an iteration are enough for the
  # 6-way discriminator and small enough to run 20 iterations in a minute.
  runs = learning_runs.train('diayn_block_hopper',
                             dict(num_envs=8, horizon=100), iterations=20)
  early, late = learning_runs.early_late(
      learning_runs.series(runs, 'discriminator_accuracy'), 5)
  assert early < 0.3, early
  assert late > 0.5, (early, late)
  assert late > early + 0.25, (early, late)
  early, late = learning_runs.early_late(
      learning_runs.series(runs, 'mutual_information_bound'), 5)
  assert late > 0.5, (early, late)
  assert late > early + 0.5, (early, late)
