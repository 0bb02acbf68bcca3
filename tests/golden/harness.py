"""What the golden records hold, computed the way a user's run computes it.

`resolved_config(name)` is the preset's config as a run folder's
config.json writes it (train/runner.py `configs.to_json(exp.config)`), with
physics 'auto' resolved as on a CPU host. `first_iteration(name)` launches
the preset through the command line (`python -m train NAME --iterations 1`)
at the small scale of `small_overrides`, then reads back config.json and
metrics.jsonl.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import pathlib
import platform
import struct
import tempfile
from typing import Any

HERE = pathlib.Path(__file__).resolve().parent
CONFIGS = HERE / 'configs.json'
# configs.json as the flat presets wrote it, before the config trees: each of
# its keys must read the same through the trees' short forms.
FLAT_CONFIGS = HERE / 'flat_configs.json'
FIRST_ITERATION = HERE / 'first_iteration.json'

# metrics.jsonl fields that time the run: never the same twice.
TIMING_FIELDS = ('wall_s', 'iter_s', 'env_steps_per_s')
# The placeholder for the skill run folder a manager preset loads (a
# temporary path).
SKILL_RUN = '<skill_run>'


def registry():
  with contextlib.redirect_stdout(io.StringIO()):
    from train import presets  # pylint: disable=import-outside-toplevel
  return presets


def preset_names() -> list[str]:
  return sorted(registry().PRESETS)


def resolved_config(name: str) -> dict[str, Any]:
  """config.json's `config` for a new run of preset `name` on a CPU host
  (no compile: only the physics backend is resolved, as the launcher
  does before building)."""
  from envs import c_physics  # pylint: disable=import-outside-toplevel
  from train import configs  # pylint: disable=import-outside-toplevel
  import envs  # pylint: disable=import-outside-toplevel
  config = registry().PRESETS[name]()
  physics = getattr(config, 'physics', None)
  if physics == 'auto':
    task = getattr(config, 'task', None)
    faster = (task in envs.ALL_ENVS
              and envs.registry.env_class(task).mjx_faster_on_cpu)
    # c_physics.resolve on a CPU host (jax.default_backend() == 'cpu').
    config = configs.replace_keys(config,
                                  {'physics': 'mjx' if faster else 'c'})
  else:
    c_physics.check(physics or 'mjx')
  return configs.to_json(config)


# Small scales, per family: (preset class's base name, {field: value}).
# Each override keeps the preset's code path (an episode queue stays a
# queue, a GAN still pretrains, a Brownian escape still expands) and only
# shrinks counts, so that one outer iteration compiles and runs in seconds
# to a minute on a CPU.
_GOAL = dict(num_envs=8, policy_iterations=2, horizon=20, num_goals=16,
             num_new_goals=8, gan_iterations=4, gan_pretrain_iterations=4,
             label_episodes=1, alice_horizon=10, eval_every=1,
             ppo_minibatches=2)
_START = dict(num_envs=12, policy_iterations=2, horizon=30, num_new_starts=16,
              num_old_starts=8, brownian_horizon=10, brownian_rollouts=8,
              brownian_rounds=2, brownian_escape_factor=2,
              replay_capacity=64, num_eval_starts=20, oracle_candidates=32,
              label_episodes=1, alice_horizon=10, eval_every=1)
_HER = dict(num_envs=2, horizon=20, cycles=2, updates_per_cycle=3,
            batch_size=16, replay_episodes=8, num_eval_goals=8,
            expert_batch=8, discriminator_updates=2)
_SKILL = dict(num_envs=4, horizon=10)
_HIER = dict(num_envs=2, horizon=2)
_HIPPO = dict(num_envs=2, horizon=30)
_GUAPO = dict(num_envs=2, horizon=30, updates_per_iteration=4, batch_size=16,
              replay_capacity=256, num_hypotheses=8)
# A config tree that extends another comes first (StartExperiment is a
# GoalExperiment).
_FAMILIES = (('StartExperiment', _START), ('GoalExperiment', _GOAL),
             ('HERExperiment', _HER), ('SkillExperiment', _SKILL),
             ('HierExperiment', _HIER), ('HiPPOExperiment', _HIPPO),
             ('GUAPOExperiment', _GUAPO))


def config_type(name: str) -> type:
  from train import registry as registry_lib  # pylint: disable=import-outside-toplevel
  return registry_lib.config_type(registry().PRESETS[name])


def family(name: str) -> str:
  """The base config class of preset `name` (its method family)."""
  mro = [c.__name__ for c in config_type(name).__mro__]
  for base, _ in _FAMILIES:
    if base in mro:
      return base
  raise KeyError(f'preset {name!r} is in no known family')


def small_overrides(name: str) -> dict[str, Any]:
  """The overrides that shrink preset `name` to a seconds-long iteration."""
  from train import configs  # pylint: disable=import-outside-toplevel
  config = registry().PRESETS[name]()
  small = dict(_FAMILIES)[family(name)]
  cls = type(config)
  settable = set(configs.flat_fields(cls)) | set(configs.short_forms(cls))
  out = {k: v for k, v in small.items() if k in settable}
  # Demonstrations shrink, but only where the preset has some.
  if configs.value_of(config, 'num_demos', 0):
    out['num_demos'] = 2
  return out


def recorded_view(name: str, config: dict[str, Any],
                  recorded: dict[str, Any]) -> dict[str, Any]:
  """Saved config data `config` of preset `name` in the shape of the record
  `recorded`: read through the short forms for a record the flat presets
  wrote (`flat_view`), as it is for one a config tree wrote."""
  from train import configs  # pylint: disable=import-outside-toplevel
  if configs.is_flat_record(config_type(name), recorded):
    return flat_view(name, config, recorded)
  return config


def flat_view(name: str, config: dict[str, Any],
              keys) -> dict[str, Any]:
  """{key: value} of saved config data `config` of preset `name` for flat
  preset keys `keys`: a config tree's value through its short forms (where
  a key sets several leaves that disagree, the list of their values)."""
  from train import configs  # pylint: disable=import-outside-toplevel
  cls = config_type(name)
  if not configs.is_tree(cls):
    return {k: config[k] for k in keys if k in config}
  out = {}
  for key in keys:
    values = [configs.get_path(config, p)
              for p in configs.resolve_key(cls, key, name)]
    out[key] = values[0] if all(
        json.dumps(v) == json.dumps(values[0]) for v in values) else values
  return out


def leaf_paths(name: str, keys) -> dict[str, str]:
  """{key: the dotted leaf it names in preset `name`'s saved config} for
  each of flat keys `keys` the preset has (itself for a flat config)."""
  from train import configs  # pylint: disable=import-outside-toplevel
  from train.errors import UsageError  # pylint: disable=import-outside-toplevel
  cls = config_type(name)
  out = {}
  for key in keys:
    try:
      out[key] = configs.resolve_key(cls, key, name)[0]
    except UsageError:
      continue
  return out


def set_leaf(config: dict[str, Any], path: str, value: Any) -> None:
  *groups, leaf = path.split('.')
  for group in groups:
    config = config[group]
  config[leaf] = value


def without_leaves(config: dict[str, Any], paths) -> dict[str, Any]:
  """A copy of saved config data `config` without the dotted `paths`."""
  out = json.loads(json.dumps(config))
  for path in paths:
    *groups, leaf = path.split('.')
    node = out
    for group in groups:
      node = node.get(group, {})
    node.pop(leaf, None)
  return out


def with_overrides(name: str, config: dict[str, Any],
                   overrides: dict[str, Any]) -> dict[str, Any]:
  """Saved config data `config` of preset `name` with `overrides` (flat keys
  or short forms -> JSON values) set where the launcher sets them."""
  from train import configs  # pylint: disable=import-outside-toplevel
  cls = config_type(name)
  out = json.loads(json.dumps(config))
  for key, value in overrides.items():
    for path in configs.resolve_key(cls, key, name):
      *groups, leaf = path.split('.')
      node = out
      for group in groups:
        node = node[group]
      node[leaf] = value
  return out


def _needs_skills(name: str) -> bool:
  """Whether preset `name` loads a pretraining run's skills."""
  return (family(name) == 'HierExperiment'
          or getattr(registry().PRESETS[name](), 'pretrained_skills', False))


def _skill_source(name: str) -> tuple[str, list[str]]:
  """(pretraining preset, extra flags) whose run a manager preset loads."""
  from train import configs  # pylint: disable=import-outside-toplevel
  config = registry().PRESETS[name]()
  if family(name) == 'HiPPOExperiment':
    from train.presets import hippo as hippo_presets  # pylint: disable=import-outside-toplevel
    return hippo_presets.SKILL_SOURCES[config.env.task], []
  snake = config.task.startswith('snake')
  if configs.value_of(config, 'skill_kind') == 'multi_policy':
    return 'single_policy_swimmer', ['--seeds', '2'] + (
        ['--task', 'snake'] if snake else [])
  return ('snn_snake' if snake else 'snn_swimmer'), []


def flags(overrides: dict[str, Any]) -> list[str]:
  out = []
  for key, value in overrides.items():
    text = (','.join(map(str, value)) if isinstance(value, tuple)
            else str(value))
    out += [f'--{key}', text]
  return out


def _launch(argv: list[str]) -> None:
  from train import cli  # pylint: disable=import-outside-toplevel
  err = io.StringIO()
  with contextlib.redirect_stdout(io.StringIO()), \
      contextlib.redirect_stderr(err):
    code = cli.main(argv)
  if code != 0:
    raise RuntimeError(f'python -m train {" ".join(argv)}: exit {code}: '
                       f'{err.getvalue().strip()}')


def _read_run(run_dir: pathlib.Path) -> dict[str, Any]:
  record = json.loads((run_dir / 'config.json').read_text())
  rows = [json.loads(line) for line in
          (run_dir / 'metrics.jsonl').read_text().splitlines() if line]
  metrics = {}
  for row in rows:
    if row['iteration'] == 1:
      metrics[str(row.get('seed', 0))] = {
          k: v for k, v in sorted(row.items()) if k not in TIMING_FIELDS}
  return {'config': record['config'],
          'env_steps_per_iteration': record['env_steps_per_iteration'],
          'task_metric': record['task_metric'], 'metrics': metrics}


@contextlib.contextmanager
def _fast_compile():
  """The setting tests/conftest.py runs every default test under; the
  records are made and checked under it."""
  import jax  # pylint: disable=import-outside-toplevel
  prev = jax.config.read('jax_disable_most_optimizations')
  jax.config.update('jax_disable_most_optimizations', True)
  try:
    yield
  finally:
    jax.config.update('jax_disable_most_optimizations', prev)


def first_iteration(name: str) -> dict[str, Any]:
  """config.json and iteration 1's metrics.jsonl rows (timings dropped) of
  `python -m train NAME <small overrides> --iterations 1` on this host."""
  overrides = small_overrides(name)
  with tempfile.TemporaryDirectory(prefix=f'golden_{name}_') as tmp, \
      _fast_compile():
    tmp = pathlib.Path(tmp)
    extra = []
    if _needs_skills(name):
      skill, skill_flags = _skill_source(name)
      _launch([skill, *flags(small_overrides(skill)), *skill_flags,
               '--iterations', '1', '--run-dir', str(tmp / 'skills')])
      extra = ['--skill_run', str(tmp / 'skills')]
    _launch([name, *flags(overrides), *extra, '--iterations', '1',
             '--checkpoint-every', '0', '--plot-every', '0',
             '--run-dir', str(tmp / 'run')])
    out = _read_run(tmp / 'run')
  if 'skill_run' in leaf_paths(name, ('skill_run',)):
    set_leaf(out['config'], leaf_paths(name, ('skill_run',))['skill_run'],
             SKILL_RUN)
  out['overrides'] = {k: list(v) if isinstance(v, tuple) else v
                      for k, v in overrides.items()}
  return out


def host() -> dict[str, str]:
  """What bit-identical metrics depend on besides the code: the CPU and the
  compiler."""
  import importlib.metadata  # pylint: disable=import-outside-toplevel
  model, flags = platform.processor(), set()
  try:
    for line in pathlib.Path('/proc/cpuinfo').read_text().splitlines():
      key, _, value = line.partition(':')
      if key.strip() == 'model name' and not flags:
        model = value.strip()
      if key.strip() == 'flags':
        flags = set(value.split())
        break
  except OSError:
    pass
  # XLA compiles for the host's vector units: these change the floats.
  vector = [f for f in ('avx', 'avx2', 'fma', 'avx512f') if f in flags]
  return {'machine': platform.machine(), 'cpu': model,
          'vector': ' '.join(vector),
          **{p: importlib.metadata.version(p)
             for p in ('jax', 'jaxlib', 'mujoco', 'mujoco-mjx')}}


def float_bits(value: Any) -> Any:
  """`value` with every float replaced by its IEEE-754 bit pattern (hex), so
  that -0.0, NaN payloads and the last ulp all count."""
  if isinstance(value, float):
    return struct.pack('<d', value).hex()
  if isinstance(value, dict):
    return {k: float_bits(v) for k, v in value.items()}
  if isinstance(value, list):
    return [float_bits(v) for v in value]
  return value


def read(path: pathlib.Path) -> dict[str, Any]:
  return json.loads(path.read_text()) if path.is_file() else {}


def write(path: pathlib.Path, data: dict[str, Any]) -> None:
  tmp = path.with_name(path.name + '.tmp')
  tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + '\n')
  os.replace(tmp, path)
