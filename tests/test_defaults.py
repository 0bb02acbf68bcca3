"""One default per hyperparameter: the library's configs and the presets'.

Every preset family is a config tree that holds the library's configs
themselves (TRPO's, PPO's, DDPG's, SAC's, the trainers'), so no preset
field copies a library default and none can drift from it; that the trees
give every setting the value the flat presets gave is tests/test_golden.py's
`test_config_tree_gives_every_flat_key_its_old_value`. What is left to
check here: the README's library example trains what the quick-start
preset trains, and self-play's fixed PPO is the one it was measured with.
"""

import ast
import pathlib
import re

from mjx_scales import ppo
from mjx_scales.curricula import alice
from train import presets

REPO = pathlib.Path(__file__).resolve().parent.parent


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
