"""Chapter 2's HiPPO family learns: short runs of its presets, launched as a
user launches them (tests/learning_runs.py), with a metric that rises.

Each test trains one preset at a small size with a fixed seed and compares
a metric early in the run with the same metric late in it. Each margin was
checked against the same run with its learning rates at 1e-12 (the
configs refuse 0; the numbers are in the docstrings): a learner that
does not learn misses it.
Times are wall-clock on CPU, 2 cores (shared), 2026-12-21, compile
included; the presets step MuJoCo C physics there (physics auto).

HiPPO, its fixed-p and p = 1 ablations, HierVPG and flat PPO are tested
on Ant Gather with the env's dense CoM-speed reward added (see
_ANT_COM_SPEED). The other presets have no test here: their rewards are
sparse, and at the sizes that train within about two minutes there
(2026-12-21) none rose clearly.

Flat PPO is tested on Block Half-Cheetah with the first wall 1 m out
(_NEAR_WALL), the walls' own reward: there it learns. HiPPO at the same
settings did not rise clearly (0.184 -> 0.228 walls an episode over
iterations 1-10 -> 91-100, 108 s).

At the tasks' own first walls: the untrained Hopper falls before the first wall, 3 m out, so every return
was 0 and there is nothing to learn from (HiPPO, 8 envs x 100 steps, 3
iterations; flat PPO, 16 envs x 1000 steps, 20 iterations, its episodes
ending after about 45 steps). Block Half-Cheetah, 16 envs x 1000 steps: flat PPO 0.15 -> 0.31 walls an
episode over iterations 1-5 -> 26-30 in one launch, 0.28 -> 0.30 in
another of the same flags, against 0.19 -> 0.13 with its learning rates at
1e-12; HiPPO 0.10 -> 0.06 over 25 iterations; PPO with action repeat 10
fell to 0 from iteration 2; the PPO manager over DIAYN skills (20
pretraining iterations) 0.04 -> 0.11 over 15. DIAYN on the wall-less
Half-Cheetah (16 envs x 100 steps): skill accuracy 0.17 -> 0.22 over
iterations 1-10 -> 91-100, and 0.17 -> 0.20 over 1-10 -> 31-40 with a
discriminator learning rate of 3e-3 (the preset's: 3e-4). Gather under the CoM-speed penalty: HiPPO's
return stayed at -0.09 (Snake, 8 envs x 500 steps, 25 iterations) and
-0.08 (Ant, 8 envs x 250 steps, discount 0.99, 70 iterations). Flat
PPO with action repeat 10 on Ant Gather with the CoM-speed reward (as the
tests below, 40 iterations): 1279 -> 1296 over iterations 1-5 -> 36-40,
against 1194 -> 1199 with its learning rates at 1e-12.
"""

from __future__ import annotations

import pytest

from tests import learning_runs

# The tests measure learning, not the preset sizes: they run the presets'
# own code paths (networks, optimiser, and the task, except where a test
# adds a reward) at fewer envs and shorter horizons, so that a run
# compiles and trains within about a minute.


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


# Ant Gather's own reward (+1 an apple, -1 a bomb) almost never pays at a
# size that trains in a minute: flat PPO at 8 envs x 1000 steps returned
# between -0.125 and 0.25, mostly 0, in each of 40 iterations. These tests
# add the Gather env's dense CoM-speed reward (`com_reward` 1, the
# pretraining task's reward, which SNN4HRL's flat baseline adds): each
# method's updates then learn, on the preset's robot, networks and
# optimiser, to move the Ant's CoM faster. 8 envs x 250 steps, discount
# 0.99 (a 100-step horizon, inside the 250-step episode; A.2's 0.999 is
# for 5000 steps), 40 iterations: 25-75 s each.
_ANT_COM_SPEED = dict(com_reward=1.0, num_envs=8, horizon=250, gamma=0.99)


def _ant_com_speed_returns(name: str) -> tuple[float, float]:
  """The mean return over iterations 1-10 and 31-40 of preset `name` on
  Ant Gather with the CoM-speed reward."""
  runs = learning_runs.train(name, _ANT_COM_SPEED, iterations=40)
  return learning_runs.early_late(learning_runs.series(runs, 'return'), 10)


@pytest.mark.slow
@pytest.mark.optimized
def test_hippo_ant_gather_learns_to_move_its_com_faster():
  """HiPPO (p ~ U{5..15}): return over iterations 1-10 -> 31-40 rose
  74.6 -> 87.8; with its learning rates at 1e-12, 76.2 -> 74.4, and no
  10-iteration window of that run above 78.1. 55-74 s."""
  early, late = _ant_com_speed_returns('hippo_ant_gather')
  assert late > 83.0, (early, late)
  assert late > early + 7.0, (early, late)


@pytest.mark.slow
@pytest.mark.optimized
def test_hippo_fixed_p_ant_gather_learns_to_move_its_com_faster():
  """HiPPO with a fixed p = 10 (Fig. 2.9): return over iterations 1-10 ->
  31-40 rose 80.8 -> 104.9; with its learning rates at 1e-12, 75.2 ->
  75.9, no 10-iteration window above 78.0. 47-49 s."""
  early, late = _ant_com_speed_returns('hippo_fixed_p_ant_gather')
  assert late > 92.0, (early, late)
  assert late > early + 12.0, (early, late)


@pytest.mark.slow
@pytest.mark.optimized
def test_hippo_p1_ant_gather_learns_to_move_its_com_faster():
  """HiPPO with p = 1 (Fig. 2.9, the manager choosing every step): return
  over iterations 1-10 -> 31-40 rose 78.5 -> 108.3; with its learning
  rates at 1e-12, 73.1 -> 71.7, no 10-iteration window above 73.1.
  34-52 s."""
  early, late = _ant_com_speed_returns('hippo_p1_ant_gather')
  assert late > 92.0, (early, late)
  assert late > early + 12.0, (early, late)


@pytest.mark.slow
@pytest.mark.optimized
def test_hier_vpg_ant_gather_learns_to_move_its_com_faster():
  """HierVPG (Fig. 2.11, HiPPO's ratios unclipped): return over iterations
  1-10 -> 31-40 rose 57.6 -> 96.9 (the unclipped first updates lose some
  first); with its learning rates at 1e-12, 76.2 -> 74.4, no 10-iteration
  window above 78.1. 40-41 s."""
  early, late = _ant_com_speed_returns('hier_vpg_ant_gather')
  assert late > 85.0, (early, late)
  assert late > early + 15.0, (early, late)


@pytest.mark.slow
@pytest.mark.optimized
def test_flat_ppo_ant_gather_learns_to_move_its_com_faster():
  """Flat PPO (Fig. 2.11's baseline, A.2's optimiser): return over
  iterations 1-10 -> 31-40 rose 82.0 -> 96.1; with its learning rates at
  1e-12, 79.1 -> 79.7, no 10-iteration window above 82.1. 24-32 s."""
  early, late = _ant_com_speed_returns('ppo_ant_gather')
  assert late > 89.0, (early, late)
  assert late > early + 7.0, (early, late)


# Block Half-Cheetah with its first wall 1 m out (`first_wall`; the task's
# 4 m): an untrained Cheetah clears it in about one episode of five, so
# the walls' own reward (+1 a wall) is a signal a short run learns from.
# 32 envs x 200 steps, PPO's step 1e-3 (A.2's 3e-4 moves too little in
# 100 short iterations), 100 iterations.
_NEAR_WALL = dict(first_wall=1.0, num_envs=32, horizon=200,
                  learning_rate=1e-3)


@pytest.mark.slow
@pytest.mark.optimized
def test_ppo_block_half_cheetah_learns_to_clear_a_near_wall():
  """Flat PPO on Block Half-Cheetah (Fig. 2.9), the walls' reward alone:
  walls cleared an episode over iterations 1-10 -> 91-100 rose 0.175 ->
  0.375 (0.174 -> 0.356 from a shell); with the learning rate at 1e-12,
  0.153 -> 0.222, no 10-iteration window above 0.25. 59 s, CPU, 2 cores
  shared, 2026-12-21."""
  runs = learning_runs.train('ppo_block_half_cheetah', _NEAR_WALL,
                             iterations=100)
  early, late = learning_runs.early_late(
      learning_runs.series(runs, 'return'), 10)
  print(f'walls an episode: early {early:.3f} late {late:.3f}')
  assert late > 0.3, (early, late)
  assert late > early + 0.12, (early, late)
