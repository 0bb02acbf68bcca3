"""One default per hyperparameter: the library's configs and the presets'.

A preset family's base config declares the values its presets start from;
where it hands a field to a library config unchanged, the library's default
must be the same value, so that code written against the library (the
README's example) trains what the presets train. The values a family
changes for its own tasks (HiPPO's A.2 PPO, the goal presets' tuned PPO
learning rate) are the presets', not defaults, and are not checked here.
A config tree (the goal and start presets) holds the library configs
themselves, so it copies no field and has none to check here.
"""

import ast
import dataclasses
import pathlib
import re

from mjx_scales import ppo, trpo
from mjx_scales.curricula import alice
from train import on_policy, presets

REPO = pathlib.Path(__file__).resolve().parent.parent

# (library config, its field, preset base, the preset field copied into it).
_SHARED = [
    (ppo.PPOConfig, 'learning_rate', on_policy.OnPolicyFields,
     'learning_rate'),
    (ppo.PPOConfig, 'value_learning_rate', on_policy.OnPolicyFields,
     'value_learning_rate'),
    (ppo.PPOConfig, 'clip_eps', on_policy.OnPolicyFields, 'clip_eps'),
    (ppo.PPOConfig, 'entropy_coef', on_policy.OnPolicyFields, 'entropy_coef'),
    (ppo.PPOConfig, 'epochs', on_policy.OnPolicyFields, 'ppo_epochs'),
    (ppo.PPOConfig, 'num_minibatches', on_policy.OnPolicyFields,
     'ppo_minibatches'),
    (ppo.PPOConfig, 'mean_bound_coef', on_policy.OnPolicyFields,
     'mean_bound_coef'),
    (trpo.TRPOConfig, 'max_kl', on_policy.OnPolicyFields, 'max_kl'),
    (trpo.TRPOConfig, 'cg_iterations', on_policy.OnPolicyFields,
     'cg_iterations'),
    (trpo.TRPOConfig, 'value_epochs', on_policy.OnPolicyFields,
     'value_epochs'),
    (trpo.TRPOConfig, 'value_learning_rate', on_policy.OnPolicyFields,
     'value_learning_rate'),
]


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
