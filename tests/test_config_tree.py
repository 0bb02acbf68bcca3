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

from mjx_scales import curriculum_training, ppo, trainer, trpo
from train import cli, configs, presets, registry, runner
from train.presets import goal as goal_presets
from train.presets import guapo as guapo_presets
from train.presets import her as her_presets
from train.presets import hier as hier_presets
from train.presets import hippo as hippo_presets
from train.presets import skill as skill_presets
from train.presets import start as start_presets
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
                   hippo_presets.HiPPOExperiment,
                   her_presets.HERExperiment,
                   hier_presets.HierExperiment,
                   guapo_presets.GUAPOExperiment}
  # Goal 74, start 19, skill 8 (SNN 6, DIAYN 2), HiPPO and its comparisons
  # 68 (Fig. 2.12's 20 and the mazes' CoM-reward baselines 5), HER 41,
  # managers over frozen skills 14, GUAPO 8: every preset.
  assert len(names) == 74 + 19 + 8 + 68 + 41 + 14 + 8
  assert names == sorted(presets.PRESETS)
  config = presets.PRESETS['goalgan_ant_maze'].config
  # The library's own configs, nested as they are.
  assert isinstance(config.optimizer.trpo, trpo.TRPOConfig)
  assert isinstance(config.optimizer.ppo, ppo.PPOConfig)
  assert isinstance(config.training,
                    curriculum_training.CurriculumTrainingConfig)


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
      (['--training.update_inputs', 'achieved'], 'update_inputs')):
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


def test_retired_fields_of_a_tree_record_are_dropped_on_resume():
  """Run folders written before the typed feedback struct saved what the
  curriculum was fed (training.update_inputs / propose_inputs): they still
  resume, and still refuse a changed setting."""
  preset = presets.PRESETS['learning_progress_point2d']
  config = preset(physics='mjx')
  saved = configs.to_json(config)
  saved['training'].update(update_inputs=['returns_before'],
                           propose_inputs=[])
  assert configs.from_json(preset.config, saved) == config
  record = {'preset': 'p', 'seeds': 1, 'seed': 0, 'config': saved}
  exp = types.SimpleNamespace(config=config)
  options = runner.RunOptions(iterations=10, seeds=1, base_seed=0)
  assert runner.check_resume(record, exp, 'p', options) == []
  saved['training']['gamma'] = 0.5
  with pytest.raises(UsageError, match=r'training\.gamma 0\.5 -> '):
    runner.check_resume(record, exp, 'p', options)


def test_horizon_zero_is_resolved_once_to_the_task_default():
  env = types.SimpleNamespace(config=types.SimpleNamespace(
      episode_length=500))
  training = curriculum_training.CurriculumTrainingConfig(horizon=0)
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


# ------------------------------------------------ the off-policy families

_FLAT_CONFIGS = json.loads((pathlib.Path(__file__).parent / 'golden' /
                            'flat_configs.json').read_text())


def _flat_run_record(name):
  """config.json of a run of preset `name` made by the flat presets (the
  last flat record of its config, tests/golden/flat_configs.json)."""
  return {'preset': name, 'config': dict(_FLAT_CONFIGS[name]), 'seed': 0,
          'seeds': 1}


# (preset, an old flat key and a value it did not have, the first leaf it
# sets).
_FLAT_RESUMES = [
    ('goalgail_four_rooms', 'learning_rate', 0.5,
     'optimizer.ddpg.actor_learning_rate'),
    ('bc_block_pusher', 'learning_rate', 0.5,
     'optimizer.ddpg.actor_learning_rate'),
    ('goalgail_noisy_expert_fetch_stack_two', 'learning_rate', 0.5,
     'optimizer.ddpg.actor_learning_rate'),
    ('hier_snn_swimmer_maze0', 'switch_time', 7, 'skills.switch_time'),
    ('hier_multi_policy_snake_gather', 'value_learning_rate', 0.5,
     'optimizer.ppo.value_learning_rate'),
    ('guapo_peg', 'region_radius', 0.5, 'training.region.radius'),
    ('mb_rand_dope_peg', 'clip_targets', False, 'optimizer.clip_targets'),
]


@pytest.mark.parametrize('name,key,value,leaf', _FLAT_RESUMES)
def test_a_flat_run_folder_of_the_last_families_resumes_on_the_tree(
    name, key, value, leaf):
  record = _flat_run_record(name)
  preset = presets.PRESETS[name]
  assert configs.is_flat_record(type(preset.config), record['config'])
  config = configs.from_json(preset.config, record['config'])
  for saved_key, saved in record['config'].items():
    for path in configs.resolve_key(type(config), saved_key):
      assert configs.to_json(configs.get_path(config, path)) == saved, (
          saved_key, path)
  assert config == preset(physics=record['config']['physics'])
  exp = types.SimpleNamespace(config=config)
  options = runner.RunOptions(iterations=1, seeds=1, base_seed=0)
  warnings = runner.check_resume(record, exp, name, options)
  assert len(warnings) == 1 and 'predates the config tree' in warnings[0]
  # A changed old value still refuses, naming the leaf.
  edited = dict(record, config=dict(record['config'], **{key: value}))
  with pytest.raises(UsageError, match=f'{leaf} {value!r} -> '):
    runner.check_resume(edited, exp, name, options)


def test_her_learning_rate_and_gamma_set_every_learner_they_fed():
  config = configs.apply_overrides(
      presets.PRESETS['her_four_rooms'].config,
      {'learning_rate': '3e-4', 'gamma': '0', 'expert_batch': '32',
       'horizon': '50', 'normalize_obs': 'false'}, 'her_four_rooms')
  opt = config.optimizer
  assert (opt.ddpg.actor_learning_rate, opt.ddpg.critic_learning_rate,
          opt.sac.learning_rate, opt.bc.learning_rate) == (3e-4,) * 4
  assert opt.ddpg.gamma == opt.sac.gamma == 0.0
  assert config.training.expert_batch == opt.bc.batch_size == 32
  assert config.training.horizon == opt.bc.horizon == 50
  assert not (config.training.normalize_observations
              or opt.bc.normalize_observations)
  # The discriminator's own rate is not the learners'.
  assert config.discriminator.learning_rate == 1e-4
  assert configs.resolve_key(type(config), 'discriminator_learning_rate') == (
      'discriminator.learning_rate',)


def test_her_resolves_its_zeros_as_the_flat_config_did():
  base = presets.PRESETS['bc_four_rooms'](cycles=3, updates_per_cycle=7)
  bc = her_presets.bc_config(base, 300)
  assert (bc.horizon, bc.updates_per_iteration) == (300, 21)
  assert her_presets.bc_config(
      configs.replace_keys(base, {'optimizer.bc.updates_per_iteration': 5}),
      300).updates_per_iteration == 5
  # gamma 0 is 1 - 1/horizon.
  assert her_presets._gamma(0.0, 300) == 1.0 - 1.0 / 300  # pylint: disable=protected-access
  assert her_presets._gamma(0.98, 300) == 0.98  # pylint: disable=protected-access


def test_sacs_unbounded_targets_are_a_setting_written_as_json_strings():
  config = presets.PRESETS['her_four_rooms'](learner='sac')
  assert config.optimizer.sac.min_return == -float('inf')
  assert configs.non_finite_fields(config) == []
  text = json.dumps(configs.to_json(config), allow_nan=False)
  data = json.loads(text)
  assert (data['optimizer']['sac']['min_return'],
          data['optimizer']['sac']['clip_return']) == ('-inf', 'inf')
  assert configs.from_json(config, data) == config
  assert configs.from_json(type(config), data) == config
  rows = {flag: default for flag, _, default in configs.describe(config)}
  assert rows['--optimizer.sac.min_return'] == '-inf'
  # A finite bound from the command line, and back to none.
  bounded = configs.apply_overrides(
      config, {'optimizer.sac.clip_return': '50'}, 'her_four_rooms')
  assert bounded.optimizer.sac.clip_return == 50.0
  assert configs.apply_overrides(
      bounded, {'optimizer.sac.clip_return': 'inf'},
      'her_four_rooms').optimizer.sac.clip_return == float('inf')
  # An infinity anywhere else, or a NaN even there, means nothing.
  for key in ('optimizer.sac.learning_rate', 'optimizer.sac.min_return'):
    bad = configs.apply_overrides(config, {key: 'nan'}, 'her_four_rooms')
    assert [k for k, _ in configs.non_finite_fields(bad)] == [key]
  bad = configs.apply_overrides(config, {'optimizer.ddpg.clip_return': 'inf'},
                                'her_four_rooms')
  assert [k for k, _ in configs.non_finite_fields(bad)] == [
      'optimizer.ddpg.clip_return']


def test_a_bad_her_key_or_value_is_one_line_before_compiling(tmp_path):
  for flags, message in (
      (['--optimizer.ddpg.gama', '0.9'], 'did you mean --optimizer.ddpg.gamma'),
      (['--learning_rate', 'fast'], '--learning_rate expects a float'),
      (['--optimizer.sac.learning_rate', 'inf'], 'must be finite'),
      (['--learner', 'sac', '--num_demos', '2'], 'DDPG learner only'),
      (['--gamma', '1'], 'gamma must be in [0, 1)')):
    code, _, err = _launch('her_four_rooms', *flags, '--run-dir',
                           str(tmp_path / 'run'))
    assert code != 0 and message in err, (flags, err)
    assert err.count('\n') == 1, err
    assert not (tmp_path / 'run').exists()


def test_her_help_shows_the_tree_and_the_old_names():
  code, out, _ = _launch('goalgail_four_rooms', '--help')
  assert code == 0
  for section in ('optimizer group:', 'training group:', 'demos group:',
                  'discriminator group:', 'short forms'):
    assert section in out, section
  line = next(l for l in out.splitlines()
              if l.strip().startswith('--learning_rate '))
  assert '--optimizer.sac.learning_rate' in line
  line = next(l for l in out.splitlines()
              if l.strip().startswith('--training.gail_weight '))
  assert line.split()[-1] == '0.1'


def test_a_managers_horizon_zero_is_the_episode_in_manager_steps():
  env = types.SimpleNamespace(config=types.SimpleNamespace(
      episode_length=5000))
  config = presets.PRESETS['hier_snn_swimmer_gather'].config
  assert config.training.horizon == 0
  switch_time = config.skills.switch_time
  resolved = trainer.resolve_horizon(config.training, env, switch_time)
  assert resolved.horizon == 5000 // 10
  # Never below one manager step, and an explicit horizon is kept.
  assert trainer.resolve_horizon(config.training, env, 10_000).horizon == 1
  kept = dataclasses.replace(config.training, horizon=3)
  assert trainer.resolve_horizon(kept, env, switch_time) is kept


def test_manager_flags_reach_the_tree_and_bad_ones_are_one_line(tmp_path):
  config = configs.apply_overrides(
      presets.PRESETS['hier_snn_swimmer_gather'].config,
      {'skill_run': '/runs/snn', 'skill_seed': '2', 'switch_time': '5',
       'algo': 'ppo', 'normalize_obs': 'true', 'sim_dt': '0.002'},
      'hier_snn_swimmer_gather')
  assert (config.skills.run, config.skills.seed, config.skills.switch_time,
          config.optimizer.algo, config.training.normalize_observations,
          config.env.sim_dt) == ('/runs/snn', 2, 5, 'ppo', True, 0.002)
  skills = tmp_path / 'skills'
  skills.mkdir()
  (skills / 'config.json').write_text('{}')
  for flags, message in (
      (['--skills.swich_time', '3'], 'did you mean --skills.switch_time'),
      (['--switch_time', '2.5'], '--switch_time expects an int'),
      (['--skill_kind', 'both'], "unknown skill_kind 'both'"),
      (['--skills.switch_time', '0'], 'switch_time must be a positive'),
      (['--optimizer.trpo.max_kl', 'inf'], 'must be finite')):
    code, _, err = _launch('hier_snn_swimmer_gather', '--skill_run',
                           str(skills), *flags, '--run-dir',
                           str(tmp_path / 'run'))
    assert code != 0 and message in err, (flags, err)
    assert err.count('\n') == 1, err
    assert not (tmp_path / 'run').exists()
  code, out, _ = _launch('hier_snn_swimmer_maze0', '--help')
  assert code == 0
  assert 'skills group:' in out and 'training group:' in out
  line = next(l for l in out.splitlines()
              if l.strip().startswith('--skills.switch_time '))
  assert line.split()[-1] == '500'
  line = next(l for l in out.splitlines()
              if l.strip().startswith('--skill_run '))
  assert line.split()[-1] == '--skills.run'


def test_guapo_sac_settings_and_bounds_resolve_as_the_flat_config_did():
  config = presets.PRESETS['guapo_peg'].config
  sac_config = config.optimizer.resolve(action_size=3)
  # Clipped at 1 / (1 - gamma); target entropy -|A|; the rest SAC's own.
  assert sac_config.clip_return == 1.0 / (1.0 - 0.99)
  assert sac_config.target_entropy == -3.0
  assert sac_config.min_return == -float('inf')
  assert (sac_config.learning_rate, sac_config.gamma,
          sac_config.target_rate) == (3e-4, 0.99, 0.005)
  unclipped = presets.PRESETS['guapo_peg'](clip_targets=False)
  assert unclipped.optimizer.resolve(3).clip_return == float('inf')
  assert configs.non_finite_fields(config) == []
  data = json.loads(json.dumps(configs.to_json(config), allow_nan=False))
  assert data['optimizer']['sac']['min_return'] == '-inf'
  assert configs.from_json(config, data) == config
  with pytest.raises(ValueError, match='clip_targets'):
    presets.PRESETS['guapo_peg'](clip_return=50.0).validate()
  with pytest.raises(ValueError, match='not both'):
    presets.PRESETS['guapo_peg'](target_entropy=-1.0,
                                 target_entropy_per_dim=-2.0).validate()
  bounded = presets.PRESETS['guapo_peg'](clip_targets=False, clip_return=50.0)
  bounded.validate()
  assert bounded.optimizer.resolve(3).clip_return == 50.0


def test_guapo_flags_reach_the_tree_and_bad_ones_are_one_line(tmp_path):
  config = configs.apply_overrides(
      presets.PRESETS['guapo_peg'].config,
      {'region_radius': '0.05', 'region_height': '0.01', 'gamma': '0.9',
       'normalize_obs': 'false', 'hidden': '64', 'horizon': '100'},
      'guapo_peg')
  assert (config.training.region.radius, config.training.region.height,
          config.optimizer.sac.gamma, config.training.normalize_observations,
          config.networks.hidden, config.training.horizon) == (
              0.05, 0.01, 0.9, False, (64,), 100)
  for flags, message in (
      (['--training.region.radus', '1'], 'did you mean --training.region.'
       'radius'),
      (['--num_hypotheses', 'many'], '--num_hypotheses expects an int'),
      (['--method', 'ppo'], "unknown GUAPO method 'ppo'"),
      (['--replay_capacity', '100'], 'replay_capacity (100) must hold'),
      (['--optimizer.sac.learning_rate', 'inf'], 'must be finite')):
    code, _, err = _launch('guapo_peg', *flags, '--run-dir',
                           str(tmp_path / 'run'))
    assert code != 0 and message in err, (flags, err)
    assert err.count('\n') == 1, err
    assert not (tmp_path / 'run').exists()
  code, out, _ = _launch('mb_rand_dope_peg', '--help')
  assert code == 0
  assert 'training group:' in out and 'optimizer group:' in out
  line = next(l for l in out.splitlines()
              if l.strip().startswith('--training.model_based_noise '))
  assert line.split()[-1] == '1.0'
  line = next(l for l in out.splitlines()
              if l.strip().startswith('--optimizer.sac.min_return '))
  assert line.split()[-1] == '-inf'


def test_guapo_horizon_zero_is_the_tasks_episode():
  config = presets.PRESETS['guapo_peg'].config
  assert config.training.horizon == 0
  env = types.SimpleNamespace(config=types.SimpleNamespace(
      episode_length=1000))
  assert trainer.resolve_horizon(config.training, env).horizon == 1000


# Tiny settings, as flat names, of a real run of each family.
_TINY_FLAT_RUNS = {
    'her_four_rooms': dict(num_envs=2, horizon=20, cycles=2,
                           updates_per_cycle=3, batch_size=16,
                           replay_episodes=8, num_eval_goals=8,
                           hidden=[16]),
    'guapo_peg': dict(num_envs=2, horizon=30, updates_per_iteration=3,
                      batch_size=16, replay_capacity=256, num_hypotheses=8,
                      hidden=[16]),
}


def _flatten_run_folder(run, name, overrides):
  """Rewrites run folder `run` of preset `name` as the flat presets wrote
  it: config.json's config and every checkpoint's stamp flat."""
  record = json.loads((run / 'config.json').read_text())
  flat = dict(_FLAT_CONFIGS[name], **overrides,
              physics=record['config']['env']['physics'],
              iterations=record['config']['iterations'])
  # The same experiment, read back onto the tree.
  preset = presets.PRESETS[name]
  assert configs.from_json(preset.config, flat) == configs.from_json(
      preset.config, record['config'])
  (run / 'config.json').write_text(json.dumps(dict(record, config=flat)))
  for meta in run.glob('checkpoints/*/_CHECKPOINT_METADATA'):
    data = json.loads(meta.read_text())
    data['custom_metadata']['stamp']['preset_config'] = flat
    meta.write_text(json.dumps(data))


@pytest.mark.slow
@pytest.mark.parametrize('name', sorted(_TINY_FLAT_RUNS))
def test_a_flat_run_folder_resumes_through_the_launcher(name, tmp_path):
  """A run folder written by the flat presets (config.json and checkpoint
  stamps flat) resumes through `--resume` on the tree and runs on."""
  overrides = _TINY_FLAT_RUNS[name]
  run = tmp_path / 'run'
  flags = []
  for key, value in overrides.items():
    flags += [f'--{key}', ','.join(map(str, value))
              if isinstance(value, list) else str(value)]
  code, _, err = _launch(name, *flags, '--iterations', '2',
                         '--checkpoint-every', '1', '--plot-every', '0',
                         '--run-dir', str(run))
  assert code == 0, err
  _flatten_run_folder(run, name, overrides)
  code, _, err = _launch('--resume', str(run), '--iterations', '3')
  assert code == 0, err
  assert 'predates the config tree' in err
  rows = [json.loads(line) for line in
          (run / 'metrics.jsonl').read_text().splitlines() if line]
  assert [r['iteration'] for r in rows] == [1, 2, 3]
  launches = json.loads((run / 'config.json').read_text())['launches']
  assert [l['start_iteration'] for l in launches] == [0, 2]
  # An edited old value is still refused.
  record = json.loads((run / 'config.json').read_text())
  record['config'] = dict(record['config'], seed=5)
  (run / 'config.json').write_text(json.dumps(record))
  code, _, err = _launch('--resume', str(run), '--iterations', '4')
  assert code != 0 and 'seed' in err


def test_first_wall_is_a_block_setting_and_bad_values_are_one_line(tmp_path):
  for name, flags, message in (
      ('hippo_snake_gather', ['--first_wall', '1'],
       'first_wall is a Block task setting'),
      ('ppo_block_hopper', ['--first_wall', '-1'], 'first_wall must be >= 0')):
    code, _, err = _launch(name, *flags, '--run-dir', str(tmp_path / 'run'))
    assert code != 0 and message in err, (flags, err)
    assert err.count('\n') == 1, err
    assert not (tmp_path / 'run').exists()
  env = presets.PRESETS['ppo_block_half_cheetah']().env
  assert dataclasses.replace(env, first_wall=1.0).make().config.first_wall \
      == 1.0
