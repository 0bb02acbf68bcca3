"""One default per hyperparameter: the library's configs and the presets'.

A config tree holds the library's configs themselves (TRPO's, PPO's,
DDPG's, the trainers'), so it copies no library default and none can drift;
that the trees give every setting the value the flat presets gave is
tests/test_golden.py's `test_config_tree_gives_every_flat_key_its_old_value`.
The one flat family left (GUAPO) copies SAC's defaults into its own fields:
those must stay SAC's. And the README's library example must train what the
quick-start preset trains, and self-play's fixed PPO be the one it was
measured with.
"""

import ast
import dataclasses
import pathlib
import re

from mjx_scales import ppo, sac
from mjx_scales.curricula import alice
from train import guapo_presets, presets

REPO = pathlib.Path(__file__).resolve().parent.parent

# (library config, its field, the flat preset base, its field copied in).
_SHARED = [
    (sac.SACConfig, name, guapo_presets.PegInsertionTask, name)
    for name in ('learning_rate', 'gamma', 'target_rate')]


def _default(cls, name):
  (field,) = [f for f in dataclasses.fields(cls) if f.name == name]
  return field.default


def test_library_defaults_are_the_presets():
  differ = [f'{lib.__name__}.{lib_field} = {_default(lib, lib_field)!r} but '
            f'{base.__name__}.{field} = {_default(base, field)!r}'
            for lib, lib_field, base, field in _SHARED
            if _default(lib, lib_field) != _default(base, field)]
  assert not differ, differ


def _readme_ppo_config():
  """The PPOConfig the README's library example builds."""
  readme = (REPO / 'README.md').read_text()
  (call,) = re.findall(r'ppo\.PPOConfig\([^)]*\)', readme)
  node = ast.parse(call, mode='eval').body
  return ppo.PPOConfig(**{k.arg: ast.literal_eval(k.value)
                          for k in node.keywords})


def _preset_ppo_config(name):
  """The PPOConfig preset `name` trains with: its config tree's own."""
  return presets.PRESETS[name]().optimizer.ppo


def test_the_readme_example_trains_point_ppos_ppo():
  assert _readme_ppo_config() == _preset_ppo_config('point_ppo')


def test_alice_keeps_the_ppo_the_self_play_presets_were_measured_with():
  assert alice.ALICE_PPO == ppo.PPOConfig(
      learning_rate=3e-4, value_learning_rate=1e-3, clip_eps=0.2,
      entropy_coef=0.0, epochs=10, num_minibatches=4, max_grad_norm=0.5,
      mean_bound_coef=0.0)
