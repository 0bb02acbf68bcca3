"""Golden records: every preset's resolved config and first outer iteration.

What they pin, for every preset of the registry (`python -m train list`):
  - tests/golden/configs.json: the fully resolved config as a new run's
    config.json writes it (physics 'auto' resolved as on a CPU host).
    Checked by the default suite; no compile.
  - tests/golden/first_iteration.json: `python -m train NAME --iterations 1`
    at the small scale of tests/golden/harness.py `small_overrides` (per
    method family: few envs, short horizons, few updates), on the CPU under
    tests/conftest.py's XLA settings: config.json's config, steps per
    iteration and task metric, and iteration 1's metrics.jsonl row, every
    float compared by its bit pattern. All presets run under `-m slow`; one
    preset per method family runs in the default suite.

The records exist so that a refactor can show it changes nothing for users'
results. Regenerate them (`python -m tests.golden.update [--only NAME]`) only
when a change is meant to alter results, saying so in its commit, or to
record them on another host kind from an unchanged tree: bit patterns
depend on the CPU and the compiler, so on a host other than the recorded
one (first_iteration.json's `host`) the metric comparison is skipped.
"""

import json

import pytest

from tests.golden import harness
from train import configs

_CONFIGS = harness.read(harness.CONFIGS)
_FIRST = harness.read(harness.FIRST_ITERATION)
_RECORDED = _FIRST.get('presets', {})
# One preset per method family, the cheapest measured: the default suite's
# share of the first-iteration records.
REPRESENTATIVES = ('point_ppo', 'uniform_gmaze', 'her_four_rooms',
                   'snn_swimmer', 'hier_snn_swimmer_gather',
                   'ppo_swimmer_gather', 'mb_perfect_peg')


def test_every_preset_has_a_golden_config():
  names = harness.preset_names()
  assert sorted(_CONFIGS) == names, (
      'presets without a golden config: '
      f'{sorted(set(names) - set(_CONFIGS))}; records of no preset: '
      f'{sorted(set(_CONFIGS) - set(names))} (python -m tests.golden.update '
      '--configs, only for a change meant to alter results)')


@pytest.mark.parametrize('name', sorted(_CONFIGS))
def test_resolved_config_is_unchanged(name):
  got = harness.resolved_config(name)
  want = _CONFIGS[name]
  changed = {k: (want.get(k, '<absent>'), got.get(k, '<absent>'))
             for k in sorted(set(got) | set(want)) if got.get(k, object()) !=
             want.get(k, object()) or type(got.get(k)) is not type(want.get(k))}
  assert not changed, f'{name}: field: (golden, now): {changed}'


_FLAT = harness.read(harness.FLAT_CONFIGS)


@pytest.mark.parametrize('name', sorted(_FLAT))
def test_config_tree_gives_every_flat_key_its_old_value(name):
  """Each key of the configs the flat presets resolved to reads the same
  value from the preset's config now, through the short forms: the tree is
  the same config."""
  old = _FLAT[name]
  # Read through the tree's short forms, never passed through as it is.
  assert configs.is_tree(harness.config_type(name)), name
  got = harness.flat_view(name, harness.resolved_config(name), old)
  changed = {k: (old[k], got.get(k, '<absent>')) for k in old
             if json.dumps(got.get(k)) != json.dumps(old[k])
             or type(got.get(k)) is not type(old[k])}
  assert not changed, f'{name}: key: (flat, tree): {changed}'


def test_every_family_has_a_representative():
  families = {harness.family(n) for n in harness.preset_names()}
  assert {harness.family(n) for n in REPRESENTATIVES} == families


def _check_first_iteration(name):
  if name not in _RECORDED:
    pytest.fail(f'{name} has no first-iteration record (python -m '
                f'tests.golden.update --only {name})')
  if _FIRST.get('host') != harness.host():
    pytest.skip(f'records made on {_FIRST.get("host")}, this host is '
                f'{harness.host()}')
  want = dict(_RECORDED[name])
  want.pop('seconds', None)
  got = harness.first_iteration(name)
  # What config.json wrote is the golden config with the small overrides.
  # Less what the run itself sets: the skills it loaded, its length.
  unset = harness.leaf_paths(name, ('skill_run', 'skill_checkpoint',
                                    'iterations')).values()
  expected = harness.without_leaves(harness.with_overrides(
      name, _CONFIGS[name], got['overrides']), unset)
  written = {k: v for k, v in harness.without_leaves(
      got['config'], unset).items() if k in expected}
  assert written == expected, f'{name}: config.json differs from the golden ' \
      'config plus the small overrides'
  # The record may predate the config trees: its flat keys are read through
  # the tree's short forms (a tree's record is compared as it is).
  assert harness.recorded_view(name, got['config'], want['config']) == \
      want['config'], f'{name}: config changed'
  for key in ('overrides', 'env_steps_per_iteration', 'task_metric'):
    assert got[key] == want[key], f'{name}: {key} changed'
  got_bits = harness.float_bits(got['metrics'])
  want_bits = harness.float_bits(want['metrics'])
  changed = {
      f'seed {seed} {k}': (want['metrics'][seed].get(k),
                           got['metrics'].get(seed, {}).get(k))
      for seed in want_bits for k in sorted(
          set(want_bits[seed]) | set(got_bits.get(seed, {})))
      if want_bits[seed].get(k) != got_bits.get(seed, {}).get(k)}
  assert set(got_bits) == set(want_bits), f'{name}: seeds changed'
  assert not changed, (f'{name}: first-iteration metrics (golden, now) '
                       f'differ: {changed}')


@pytest.mark.parametrize('name', REPRESENTATIVES)
def test_first_iteration_of_one_preset_per_family(name):
  _check_first_iteration(name)


@pytest.mark.slow
@pytest.mark.parametrize('name', [n for n in harness.preset_names()
                                  if n not in REPRESENTATIVES])
def test_first_iteration_is_unchanged(name):
  _check_first_iteration(name)
