"""Config trees: dotted and short-form overrides, one-line errors, the JSON
round trip, and flat records read onto a tree (train/configs.py,
train/registry.py)."""

import dataclasses
from typing import ClassVar

import pytest

from train import configs, registry
from train.errors import UsageError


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
