"""Chapter 2's prior methods and baselines learn at small scale.

Each test launches a preset as a user does (`python -m train NAME ...`,
tests/learning_runs.py) with one fixed seed, at sizes that run in under a
minute or two on a CPU, and compares a metric over the run's first
iterations with the same metric over its last. The margins were checked
against the same run with every learning rate at 1e-12 (the launcher
refuses 0; TRPO's step size max_kl likewise), which moves no weight
measurably: that control stays below each margin, most by far (the numbers
are in each test's docstring).

The numbers are this module's runs under pytest: the launched run inherits
the test process's $XLA_FLAGS (tests/conftest.py turns XLA's CPU fusion
emitters off), which compile slightly different programs, so the same
command typed in a shell reads the same first iterations and then drifts
apart (a shell run of each gave a rise of the same order: +9.0, +1.72,
+1.26, +19.8 for the first four tests below, in order).

Times: pytest's wall time per test, CPU, 2 cores shared with other work,
2026-12-21; the first iteration's compile is much of each.
"""

from __future__ import annotations

import pytest

from tests import learning_runs


@pytest.mark.slow
@pytest.mark.optimized
def test_com_reward_trpo_swimmer_maze0_return_rises():
  """SNN4HRL's flat baseline (Fig. 2.7a): TRPO on Swimmer Maze 0 with the
  CoM-speed proxy reward added. The return (which includes the proxy)
  over the first 3 of 15 iterations 2.84, over the last 3 10.74 (+7.9);
  with max_kl 1e-12 (no step) 2.47 -> 2.03 (-0.44). 8 envs of 200 steps
  (the preset's 100 episodes of 10k steps shrunk to under a minute). 44 s."""
  early, late = learning_runs.trained_early_late(
      'com_reward_swimmer_maze0', {'num_envs': 8, 'horizon': 200}, 15,
      'return', 3)
  assert late > early + 5.0


@pytest.mark.slow
@pytest.mark.optimized
def test_option_critic_snake_gather_return_rises():
  """Option-Critic (PPOC, Fig. 2.11) on Snake Gather. At a 200-step horizon
  the apples are too sparse for a signal (the return stays 0), so the run
  adds the CoM-speed proxy reward (`com_reward 1`, SNN4HRL's flat
  baseline's shaping): the manager, options and terminations must learn to
  move the Snake. The return over the first 5 of 15 iterations 2.31, over
  the last 5 3.89 (+1.58); with both learning rates at 1e-12 (policies,
  terminations and baselines) 2.22 -> 2.43 (+0.21). 8 envs of 200 steps.
  45 s."""
  early, late = learning_runs.trained_early_late(
      'option_critic_snake_gather',
      {'num_envs': 8, 'horizon': 200, 'com_reward': 1.0}, 15, 'return', 5)
  assert late > early + 1.0


@pytest.mark.slow
@pytest.mark.optimized
def test_mlsh_snake_gather_return_rises_across_a_manager_reset():
  """MLSH's schedule (Fig. 2.11) on Snake Gather with the CoM proxy reward
  added (`com_reward 1`, as in the Option-Critic test: the apples alone
  give no signal at this horizon). The schedule is shortened in proportion
  to the run, from 60 iterations a period (20 warm-up) to 10 (3 warm-up),
  so that 20 iterations hold a manager reset (after iteration 10) and the
  last window is the next period's joint phase: what the skills learned
  carries over to a fresh manager. The return over the first 5 of 20
  iterations 5.20, over the last 5 7.06 (+1.87); with both learning rates
  at 1e-12 5.24 -> 5.37 (+0.13). 8 envs of 200 steps. 61 s."""
  early, late = learning_runs.trained_early_late(
      'mlsh_snake_gather',
      {'num_envs': 8, 'horizon': 200, 'com_reward': 1.0, 'mlsh_period': 10,
       'mlsh_warmup': 3}, 20, 'return', 5)
  assert late > early + 1.0


@pytest.mark.slow
@pytest.mark.optimized
def test_snn_low_gear_ant_pretraining_speeds_up_the_ant():
  """SNN pretraining (Algorithm 1) on the low-gear Ant, the source of Fig.
  2.12's Ant Gather skills: the CoM-speed proxy return over the first 5 of
  30 iterations 55.4, over the last 5 69.0 (+13.5); with TRPO's max_kl
  1e-12 (no step) 50.3 -> 52.0 (+1.7). 16 envs of 200 steps (the preset's
  100 of 500 shrunk). 32 s."""
  early, late = learning_runs.trained_early_late(
      'snn_low_gear_ant', {'num_envs': 16, 'horizon': 200}, 30,
      'proxy_return', 5)
  assert late > early + 8.0


@pytest.mark.slow
@pytest.mark.optimized
def test_hiro_low_level_learns_to_reach_joint_goals():
  """HIRO's low level (Fig. A.7, goals in the joint positions) on Snake
  Gather: its goal-reaching reward -||s + g - s'||, the mean per step over
  each iteration's episodes ('low_reward'). The high level's learning rates
  are 1e-12: at this horizon Gather gives it no apple, so its goals would
  only drift with its critic's noise and change the metric's scale; held,
  they are a fixed distribution that the low level must learn to reach.
  The low level gets the original's update ratio, one DDPG step per env
  step (800 per iteration), 64 x 64 nets, an actor rate of 1e-3 in place
  of 1e-4, discount 0.5 and target rate 0.05, so that its critic settles
  within the run (at the preset's 100 steps per iteration, 1e-4 and 0.99
  the reward had not moved after 20 iterations). Over the first 5 of 30
  iterations -1.001, over the last 5 -0.736 (+0.27); with the low level's
  rates at 1e-12 too -0.925 -> -0.956 (-0.03). 8 envs of 100 steps. 102 s."""
  early, late = learning_runs.trained_early_late(
      'hiro_no_xy_snake_gather',
      {'num_envs': 8, 'horizon': 100, 'skill_hidden': [64, 64],
       'hiro_updates': 800, 'hiro.low.actor_learning_rate': 1e-3,
       'hiro.low.gamma': 0.5, 'hiro.low.target_rate': 0.05,
       'hiro.high.actor_learning_rate': 1e-12,
       'hiro.high.critic_learning_rate': 1e-12}, 30, 'low_reward', 5)
  assert late > early + 0.15


@pytest.mark.slow
@pytest.mark.optimized
def test_option_critic_fine_tuning_snn_skills_return_rises():
  """Option-Critic fine-tuning given skills (Fig. 2.12) on Snake Gather with
  the CoM-speed penalty: the options start from a snn_snake run folder (the
  golden records' small pretraining run, one iteration of 4 envs x 10
  steps: the test is that loaded skills fine-tune, not that the
  pretraining helps). The CoM proxy reward is added (`com_reward 1`) as in
  the from-scratch test; the penalty stays. The return over the first 5 of
  30 iterations 3.36, over the last 5 5.29 (+1.93); with both learning
  rates at 1e-12 3.28 -> 3.07 (-0.21). 8 envs of 200 steps. 104 s."""
  early, late = learning_runs.trained_early_late(
      'option_critic_snn_snake_gather',
      {'num_envs': 8, 'horizon': 200, 'com_reward': 1.0}, 30, 'return', 5)
  assert late > early + 1.0
