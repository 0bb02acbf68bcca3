"""Every preset, one registry: the method families of train/*_presets.py.

`PRESETS` maps a name to its preset: a `registry.Preset` (a named instance
of the family's config tree, citing the thesis section it reproduces) or,
for the families still flat, a config class whose defaults are the
experiment; either called returns the config. `build_experiment(config)`
turns a config into the launcher's `Experiment`.
The families: goal reaching and Goal GAN (ch. 3.3-3.5,
train/goal_presets.py), reverse curriculum (ch. 3.6-3.7,
train/start_presets.py), hindsight replay and goalGAIL (ch. 4.4-4.5,
train/her_presets.py), SNN skill pretraining (ch. 2.4-2.5,
train/skill_presets.py) and managers over its skills
(train/hier_presets.py), HiPPO (ch. 2.6-2.7, train/hippo_presets.py) and
GUAPO (ch. 4.6-4.7, train/guapo_presets.py).
"""

from train import goal_presets, guapo_presets, her_presets, hier_presets
from train import hippo_presets, registry, skill_presets, start_presets

REGISTRY = registry.Registry((
    goal_presets.FAMILY, start_presets.FAMILY, her_presets.FAMILY,
    skill_presets.FAMILY, hier_presets.FAMILY, hippo_presets.FAMILY,
    guapo_presets.FAMILY))
PRESETS: dict = REGISTRY.PRESETS
DEFAULT_PRESET = 'point_ppo'


def build_experiment(config, name: str = ''):
  """The launcher's Experiment for any preset's config."""
  return REGISTRY.build_experiment(config, name)
