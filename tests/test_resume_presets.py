"""Resume is bit-identical on real presets, one of each method family.

Each test runs a tiny preset straight through, then again stopped after an
iteration past a checkpoint (as a crash leaves it: no final checkpoint),
resumes that through the command line, and compares every metric line
with the straight run's, bit for bit (only wall-clock fields differ). All
three launches run in this process, so they compile alike.

Each compiles a real outer iteration (one to six minutes on 2 shared
cores); the cheapest family runs by default and the rest under `-m slow`.
"""

from __future__ import annotations

import contextlib
import io
import json
import pathlib

import pytest

import run_records
import tiny
from train import cli, presets, runner

ITERATIONS, CHECKPOINT_EVERY, STOP_AFTER = 4, 2, 3

# Sizes from the families' own step tests; iterations come from the run.
FAMILIES = {
    'goal': ('goalgan_point2d', dict(
        num_envs=16, num_goals=48, num_new_goals=32, gan_iterations=5,
        gan_pretrain_iterations=5, eval_every=1, policy_iterations=3)),
    'start': ('brownian_gmaze', dict(tiny.BROWNIAN_GMAZE)),
    'her': ('goalgail_four_rooms', dict(
        num_envs=4, horizon=30, cycles=2, updates_per_cycle=3, batch_size=32,
        replay_episodes=6, num_eval_goals=8, hidden=(16, 16), num_demos=3,
        discriminator_updates=2)),
    'skills': ('snn_swimmer', dict(num_envs=4, horizon=6, sim_dt=0.01,
                                   hidden=(8,), value_hidden=(8,))),
    'hippo': ('hippo_snake_gather', dict(
        task='swimmer', num_envs=3, horizon=12, ppo_epochs=1,
        skill_hidden=(8,), manager_hidden=(8,), value_hidden=(8,))),
    'guapo': ('guapo_peg', dict(
        num_envs=2, horizon=40, updates_per_iteration=3, batch_size=16,
        replay_capacity=200, hidden=(16,), eval_episodes=1)),
}
# Measured on CPU, 2 cores, shared (load about 14), 2026-12-21, per test:
# hippo 69 s, start 108 s, skills 159 s, her 258 s, goal 330 s, guapo 339 s.
# The cheapest runs by default.
DEFAULT = ('hippo',)


_lines = run_records.metrics_lines


def _check_resume(family: str, tmp_path: pathlib.Path) -> None:
  name, overrides = FAMILIES[family]
  exp = presets.build_experiment(presets.PRESETS[name](**overrides), name)
  options = runner.RunOptions(iterations=ITERATIONS,
                              checkpoint_every=CHECKPOINT_EVERY, plot_every=0)
  quiet = io.StringIO()
  straight = tmp_path / 'straight'
  assert runner.run(exp, straight, options, preset=name,
                    out=quiet).status == 'completed'
  killed = tmp_path / 'killed'
  result = runner.run(exp, killed, options, preset=name, out=quiet,
                      stop_after=STOP_AFTER)
  assert result.status == 'stopped'
  assert len(_lines(killed)) == STOP_AFTER  # one line past the checkpoint
  err = io.StringIO()
  with contextlib.redirect_stdout(quiet), contextlib.redirect_stderr(err):
    code = cli.main(['--resume', str(killed)])
  assert code == 0, err.getvalue()
  launches = json.loads((killed / 'config.json').read_text())['launches']
  assert [l['start_iteration'] for l in launches] == [0, CHECKPOINT_EVERY]
  want, got = _lines(straight), _lines(killed)
  assert len(want) == ITERATIONS
  # Exact equality: the same programs on the same state, restored bitwise.
  assert got == want


@pytest.mark.parametrize('family', DEFAULT)
def test_resume_matches_a_straight_run(family, tmp_path):
  _check_resume(family, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize('family', sorted(set(FAMILIES) - set(DEFAULT)))
def test_resume_matches_a_straight_run_slow(family, tmp_path):
  _check_resume(family, tmp_path)
