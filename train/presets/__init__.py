"""Every preset, one registry: the method families of train/presets/.

`PRESETS` maps a name to its preset: a `registry.Preset` (a named instance
of the family's config tree, citing the thesis section it reproduces) or,
for the families still flat, a config class whose defaults are the
experiment; either called returns the config. `build_experiment(config)`
turns a config into the launcher's `Experiment`.
The families, one module each: goal reaching and Goal GAN (ch. 3.3-3.5,
train/presets/goal.py), reverse curriculum (ch. 3.6-3.7,
train/presets/start.py), hindsight replay and goalGAIL (ch. 4.4-4.5,
train/presets/her.py), SNN skill pretraining (ch. 2.4-2.5,
train/presets/skill.py) and managers over its skills
(train/presets/hier.py), HiPPO (ch. 2.6-2.7, train/presets/hippo.py) and
GUAPO (ch. 4.6-4.7, train/presets/guapo.py); train/presets/on_policy.py
holds the on-policy optimizer group they share. The launcher reaches a
family only through this module.
"""

from train import registry
from train.presets import goal, guapo, her, hier, hippo, skill, start

REGISTRY = registry.Registry((
    goal.FAMILY, start.FAMILY, her.FAMILY, skill.FAMILY, hier.FAMILY,
    hippo.FAMILY, guapo.FAMILY))
PRESETS: dict = REGISTRY.PRESETS
DEFAULT_PRESET = 'point_ppo'


def build_experiment(config, name: str = ''):
  """The launcher's Experiment for any preset's config."""
  return REGISTRY.build_experiment(config, name)
