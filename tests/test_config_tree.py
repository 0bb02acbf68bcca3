"""The presets' config trees: dotted and short-form overrides, one-line
errors, help, the JSON round trip, and old flat run folders read onto the
tree (train/configs.py, train/registry.py)."""

import contextlib
import dataclasses
import io
import json
import pathlib
import types
from typing import ClassVar

import pytest

from mjx_scales import goal_training, ppo, trainer, trpo
from train import cli, configs, goal_presets, presets, registry, runner
from train import hippo_presets, skill_presets, start_presets
from train.errors import UsageError

FLAT_RUN = (pathlib.Path(__file__).parent / 'fixtures' /
            'goalgan_ant_maze_flat_config.json')


@dataclasses.dataclass(frozen=True)
class _Group:
  rate: float = 1.0
  width: int = 8


@dataclasses.dataclass(frozen=True)
class _Tree:
  SHORT_FORMS: ClassVar[dict[str, tuple[str, ...]]] = {
      'old_rate': ('a.rate', 'b.rate')}
  seed: int = 0
  a: _Group = dataclasses.field(default_factory=_Group)
  b: _Group = dataclasses.field(default_factory=lambda: _Group(width=4))


def test_short_forms_are_unique_last_components_and_declared_names():
  assert configs.short_forms(_Tree) == {'old_rate': ('a.rate', 'b.rate')}
  assert configs.resolve_key(_Tree, 'a.width') == ('a.width',)
  assert configs.resolve_key(_Tree, 'seed') == ('seed',)
  tree = configs.apply_overrides(_Tree(), {'old-rate': '2', 'b.width': '3'},
                                 'toy')
  assert tree == _Tree(a=_Group(rate=2.0), b=_Group(rate=2.0, width=3))
  assert configs.replace_keys(_Tree(), {'a.rate': 5.0}).a.rate == 5.0


def test_a_shared_short_form_is_a_one_line_error_listing_the_paths():
  with pytest.raises(UsageError) as e:
    configs.apply_overrides(_Tree(), {'rate': '2'}, 'toy')
  assert str(e.value) == ("--rate is ambiguous for preset 'toy'; set one of "
                          '--a.rate, --b.rate')
  with pytest.raises(UsageError, match='--a is a group of settings'):
    configs.apply_overrides(_Tree(), {'a': '2'}, 'toy')
  with pytest.raises(UsageError, match='did you mean --old_rate'):
    configs.apply_overrides(_Tree(), {'old_rat': '2'}, 'toy')


def test_a_tree_reads_back_from_json_onto_the_preset_it_came_from():
  preset = registry.Preset(_Tree(seed=3, b=_Group(width=16)), 'ch. 1', 'toy')
  assert preset(old_rate=0.5) == _Tree(seed=3, a=_Group(rate=0.5),
                                       b=_Group(rate=0.5, width=16))
  data = configs.to_json(preset.config)
  assert configs.from_json(preset.config, data) == preset.config
  assert configs.from_json(_Tree, data) == preset.config
  # A field the saved data lacks takes the preset's value, not the class's.
  del data['b']['width']
  assert configs.from_json(preset.config, data).b.width == 16
  assert registry.preset_config(preset) is preset.config
  assert registry.config_type(preset) is _Tree
  assert registry.config_type(_Group) is _Group
  rows = dict((flag, default) for flag, _, default in
              configs.describe(preset.config))
  assert rows['--b.width'] == '16' and rows['--seed'] == '3'


def test_a_flat_record_is_read_through_the_short_forms():
  flat = {'seed': 1, 'old_rate': 0.25, 'a.width': 2}
  assert configs.is_flat_record(_Tree, flat)
  assert configs.from_json(_Tree(), flat) == _Tree(
      seed=1, a=_Group(rate=0.25, width=2), b=_Group(rate=0.25, width=4))
  with pytest.raises(UsageError, match='predates the config-tree format'):
    configs.from_json(_Tree(), {'seed': 1, 'gone': 2})
  assert not configs.is_flat_record(_Group, {'rate': 1.0})


def _tree_presets():
  return sorted(n for n, p in presets.PRESETS.items()
                if not isinstance(p, type))


def test_the_converted_families_are_instances_of_one_tree_each():
  names = _tree_presets()
  kinds = {type(presets.PRESETS[n].config) for n in names}
  assert kinds == {goal_presets.GoalExperiment,
                   start_presets.StartExperiment,
                   skill_presets.SkillExperiment,
                   hippo_presets.HiPPOExperiment}
  # Goal 74, start 19, skill 8 (SNN 6, DIAYN 2), HiPPO and its
  # comparisons 68 (Fig. 2.12's 20 and the mazes' CoM-reward baselines 5).
  assert len(names) == 74 + 19 + 8 + 68
  config = presets.PRESETS['goalgan_ant_maze'].config
  # The library's own configs, nested as they are.
  assert isinstance(config.optimizer.trpo, trpo.TRPOConfig)
  assert isinstance(config.optimizer.ppo, ppo.PPOConfig)
  assert isinstance(config.training, goal_training.GoalTrainingConfig)


def test_dotted_and_short_forms_set_the_same_leaf():
  base = presets.PRESETS['goalgan_point2d'].config
  dotted = configs.apply_overrides(
      base, {'optimizer.ppo.learning_rate': '3e-4',
             'training.num_envs': '128', 'networks.hidden': '64,64',
             'curriculum.method': 'uniform', 'env.physics': 'c',
             'optimizer.trpo.max_kl': '0.02'}, 'goalgan_point2d')
  short = configs.apply_overrides(
      base, {'learning_rate': '3e-4', 'num_envs': '128', 'hidden': '64,64',
             'curriculum': 'uniform', 'physics': 'c', 'max-kl': '0.02'},
      'goalgan_point2d')
  assert dotted == short
  assert short.optimizer.ppo.learning_rate == 3e-4
  assert short.training.num_envs == 128
  assert short.networks.hidden == (64, 64)
  assert short.curriculum.method == 'uniform'
  assert short.env.physics == 'c' and short.physics == 'c'


def test_an_old_flat_name_sets_every_leaf_it_fed():
  cls = goal_presets.GoalExperiment
  assert configs.resolve_key(cls, 'value_learning_rate') == (
      'optimizer.trpo.value_learning_rate',
      'optimizer.ppo.value_learning_rate')
  config = configs.apply_overrides(
      presets.PRESETS['point_ppo'].config,
      {'value_learning_rate': '0.01', 'mean_bound_coef': '2',
       'ppo_epochs': '3', 'ppo_minibatches': '2', 'normalize_obs': 'false'},
      'point_ppo')
  assert config.optimizer.trpo.value_learning_rate == 0.01
  assert config.optimizer.ppo.value_learning_rate == 0.01
  assert config.optimizer.trpo.mean_bound_coef == 2.0
  assert config.optimizer.ppo.mean_bound_coef == 2.0
  assert (config.optimizer.ppo.epochs, config.optimizer.ppo.num_minibatches,
          config.training.normalize_observations) == (3, 2, False)


def test_unknown_keys_and_groups_are_one_line_errors():
  base = presets.PRESETS['goalgan_point2d'].config
  with pytest.raises(UsageError, match=r'--optimizer\.ppo is a group'):
    configs.apply_overrides(base, {'optimizer.ppo': '1'}, 'goalgan_point2d')
  with pytest.raises(UsageError, match='did you mean --num_envs'):
    configs.apply_overrides(base, {'num_env': '1'}, 'goalgan_point2d')
  with pytest.raises(UsageError, match=r'--max_kl expects a float'):
    configs.apply_overrides(base, {'max_kl': 'big'}, 'goalgan_point2d')


def _launch(*argv):
  out, err = io.StringIO(), io.StringIO()
  with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
    code = cli.main(list(argv))
  return code, out.getvalue(), err.getvalue()


def test_values_are_validated_before_compiling(tmp_path):
  for flags, message in (
      (['--num_envs', '0'], 'num_envs must be a positive integer, got 0'),
      (['--training.num_envs', '4'], 'num_envs * policy_iterations = 4 * 5'),
      (['--curriculum', 'nope'], "unknown curriculum 'nope'"),
      (['--horizon', '-1'], 'horizon must be >= 0'),
      (['--optimizer.trpo.max_kl', '0'], 'max_kl must be > 0'),
      (['--r_min', '0.95'], 'need 0 <= r_min < r_max <= 1'),
      (['--training.update_inputs', 'achieved'], 'set by the curriculum')):
    code, _, err = _launch('goalgan_point2d', *flags, '--run-dir',
                           str(tmp_path / 'run'))
    assert code != 0 and message in err, (flags, err)
    assert err.count('\n') == 1, err
    assert not (tmp_path / 'run').exists()


def test_preset_help_lists_dotted_flags_and_short_forms():
  code, out, _ = _launch('brownian_gmaze', '--help')
  assert code == 0
  assert '--optimizer.ppo.learning_rate' in out
  assert '--curriculum.brownian_horizon' in out
  assert 'optimizer group:' in out and 'short forms' in out
  line = next(l for l in out.splitlines()
              if l.strip().startswith('--optimizer.trpo.mean_bound_coef '))
  assert line.split()[-1] == '1.0'  # the preset's value, not the class's
  code, out, _ = _launch('list')
  assert code == 0 and 'goalgan_ant_maze' in out
  assert 'ch. 3.5 Figs. 3.2b, 3.3, 3.4' in out


def test_every_tree_preset_round_trips_through_json_exactly():
  for name in _tree_presets():
    config = presets.PRESETS[name].config
    text = json.dumps(configs.to_json(config))
    assert configs.from_json(config, json.loads(text)) == config, name
    assert configs.from_json(type(config), json.loads(text)) == config, name


def _flat_record():
  return json.loads(FLAT_RUN.read_text())


def test_a_flat_run_folder_maps_onto_the_tree_with_its_values():
  record = _flat_record()
  preset = presets.PRESETS[record['preset']]
  config = configs.from_json(preset.config, record['config'])
  # Every saved value is where its short form puts it ...
  for key, value in record['config'].items():
    for path in configs.resolve_key(type(config), key):
      got = configs.to_json(configs.get_path(config, path))
      assert got == value, (key, path)
  # ... and the rest is the preset's (as the flat run's library configs
  # were): the same config a new run of the preset on this host would take.
  assert config == preset(physics='c')
  exp = types.SimpleNamespace(config=config)
  options = runner.RunOptions(iterations=300, seeds=3, base_seed=0)
  warnings = runner.check_resume(record, exp, record['preset'], options)
  assert len(warnings) == 1 and 'predates the config tree' in warnings[0]


def test_a_flat_record_with_an_unmappable_field_is_a_one_line_error():
  record = _flat_record()
  saved = dict(record['config'], gan_discriminator_width=64)
  preset = presets.PRESETS[record['preset']]
  with pytest.raises(UsageError) as e:
    configs.from_json(preset.config, saved)
  assert 'gan_discriminator_width' in str(e.value)
  assert 'predates the config-tree format' in str(e.value)
  assert '\n' not in str(e.value)


def test_a_changed_flat_value_refuses_to_resume():
  record = _flat_record()
  config = presets.PRESETS[record['preset']](physics='c', max_kl=0.02)
  exp = types.SimpleNamespace(config=config)
  options = runner.RunOptions(iterations=300, seeds=3, base_seed=0)
  with pytest.raises(UsageError, match=r'optimizer\.trpo\.max_kl 0\.01 -> '
                                       r'0\.02'):
    runner.check_resume(record, exp, record['preset'], options)


def test_horizon_zero_is_resolved_once_to_the_task_default():
  env = types.SimpleNamespace(config=types.SimpleNamespace(
      episode_length=500))
  training = goal_training.GoalTrainingConfig(horizon=0)
  assert trainer.resolve_horizon(training, env).horizon == 500
  kept = dataclasses.replace(training, horizon=30)
  assert trainer.resolve_horizon(kept, env) is kept


def test_compare_reads_flat_and_tree_run_folders_alike():
  from train import compare  # pylint: disable=import-outside-toplevel
  record = _flat_record()
  name = record['preset']
  flat = compare.comparable_config(name, record['config'])
  tree = compare.comparable_config(
      name, configs.to_json(presets.PRESETS[name](physics='c')))
  assert flat == {k: v for k, v in tree.items() if k in flat}
  assert (flat['goal_noise'], flat['num_envs'], flat['method']) == (
      0.5, 200, 'goal_gan')


def test_a_flat_checkpoint_stamp_is_read_onto_the_tree():
  """A checkpoint of a flat run records the flat config: the resume's stamp
  check reads it onto the tree, and still refuses a changed value."""
  record = _flat_record()
  config = presets.PRESETS[record['preset']](physics='c')
  stamp = {'preset_config': configs.to_json(config), 'seed': 0, 'seeds': 3,
           'env_steps_per_iteration': record['env_steps_per_iteration']}
  flat = dict(stamp, preset_config=record['config'])
  runner._check_stamp(types.SimpleNamespace(stamp=lambda step: flat), 70,  # pylint: disable=protected-access
                      stamp, type(config))
  edited = dict(flat, preset_config=dict(record['config'], max_kl=0.02))
  with pytest.raises(UsageError, match=r'optimizer\.trpo\.max_kl'):
    runner._check_stamp(types.SimpleNamespace(stamp=lambda step: edited),  # pylint: disable=protected-access
                        70, stamp, type(config))
