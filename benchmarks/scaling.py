"""Seconds per outer iteration and throughput against the device count.

For each preset and device count d: the launcher's sweep program
(`train.runner.programs` over `mjx_scales.sharding.make_mesh(d)`), its
compile time (init + first iteration), the median steady seconds per outer
iteration over --repeats, and env steps per second summed over the seeds.

  strong scaling: the same sweep (--seeds S) over d devices;
  weak scaling:   --seeds-per-device k seeds per device, k * d in all.

--split says what the devices split: `seeds` (a seed's envs whole on one
device), `envs` (one seed's env batch over d devices, `--env-devices d`:
strong keeps the preset's num_envs, weak multiplies it by d), or both.

Prints a table per mode and, with --json, writes every row. On a CPU the
devices are forced (`--force-cpu-devices N` sets XLA's
`--xla_force_host_platform_device_count` before JAX starts); they share the
machine's cores, so no speed-up is expected there.

Usage:
  python benchmarks/scaling.py goalgan_point4d brownian_key \
      --devices 1,2,4 --seeds 4 --seeds-per-device 1 --repeats 3 \
      --set num_envs=8 goalgan_point4d:gan_iterations=5 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

DEFAULT_PRESETS = ('goalgan_point4d', 'goalgan_ant_maze', 'brownian_key')


def _overrides(name: str, pairs) -> dict[str, str]:
  """FIELD=VALUE pairs for every preset, PRESET:FIELD=VALUE for one."""
  out = {}
  for pair in pairs:
    target, colon, rest = pair.partition(':')
    if colon and '=' not in target:
      if target != name:
        continue
      pair = rest
    key, sep, value = pair.partition('=')
    if not sep:
      raise SystemExit(f'--set {pair!r}: expected [PRESET:]FIELD=VALUE')
    out[key] = value
  return out


def bench(name: str, config, devices: int, seeds: int, repeats: int,
          env_devices: int = 1):
  """One row: the sweep of `seeds` seeds over `devices` devices, each
  seed's envs over `env_devices` of them."""
  import jax  # pylint: disable=g-import-not-at-top
  from mjx_scales import sharding  # pylint: disable=g-import-not-at-top
  from train import presets, runner  # pylint: disable=g-import-not-at-top
  from benchmarks import outer_iteration  # pylint: disable=g-import-not-at-top
  exp = presets.build_experiment(config, name)
  options = runner.RunOptions(iterations=1, seeds=seeds,
                              base_seed=getattr(config, 'seed', 0),
                              devices=devices, env_devices=env_devices)
  mesh, block = runner.resolve_mesh(options, exp.env_batch)
  init_fn, step_fn = runner.programs(exp, seeds, mesh, block)
  keys = runner.seed_keys(options)
  keys = sharding.place(keys, sharding.sweep_shardings(keys, mesh, seeds))
  _, _, init_s, first_s, iter_s = outer_iteration.timed_programs(
      init_fn, step_fn, keys, repeats)
  steps = exp.env_steps_per_iteration * seeds
  return {'preset': name, 'devices': devices, 'seeds': seeds,
          'env_devices': env_devices, 'num_envs': exp.env_batch,
          'seeds_per_group': seeds // mesh.shape[sharding.SEEDS],
          'seed_block': block,
          'platform': jax.devices()[0].platform,
          'device_kind': jax.devices()[0].device_kind,
          'init_compile_s': init_s, 'first_iteration_s': first_s,
          'iteration_s': iter_s, 'env_steps_per_iteration': steps,
          'env_steps_per_s': steps / iter_s}


def _table(rows, mode: str) -> str:
  cols = ('preset', 'split', 'devices', 'seeds', 'num_envs', 'init_compile_s',
          'first_iteration_s', 'iteration_s', 'env_steps_per_s', 'speedup')
  lines = [f'{mode} scaling',
           '| ' + ' | '.join(cols) + ' |', '|' + '---|' * len(cols)]
  base = {}
  group = lambda row: (row['preset'], row['split'])
  for row in rows:
    if row['devices'] == min(r['devices'] for r in rows
                             if group(r) == group(row)):
      base[group(row)] = row['env_steps_per_s']
  for row in rows:
    speedup = row['env_steps_per_s'] / base[group(row)]
    cells = [row['preset'], row['split'], row['devices'], row['seeds'],
             row['num_envs'],
             f'{row["init_compile_s"]:.1f}', f'{row["first_iteration_s"]:.1f}',
             f'{row["iteration_s"]:.3f}', f'{row["env_steps_per_s"]:.0f}',
             f'{speedup:.2f}']
    lines.append('| ' + ' | '.join(map(str, cells)) + ' |')
  return '\n'.join(lines)


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument('presets', nargs='*', default=list(DEFAULT_PRESETS))
  parser.add_argument('--devices', default='1,2,4',
                      help='comma list of device counts')
  parser.add_argument('--mode', choices=('strong', 'weak', 'both'),
                      default='both')
  parser.add_argument('--seeds', type=int, default=4,
                      help='strong scaling: seeds of the sweep')
  parser.add_argument('--seeds-per-device', type=int, default=1,
                      help='weak scaling: seeds per device')
  parser.add_argument('--split', choices=('seeds', 'envs', 'both'),
                      default='both', help='what the devices split')
  parser.add_argument('--env-seeds', type=int, default=1,
                      help='--split envs: seeds of the sweep')
  parser.add_argument('--repeats', type=int, default=3)
  parser.add_argument('--set', nargs='*', default=[],
                      help='config overrides [PRESET:]FIELD=VALUE')
  parser.add_argument('--force-cpu-devices', type=int, default=0,
                      help='run on this many forced CPU devices')
  parser.add_argument('--json', default='')
  args = parser.parse_args(argv)
  counts = [int(c) for c in args.devices.split(',')]
  if args.force_cpu_devices:
    # Before JAX starts a backend, which reads these once.
    os.environ['JAX_PLATFORMS'] = 'cpu'
    os.environ['XLA_FLAGS'] = (
        os.environ.get('XLA_FLAGS', '') + ' --xla_force_host_platform_'
        f'device_count={args.force_cpu_devices}').strip()
  from train import xla_workarounds  # pylint: disable=g-import-not-at-top
  xla_workarounds.avoid_cpu_deadlock()
  from train import configs, presets, runner  # pylint: disable=g-import-not-at-top
  from train.errors import UsageError  # pylint: disable=g-import-not-at-top
  runner.enable_compilation_cache()
  modes = ('strong', 'weak') if args.mode == 'both' else (args.mode,)
  configured = {}
  for name in args.presets:  # every bad argument before anything compiles
    if name not in presets.PRESETS:
      parser.error(f'unknown preset {name!r}')
    try:
      configured[name] = configs.apply_overrides(
          presets.PRESETS[name](), _overrides(name, args.set), name)
      configured[name].validate()
    except (UsageError, ValueError) as e:
      parser.error(f'{name}: {e}')
  import jax  # pylint: disable=g-import-not-at-top
  if max(counts) > jax.device_count():
    parser.error(f'--devices {max(counts)}: only {jax.device_count()} '
                 f'{jax.default_backend()} device(s) available')
  splits = ('seeds', 'envs') if args.split == 'both' else (args.split,)
  rows = {mode: [] for mode in modes}
  for name in args.presets:  # each preset's rows complete before the next
    for split in splits:
      for mode in modes:
        for d in counts:
          config = configured[name]
          if split == 'seeds':
            seeds = (args.seeds if mode == 'strong'
                     else args.seeds_per_device * d)
            env_devices = 1
          else:
            seeds, env_devices = args.env_seeds, d
            if mode == 'weak':
              num_envs = configs.value_of(config, 'num_envs')
              config = configs.replace_keys(config,
                                            {'num_envs': num_envs * d})
          try:
            # With --split envs all d devices form one seed group.
            row = bench(name, config, d, seeds, args.repeats, env_devices)
          except UsageError as e:
            parser.error(f'{name}: {e}')
          row.update(mode=mode, split=split)
          rows[mode].append(row)
          print(json.dumps(row), flush=True)
  for mode in modes:
    print(_table(rows[mode], mode))
  if args.json:
    with open(args.json, 'w') as f:
      json.dump([r for mode in modes for r in rows[mode]], f, indent=1)
  return 0


if __name__ == '__main__':
  sys.exit(main())
