"""Preset configs as text: command-line overrides in, JSON out and back.

A preset config is a frozen dataclass whose fields carry type annotations.
`--key value` overrides are parsed by those annotations; nested dataclass
fields are reached with dotted keys (`--ppo.learning_rate 3e-4`). JSON is the
run folder's record of the config, and `from_json` rebuilds the very same
config from it when a run is resumed.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import enum
import json
import math
import types
import typing
from typing import Any, Mapping

from train.errors import UsageError

_TRUE = ('true', '1')
_FALSE = ('false', '0')


def field_types(cls: type) -> dict[str, Any]:
  """The resolved annotation of each dataclass field of `cls`."""
  try:
    hints = typing.get_type_hints(cls)
  except Exception:  # pylint: disable=broad-except
    # An annotation naming something the module does not import: fall back
    # on the type of the field's default.
    hints = {}
  out = {}
  for f in dataclasses.fields(cls):
    tp = hints.get(f.name, f.type)
    if isinstance(tp, str) and f.default is not dataclasses.MISSING:
      tp = _type_of(f.default)
    out[f.name] = tp
  return out


def _type_of(value: Any) -> Any:
  if isinstance(value, tuple) and value:
    return tuple[type(value[0]), ...]
  return type(value)


def _is_dataclass_type(tp: Any) -> bool:
  return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _optional_arg(tp: Any) -> Any | None:
  """T for `T | None` / `Optional[T]`, else None."""
  if typing.get_origin(tp) in (typing.Union, types.UnionType):
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if len(args) == 1 and len(typing.get_args(tp)) == 2:
      return args[0]
  return None


def type_name(tp: Any) -> str:
  """A short human name for an annotation, as shown in help and errors."""
  inner = _optional_arg(tp)
  if inner is not None:
    return f'{type_name(inner)} or none'
  origin = typing.get_origin(tp)
  if origin in (tuple, list):
    args = typing.get_args(tp)
    if len(args) == 2 and args[1] is Ellipsis:
      return f'comma list of {type_name(args[0])}'
    if args:
      return f'comma list of {len(args)} ({", ".join(map(type_name, args))})'
    return 'comma list'
  if origin is typing.Literal:
    return 'one of ' + '|'.join(str(a) for a in typing.get_args(tp))
  if _is_dataclass_type(tp):
    return 'group'
  if isinstance(tp, type) and issubclass(tp, enum.Enum):
    return 'one of ' + '|'.join(m.name for m in tp)
  return getattr(tp, '__name__', str(tp))


def parse_value(text: str, tp: Any, flag: str) -> Any:
  """Parses one command-line value by its field annotation.

  Args:
    text: the value as typed.
    tp: the field's annotation (int, float, bool, str, tuple[int, ...],
      tuple[float, float], Optional[T], Literal[...], an Enum).
    flag: the flag as the user wrote it, for the error message.

  Returns:
    The value, of the annotated type.

  Raises:
    UsageError: the text does not parse as that type, or the type cannot be
      set from the command line.
  """
  def bad(expected: str) -> UsageError:
    return UsageError(f'{flag} expects {expected}, got {text!r}')

  inner = _optional_arg(tp)
  if inner is not None:
    if text.strip().lower() in ('none', 'null'):
      return None
    return parse_value(text, inner, flag)
  if tp is bool:
    lowered = text.strip().lower()
    if lowered in _TRUE:
      return True
    if lowered in _FALSE:
      return False
    raise bad("a bool ('true'/'false'/'1'/'0')")
  if tp is int:
    try:
      return int(text.strip())
    except ValueError:
      pass
    # Let 1e6 mean a million, but never silently round 1.5.
    try:
      number = float(text)
    except ValueError:
      raise bad('an int') from None
    if number.is_integer():
      return int(number)
    raise bad('an int')
  if tp is float:
    try:
      return float(text.strip())
    except ValueError:
      raise bad('a float') from None
  if tp is str:
    return text
  origin = typing.get_origin(tp)
  if origin in (tuple, list):
    args = typing.get_args(tp)
    body = text.strip()
    if body[:1] in '([' and body[-1:] in ')]':
      body = body[1:-1]
    parts = [p.strip() for p in body.split(',')] if body.strip() else []
    if parts and parts[-1] == '':  # a trailing comma, as in '64,'
      parts.pop()
    if len(args) == 2 and args[1] is Ellipsis:
      item_types = [args[0]] * len(parts)
    elif args:
      if len(parts) != len(args):
        raise bad(f'{len(args)} comma-separated values')
      item_types = list(args)
    else:
      item_types = [str] * len(parts)
    items = [parse_value(p, t, flag) for p, t in zip(parts, item_types)]
    return tuple(items) if origin is tuple else items
  if origin is typing.Literal:
    for choice in typing.get_args(tp):
      if str(choice) == text:
        return choice
    raise bad('one of ' + ', '.join(repr(str(c)) for c in typing.get_args(tp)))
  if isinstance(tp, type) and issubclass(tp, enum.Enum):
    for member in tp:
      if text in (member.name, str(member.value)):
        return member
    raise bad('one of ' + ', '.join(m.name for m in tp))
  if _is_dataclass_type(tp):
    raise UsageError(f'{flag} is a group of settings; set its fields as '
                     f'{flag}.FIELD')
  raise UsageError(f'{flag} has type {type_name(tp)}, which cannot be set '
                   'from the command line')


def flat_fields(cls: type, prefix: str = '') -> dict[str, Any]:
  """Every settable key of `cls` (dotted for nested dataclasses) -> type."""
  out = {}
  for name, tp in field_types(cls).items():
    if _is_dataclass_type(tp):
      out.update(flat_fields(tp, f'{prefix}{name}.'))
    else:
      out[prefix + name] = tp
  return out


def short_forms(cls: type) -> dict[str, tuple[str, ...]]:
  """Short flag name -> the dotted leaf paths it sets, for a config tree.

  A short form is the last component of exactly one leaf path
  (`num_envs` for `training.num_envs`). A tree class may also declare
  `SHORT_FORMS: ClassVar[dict[str, tuple[str, ...]]]`, the names of the flat
  configs it replaces: each sets every leaf that the old field fed
  (`value_learning_rate` sets TRPO's and PPO's), so old commands and old
  run folders mean what they meant. Declared names win over derived ones.
  """
  by_last: dict[str, list[str]] = {}
  for path in flat_fields(cls):
    by_last.setdefault(path.rsplit('.', 1)[-1], []).append(path)
  out = {name: tuple(paths) for name, paths in by_last.items()
         if len(paths) == 1 and paths[0] != name}
  out.update(getattr(cls, 'SHORT_FORMS', {}))
  return out


def resolve_key(cls: type, raw_key: str, preset: str = '') -> tuple[str, ...]:
  """The dotted leaf paths that key `raw_key` ('-' may stand for '_') sets.

  Raises:
    UsageError: one line: an unknown key (with the closest), a group, or a
      short form shared by several leaves (listing them).
  """
  key = raw_key.replace('-', '_')
  known = flat_fields(cls)
  if key in known:
    return (key,)
  forms = short_forms(cls)
  if key in forms:
    return forms[key]
  if any(k.startswith(key + '.') for k in known):
    raise UsageError(f'--{raw_key} is a group of settings; set its fields '
                     f'as --{raw_key}.FIELD')
  shared = [k for k in known if k.rsplit('.', 1)[-1] == key]
  if shared:
    raise UsageError(f'--{raw_key} is ambiguous for preset {preset!r}; set '
                     'one of ' + ', '.join(f'--{k}' for k in shared))
  close = difflib.get_close_matches(key, list(known) + list(forms), n=1)
  hint = f'; did you mean --{close[0]}?' if close else ''
  raise UsageError(f'unknown option --{raw_key} for preset {preset!r}'
                   f'{hint} (see `python -m train {preset} --help`)')


def apply_overrides(config: Any, overrides: Mapping[str, str],
                    preset: str) -> Any:
  """Returns `config` with `overrides` (key -> text) parsed and applied.

  Keys are dotted leaf paths or their short forms (`short_forms`), and may
  use '-' for '_'. Nothing is validated beyond types; call the config's own
  `validate()` afterwards.

  Raises:
    UsageError: an unknown or ambiguous key, or a value of the wrong type.
  """
  known = flat_fields(type(config))
  parsed: dict[str, Any] = {}
  for raw_key, text in overrides.items():
    paths = resolve_key(type(config), raw_key, preset)
    value = parse_value(text, known[paths[0]], f'--{raw_key}')
    parsed.update({path: value for path in paths})
  return replace_dotted(config, parsed)


def replace_keys(config: Any, values: Mapping[str, Any],
                 preset: str = '') -> Any:
  """`config` with typed `values` set, keyed like `apply_overrides` (dotted
  paths or short forms)."""
  parsed: dict[str, Any] = {}
  for key, value in values.items():
    parsed.update({path: value for path in resolve_key(type(config), key,
                                                       preset)})
  return replace_dotted(config, parsed)


def get_path(config: Any, path: str) -> Any:
  """The value at dotted `path` of a config (or of its `to_json` data)."""
  value = config
  for part in path.split('.'):
    value = value[part] if isinstance(value, Mapping) else getattr(value,
                                                                    part)
  return value


def value_of(config: Any, key: str, default: Any = None) -> Any:
  """The value `key` (a dotted path or short form) names in `config`, or
  `default` where it names none: a reader that serves flat configs and
  config trees alike."""
  try:
    paths = resolve_key(type(config), key)
  except UsageError:
    return default
  return get_path(config, paths[0])


class EnvGroup:
  """A config tree's base for the two settings the launcher reads of every
  preset (`config.task`, `config.physics`), which a tree keeps in its `env`
  group: read-only views, so each stays declared once."""

  @property
  def task(self) -> str:
    return self.env.task

  @property
  def physics(self) -> str:
    return self.env.physics


def check_env_group(task: str, physics: str) -> None:
  """Raises ValueError, one line, for an unregistered task or an unknown
  physics backend: the check every tree's env group makes."""
  # Imported here: this module is read before JAX and MuJoCo are loaded.
  import envs  # pylint: disable=import-outside-toplevel
  from envs import c_physics  # pylint: disable=import-outside-toplevel
  if task not in envs.ALL_ENVS:
    raise ValueError(f'unknown task {task!r}; choose from '
                     f'{", ".join(envs.ALL_ENVS)}')
  c_physics.check(physics)


def is_tree(cls: type) -> bool:
  """Whether config class `cls` nests groups (a config tree)."""
  return any(_is_dataclass_type(tp) for tp in field_types(cls).values())


def replace_dotted(config: Any, values: Mapping[str, Any]) -> Any:
  """`dataclasses.replace` that accepts dotted keys into nested configs."""
  direct, nested = {}, {}
  for key, value in values.items():
    head, _, rest = key.partition('.')
    if rest:
      nested.setdefault(head, {})[rest] = value
    else:
      direct[head] = value
  for head, sub in nested.items():
    direct[head] = replace_dotted(getattr(config, head), sub)
  return dataclasses.replace(config, **direct) if direct else config


# An infinite float in saved config data: JSON has no infinity, so a bound
# that is "none" (sac.SACConfig's min_return and clip_return) is written as
# one of these strings and read back as the float.
_INFINITIES = {'inf': math.inf, '-inf': -math.inf}


def unbounded_fields(cls: type) -> tuple[str, ...]:
  """The fields of config class `cls` where an infinity is a setting (no
  bound), declared as `UNBOUNDED: ClassVar[tuple[str, ...]]`."""
  return tuple(getattr(cls, 'UNBOUNDED', ()))


def to_json(value: Any) -> Any:
  """A config (or field value) as JSON-native data: dataclasses become dicts,
  tuples lists, enums their names, infinite floats 'inf' or '-inf'."""
  if dataclasses.is_dataclass(value) and not isinstance(value, type):
    return {f.name: to_json(getattr(value, f.name))
            for f in dataclasses.fields(value)}
  if isinstance(value, (tuple, list)):
    return [to_json(v) for v in value]
  if isinstance(value, enum.Enum):
    return value.name
  if isinstance(value, Mapping):
    return {str(k): to_json(v) for k, v in value.items()}
  if isinstance(value, float) and math.isinf(value):
    return 'inf' if value > 0 else '-inf'
  if value is None or isinstance(value, (bool, int, float, str)):
    return value
  # numpy scalars and the like: JSON has no better spelling.
  if hasattr(value, 'item'):
    return value.item()
  return repr(value)


def _from_json_value(data: Any, tp: Any, where: str) -> Any:
  inner = _optional_arg(tp)
  if inner is not None:
    return None if data is None else _from_json_value(data, inner, where)
  if _is_dataclass_type(tp):
    if not isinstance(data, Mapping):
      raise UsageError(f'saved config field {where} is not a group')
    return from_json(tp, data, where + '.')
  origin = typing.get_origin(tp)
  if origin in (tuple, list) and isinstance(data, list):
    args = typing.get_args(tp)
    if len(args) == 2 and args[1] is Ellipsis:
      item_types = [args[0]] * len(data)
    elif args and len(args) == len(data):
      item_types = list(args)
    else:
      item_types = [Any] * len(data)
    items = [_from_json_value(d, t, where) for d, t in zip(data, item_types)]
    return tuple(items) if origin is tuple else items
  if tp is float and isinstance(data, int) and not isinstance(data, bool):
    return float(data)
  if tp is float and isinstance(data, str) and data in _INFINITIES:
    return _INFINITIES[data]
  if isinstance(tp, type) and issubclass(tp, enum.Enum):
    if not isinstance(data, str) or data not in tp.__members__:
      raise _saved_type_error(where, tp, data)
    return tp[data]
  if not _json_fits(data, tp):
    raise _saved_type_error(where, tp, data)
  return data


def _json_fits(data: Any, tp: Any) -> bool:
  """Whether saved JSON `data` can be a value of annotation `tp` (a hand
  edit of config.json is caught here, not deep in a trace)."""
  if tp is bool:
    return isinstance(data, bool)
  if tp is int:
    return isinstance(data, int) and not isinstance(data, bool)
  if tp is float:
    return isinstance(data, float)
  if tp is str:
    return isinstance(data, str)
  if typing.get_origin(tp) in (tuple, list):
    return isinstance(data, (tuple, list))
  if typing.get_origin(tp) is typing.Literal:
    return data in typing.get_args(tp)
  return True


def _saved_type_error(where: str, tp: Any, data: Any) -> UsageError:
  return UsageError(f'the saved config field {where} must be '
                    f'{type_name(tp)}, got {json.dumps(data)}')


def non_finite_fields(config: Any) -> list[tuple[str, Any]]:
  """(dotted key, value) of each float field (or list item) that is NaN or
  infinite: no numeric setting means anything there, but for an infinity in
  a field its config declares unbounded (`unbounded_fields`)."""
  out = []
  unbounded = unbounded_fields(type(config))
  for f in dataclasses.fields(config):
    value = getattr(config, f.name)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
      out += [(f'{f.name}.{k}', v) for k, v in non_finite_fields(value)]
      continue
    items = value if isinstance(value, (tuple, list)) else (value,)
    if f.name in unbounded:
      items = [v for v in items if not (isinstance(v, float)
                                        and math.isinf(v))]
    if any(isinstance(v, float) and not math.isfinite(v) for v in items):
      out.append((f.name, value))
  return out


def from_json(cls_or_base: Any, data: Mapping[str, Any],
              prefix: str = '') -> Any:
  """Rebuilds a config from `to_json` output.

  Args:
    cls_or_base: the config class, whose defaults fill the fields the data
      lacks (a field added since), or a config instance (a preset), whose
      values fill them.
    data: the saved config. For a config tree, a config saved by the flat
      presets it replaced (no groups) is read through `short_forms`.

  Raises:
    UsageError: one line: the data holds a field the config no longer has
      (for a tree: one no short form maps), or a value of the wrong type.
  """
  base = None if isinstance(cls_or_base, type) else cls_or_base
  cls = type(base) if base is not None else cls_or_base
  if not prefix:
    data = as_tree_data(cls, data)
  types_ = field_types(cls)
  unknown = [k for k in data if k not in types_]
  if unknown:
    raise UsageError(f'the saved config has field {prefix}{unknown[0]}, which '
                     f'{cls.__name__} no longer has; the run cannot be resumed '
                     'with this version of the preset')
  kwargs = {}
  for k, v in data.items():
    tp = types_[k]
    if base is not None and _is_dataclass_type(tp) and isinstance(v, Mapping):
      kwargs[k] = from_json(getattr(base, k), v, prefix + k + '.')
    else:
      kwargs[k] = _from_json_value(v, tp, prefix + k)
  try:
    return (dataclasses.replace(base, **kwargs) if base is not None
            else cls(**kwargs))
  except (TypeError, ValueError) as e:  # the config's own __post_init__
    raise UsageError(f'the saved config is invalid: '
                     f'{" ".join(str(e).split())}') from None


def is_flat_record(cls: type, data: Mapping[str, Any]) -> bool:
  """Whether saved `data` of config tree `cls` was written by the flat
  presets that preceded it (no groups)."""
  return bool(is_tree(cls) and data and not any(
      isinstance(v, Mapping) for v in data.values()))


def as_tree_data(cls: type, data: Mapping[str, Any]) -> Mapping[str, Any]:
  """Saved config data in the shape `cls` writes it: a flat record of a
  config tree is read through its short forms, and the fields the tree
  lists in `RETIRED` (dotted paths of values an older version derived and
  saved, never settings) are dropped."""
  data = _nest_flat(cls, data) if is_flat_record(cls, data) else data
  retired = getattr(cls, 'RETIRED', ())
  if not retired:
    return data
  data = copy.deepcopy(dict(data))
  for path in retired:
    *groups, leaf = path.split('.')
    node = data
    for group in groups:
      node = node.get(group) if isinstance(node, dict) else None
    if isinstance(node, dict):
      node.pop(leaf, None)
  return data


def _nest_flat(cls: type, data: Mapping[str, Any]) -> dict[str, Any]:
  """A flat saved config (the presets before config trees) as tree data:
  each old field sets the leaves its short form names."""
  known, forms = flat_fields(cls), short_forms(cls)
  nested: dict[str, Any] = {}
  for key, value in data.items():
    paths = (key,) if key in known else forms.get(key)
    if paths is None:
      raise UsageError(f'the saved config has field {key}, which no setting '
                       f'of {cls.__name__} takes: the run predates the '
                       'config-tree format and cannot be resumed by this '
                       'version')
    for path in paths:
      *groups, leaf = path.split('.')
      node = nested
      for group in groups:
        node = node.setdefault(group, {})
      node[leaf] = value
  return nested


UNSET = '<unset>'


def diff(old: Any, new: Any) -> list[tuple[str, Any, Any]]:
  """(dotted key, old, new) for each field that differs between two configs
  (or their `to_json` data); a side lacking the field shows `UNSET`."""
  as_json = lambda c: c if isinstance(c, dict) else to_json(c)
  flat_old, flat_new = _flatten(as_json(old)), _flatten(as_json(new))
  out = []
  for key in sorted(set(flat_old) | set(flat_new)):
    a, b = flat_old.get(key, UNSET), flat_new.get(key, UNSET)
    # Compare as JSON text so that NaN equals NaN.
    if json.dumps(a) != json.dumps(b):
      out.append((key, a, b))
  return out


def _flatten(data: Any, prefix: str = '') -> dict[str, Any]:
  if isinstance(data, dict):
    out = {}
    for k, v in data.items():
      out.update(_flatten(v, f'{prefix}{k}.'))
    return out
  return {prefix[:-1]: data}


def string_fields(config: Any, names: tuple[str, ...]) -> dict[str, str]:
  """Dotted key -> value of every str field called one of `names`."""
  out = {}
  for f in dataclasses.fields(config):
    value = getattr(config, f.name)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
      out.update({f'{f.name}.{k}': v
                  for k, v in string_fields(value, names).items()})
    elif f.name in names and isinstance(value, str):
      out[f.name] = value
  return out


def describe(cls_or_config: Any) -> list[tuple[str, str, str]]:
  """(flag, type, default) for each settable field, for `PRESET --help`;
  defaults are the instance's values where one is given."""
  if isinstance(cls_or_config, type):
    cls, defaults = cls_or_config, to_json(cls_or_config())
  else:
    cls, defaults = type(cls_or_config), to_json(cls_or_config)
  rows = []
  for key, tp in flat_fields(cls).items():
    value = get_path(defaults, key)
    if isinstance(value, list):
      value = ','.join(str(v) for v in value)
    elif isinstance(value, bool):
      value = str(value).lower()
    rows.append((f'--{key}', type_name(tp), str(value)))
  return rows


_DURATION_UNITS = {'s': 1.0, 'm': 60.0, 'h': 3600.0}


def parse_duration(text: str, flag: str = '--time-budget') -> float:
  """Seconds from '90', '90s', '20m' or '2h'; refuses what is not positive."""
  text = text.strip().lower()
  scale = _DURATION_UNITS.get(text[-1:], None)
  number = text[:-1] if scale is not None else text
  try:
    value = float(number) * (scale or 1.0)
  except ValueError:
    raise UsageError(f'{flag} takes seconds or a duration such as 90s, 20m '
                     f'or 2h, got {text!r}') from None
  if not value > 0 or value == float('inf'):
    raise UsageError(f'{flag} must be a positive, finite duration, got '
                     f'{text!r}')
  return value
