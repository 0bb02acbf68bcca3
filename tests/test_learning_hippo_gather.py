"""HiPPO, its Fig. 2.9 ablations and Fig. 2.11's HierVPG and flat PPO
learn on Snake Gather at small scale (on Ant Gather:
tests/test_learning_hippo.py).

Each test launches a preset as a user does (`python -m train NAME ...`,
tests/learning_runs.py) with one fixed seed, 8 envs of 200 steps (with action
repeat, 40 decisions of 10 steps), and compares the return
over the run's first iterations with the return over its last. At this
horizon Gather's apples are too sparse for a signal (HiPPO's return on
Snake Gather is 0.0 in each of 10 iterations), so every run adds the
CoM-speed proxy reward through the env group's field (`com_reward 1`,
SNN4HRL's flat baseline's shaping, envs/gather.py): the policy must learn
to move the robot. The return includes the proxy.

Each margin was checked once against the same run with both learning rates
(policies and baselines) at 1e-12 (the launcher refuses 0): Adam moves each
weight by about the rate a step, so the control's return drifts only with
the episodes' noise, and misses the margin (the numbers are in each test's
docstring). The numbers are these runs under the test process's XLA flags
(tests/conftest.py), with XLA's optimisation passes on (`optimized`).

Times: pytest's wall time per test, CPU, 2 cores shared with other work,
2026-12-21, each test run alone; the first iteration's compile (about 30 s
in a fresh process) is much of each, and the shared load moves them by
tens of seconds.

One run did not rise at first and is tested changed, as its docstring
says: HierVPG at A.2's learning rate 3e-3 leaps and then falls (-4.16), so
its test runs at 3e-4.
"""

from __future__ import annotations

import pytest

from tests import learning_runs

# 8 envs of 200 steps with the CoM proxy: the presets' A.2 batches (12
# episodes of 8000 steps) shrunk to about a second an iteration.
SMALL = {'num_envs': 8, 'horizon': 200, 'com_reward': 1.0}


def _early_late(name, iterations, window, **overrides):
  return learning_runs.trained_early_late(name, {**SMALL, **overrides},
                                          iterations, 'return', window)


@pytest.mark.slow
@pytest.mark.optimized
def test_hippo_snake_gather_return_rises():
  """HiPPO (p ~ U{5..15}, Figs. 2.9-2.11): manager and skills trained
  jointly. The return over the first 5 of 20 iterations 5.13, over the last
  5 6.85 (+1.72); with both learning rates at 1e-12 4.52 -> 4.92 (+0.40).
  36 s (62 s on a first run, compiling afresh)."""
  early, late = _early_late('hippo_snake_gather', 20, 5)
  assert late > early + 1.0


@pytest.mark.slow
@pytest.mark.optimized
def test_ppo_snake_gather_return_rises():
  """Flat PPO (Fig. 2.11's baseline, at HiPPO's A.2 settings): the return
  over the first 5 of 20 iterations 2.13, over the last 5 3.40 (+1.27);
  with both learning rates at 1e-12 1.36 -> 1.49 (+0.13). 21 s."""
  early, late = _early_late('ppo_snake_gather', 20, 5)
  assert late > early + 0.7


@pytest.mark.slow
@pytest.mark.optimized
def test_hippo_p1_snake_gather_return_rises():
  """HiPPO with p = 1 (Fig. 2.9's ablation: the manager chooses a skill at
  every step): the return over the first 5 of 20 iterations 3.99, over the
  last 5 5.35 (+1.36); with both learning rates at 1e-12 4.25 -> 4.09
  (-0.16). 31 s."""
  early, late = _early_late('hippo_p1_snake_gather', 20, 5)
  assert late > early + 0.7


@pytest.mark.slow
@pytest.mark.optimized
def test_hippo_fixed_p_snake_gather_return_rises():
  """HiPPO with a fixed p = 10 (Fig. 2.9): slower to start than p ~
  U{5..15} here (over 20 iterations only +0.73 against the control's
  +0.13), so the run is 30 iterations. The return over the first 5 4.89,
  over the last 5 7.14 (+2.25); with both learning rates at 1e-12 5.24 ->
  5.13 (-0.11). 36 s."""
  early, late = _early_late('hippo_fixed_p_snake_gather', 30, 5)
  assert late > early + 1.2


@pytest.mark.slow
@pytest.mark.optimized
def test_hier_vpg_snake_gather_return_rises_at_a_smaller_rate():
  """HierVPG (Fig. 2.11: HiPPO without PPO's clipping) at a tenth of A.2's
  learning rate (3e-4 for policies and baselines). At the preset's 3e-3
  its 10 unclipped updates a batch overshoot: the return leaps from 4.22 to
  12.10 in one iteration and then falls, the first 5 of 20 iterations 8.18,
  the last 5 4.02 (-4.16). At 3e-4 the first 5 5.73, the last 5 9.97
  (+4.25); with both learning rates at 1e-12 4.52 -> 4.92 (+0.40; without
  a step, clipping changes nothing, so this is HiPPO's control run).
  29 s."""
  early, late = _early_late('hier_vpg_snake_gather', 20, 5,
                            learning_rate=3e-4, value_learning_rate=3e-4)
  assert late > early + 2.0


@pytest.mark.slow
@pytest.mark.optimized
def test_ppo_action_repeat_snake_gather_return_rises():
  """Flat PPO with each action held 10 steps (Fig. 2.9). The horizon counts
  decisions, so 40 of them are 400 control steps (200 decisions would be
  2000 steps, 3 minutes for 20 iterations). The return over the first 5 of
  20 iterations 12.25, over the last 5 14.31 (+2.06); with both learning
  rates at 1e-12 12.51 -> 12.40 (-0.11). 35 s."""
  early, late = _early_late('ppo_action_repeat_snake_gather', 20, 5,
                            horizon=40)
  assert late > early + 1.0
