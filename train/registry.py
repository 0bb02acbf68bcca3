"""The preset registry: named configs, and which family builds each one.

Below every method family: a family (train/presets/*.py) declares its
presets and its builder as a `Family`; train/presets/__init__.py gathers
the families into the launcher's `Registry`. Nothing here imports a family.
"""

from __future__ import annotations

import dataclasses
import difflib
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping

from train import configs
from train.errors import UsageError

if TYPE_CHECKING:
  from train.experiment import Experiment


@dataclasses.dataclass(frozen=True)
class Family:
  """One method family: every preset's config is an instance of `base`, and
  `build(config, name)` turns it into an Experiment."""

  base: type
  build: Callable[[Any, str], Experiment]
  presets: Mapping[str, Any]  # name -> Preset, or a config class


@dataclasses.dataclass(frozen=True)
class Preset:
  """A named experiment: its config (an instance of a config tree), the
  thesis section it reproduces, and a line saying what it runs.

  Calling it returns the config with settings replaced, keyed as on the
  command line by dotted path or short form (`preset(num_envs=8)`).
  """

  config: Any
  thesis_ref: str = ''
  description: str = ''
  # Fields without a usable default (a run folder to load): the command
  # line must give them, and the preset's config alone does not validate.
  required_fields: tuple[str, ...] = ()

  def __call__(self, **values: Any) -> Any:
    return configs.replace_keys(self.config, values)


def preset_config(entry: Any) -> Any:
  """The default config of a registry entry (a Preset or a config class)."""
  return entry.config if isinstance(entry, Preset) else entry()


def config_type(entry: Any) -> type:
  """The config class of a registry entry."""
  return type(entry.config) if isinstance(entry, Preset) else entry


def required_fields(entry: Any) -> tuple[str, ...]:
  """The fields a registry entry's command line must give: the preset's
  own, else its config class's (every manager needs its skill run)."""
  own = entry.required_fields if isinstance(entry, Preset) else ()
  return own or tuple(getattr(config_type(entry), 'required_fields', ()))


class Registry:
  """The launcher's registry (what `train.cli.main` takes): `PRESETS`, name
  -> config class, and `build_experiment`."""

  def __init__(self, families: Iterable[Family]):
    self.families = tuple(families)
    self.PRESETS: dict[str, Any] = {}  # pylint: disable=invalid-name
    for family in self.families:
      for name, cls in family.presets.items():
        if name in self.PRESETS:
          raise ValueError(f'preset {name!r} is defined twice')
        self.PRESETS[name] = cls

  def build_experiment(self, config: Any, name: str = '') -> Experiment:
    """The Experiment of a preset's config, built by the family whose base
    it is an instance of, with physics 'auto' resolved for this host."""
    config = resolve_physics(config)
    # The family of the most derived base the config is an instance of (one
    # config tree may extend another's).
    families = [f for f in self.families if isinstance(config, f.base)]
    if not families:
      raise TypeError(f'{type(config).__name__} is in no preset family')
    family = max(families, key=lambda f: len(f.base.__mro__))
    return family.build(config, name)


def preset_class(registry: Any, name: str) -> Any:
  """`registry.PRESETS[name]` (a Preset, or a config class), or a one-line
  UsageError naming the closest."""
  presets = registry.PRESETS
  if name not in presets:
    close = difflib.get_close_matches(name, list(presets), n=1)
    hint = f'; did you mean {close[0]!r}?' if close else ''
    # Name them all only while the list is short enough to read in a line.
    known = (f'known: {", ".join(sorted(presets))}; ' if len(presets) <= 8
             else f'{len(presets)} presets; ')
    raise UsageError(f'unknown preset {name!r}{hint} ({known}see '
                     '`python -m train list`)')
  return presets[name]


def resolve_physics(config):
  """`config` with physics 'auto' replaced by the backend it means here, so
  that the experiment, and the run's config.json, name the one that ran."""
  physics = getattr(config, 'physics', None)
  if physics is None:
    return config
  # Deferred: the launcher's --help and its one-line errors need no JAX.
  import envs  # pylint: disable=import-outside-toplevel
  from envs import c_physics  # pylint: disable=import-outside-toplevel
  task = getattr(config, 'task', None) or getattr(config, 'env', None)
  faster = (task in envs.ALL_ENVS
            and envs.registry.env_class(task).mjx_faster_on_cpu)
  resolved = c_physics.resolve(physics, faster)
  if resolved == physics:
    return config
  return configs.replace_keys(config, {'physics': resolved})
