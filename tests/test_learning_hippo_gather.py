"""HiPPO and its Fig. 2.9 and 2.11 comparisons learn on Snake Gather at
small scale.

Each test launches a preset as a user does (`python -m train NAME ...`,
tests/learning_runs.py) with one fixed seed, 8 envs of 200 steps, and
compares the return over the run's first iterations with the return over
its last. At this horizon Gather's apples are too sparse for a signal (the
return stays near 0), so every run adds the CoM-speed proxy reward through
the env group's field (`com_reward 1`, SNN4HRL's flat baseline's shaping,
envs/gather.py): the policy must learn to move the Snake. The return
includes the proxy.

Each margin was checked once against the same run with both learning rates
(policies and baselines) at 1e-12 (the launcher refuses 0), which moves no
weight measurably: the return of that control drifts only with the
episodes' noise, and misses the margin (the numbers are in each test's
docstring). The numbers are these runs under the test process's XLA flags
(tests/conftest.py), with XLA's optimisation passes on (`optimized`).

Times: pytest's wall time per test, CPU, 2 cores shared with other work,
2026-12-21; the first iteration's compile (about 30 s) is much of each.
"""

from __future__ import annotations

import pytest

from tests import learning_runs

# 8 envs of 200 steps with the CoM proxy: the presets' A.2 batches (12
# episodes of 8000 steps) shrunk to about a second an iteration.
SMALL = {'num_envs': 8, 'horizon': 200, 'com_reward': 1.0}


def _early_late(name, iterations, window, **overrides):
  runs = learning_runs.train(name, {**SMALL, **overrides}, iterations,
                             extra=('--seeds', '1'))
  values = learning_runs.series(runs, 'return')
  assert len(values) == iterations, values
  early, late = learning_runs.early_late(values, window)
  print(f'{name} return: {[round(v, 3) for v in values]}; '
        f'early {early:.3f} late {late:.3f}')
  return early, late


@pytest.mark.slow
@pytest.mark.optimized
def test_hippo_snake_gather_return_rises():
  """HiPPO (p ~ U{5..15}, Figs. 2.9-2.11): manager and skills trained
  jointly. The return over the first 5 of 20 iterations 5.13, over the last
  5 6.85 (+1.72); with both learning rates at 1e-12 4.52 -> 4.92 (+0.40).
  62 s."""
  early, late = _early_late('hippo_snake_gather', 20, 5)
  assert late > early + 1.0


@pytest.mark.slow
@pytest.mark.optimized
def test_ppo_snake_gather_return_rises():
  """Flat PPO (Fig. 2.11's baseline, at HiPPO's A.2 settings): the return
  over the first 5 of 20 iterations 2.13, over the last 5 3.40 (+1.27);
  with both learning rates at 1e-12 1.36 -> 1.49 (+0.13). 36 s."""
  early, late = _early_late('ppo_snake_gather', 20, 5)
  assert late > early + 0.7
