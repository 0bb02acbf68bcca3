"""Thesis Fig. 2.6: how far a random manager over pretrained skills explores.

  python -m train.plots.skill_exploration --skill-run DIR --out PNG
      [--steps 1000000 --switch-time 500 --gaussian]

One long rollout from the origin in the skills' pretraining env (no task):
every `--switch-time` steps a uniformly random manager picks a skill (what a
freshly initialised manager does), and the CoM path is drawn coloured by
the skill in use (one point per commitment: the path between is drawn
straight). `--gaussian` instead draws actions from N(0, I) (Fig. 2.6a's
flat baseline; clipped to the action box), with no skills. Several
rollouts (`--rollouts`) run side by side; the first is drawn, all are
summarised (the farthest CoM distance and the area of 1 m cells visited).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from mjx_scales import hierarchy, rollout
from train import configs, presets
from train.plots import skill_plots
from train.presets import hier as hier_presets
from train.presets import skill as skill_presets


def parse_args(argv=None):
  p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
  p.add_argument('--skill-run', default='',
                 help='a snn_* run folder (not needed with --gaussian)')
  p.add_argument('--out', required=True, help='the PNG to write')
  p.add_argument('--steps', type=int, default=1_000_000)
  p.add_argument('--switch-time', type=int, default=500)
  p.add_argument('--rollouts', type=int, default=4)
  p.add_argument('--gaussian', action='store_true')
  p.add_argument('--task', default='swimmer',
                 help='the robot env (with --gaussian)')
  p.add_argument('--sim-dt', type=float, default=0.0)
  p.add_argument('--seed', type=int, default=0)
  p.add_argument('--json', default='', help='also write the summary here')
  return p.parse_args(argv)


def _visited_area(paths: np.ndarray) -> float:
  """m^2 of 1 m cells the CoM entered, [T, 2]."""
  return float(len({tuple(c) for c in np.floor(paths).astype(int)}))


def main(argv=None) -> int:
  args = parse_args(argv)
  if args.steps < args.switch_time or args.switch_time < 1:
    print('error: need 1 <= --switch-time <= --steps', file=sys.stderr)
    return 2
  if args.gaussian:
    config = configs.replace_keys(skill_presets.BASE,
                                  {'task': args.task, 'sim_dt': args.sim_dt})
    robot = skill_presets.make_env(config)
    env = robot
    num_skills, horizon = 1, args.steps

    def act(params, carry, obs, key):
      del params
      action = jax.random.normal(key, (obs.shape[0], env.action_size))
      return action, carry, {'latent': jnp.zeros(obs.shape[0], jnp.int32)}
  else:
    if not args.skill_run:
      print('error: pass --skill-run DIR (or --gaussian)', file=sys.stderr)
      return 2
    hier = presets.PRESETS['hier_snn_swimmer_gather'](
        skill_run=args.skill_run, task='swimmer')
    hier.validate()
    skill, num_skills, skill_config, _, robot = hier_presets.load_skills(hier)
    if args.sim_dt:
      robot = skill_presets.make_env(
          configs.replace_keys(skill_config, {'sim_dt': args.sim_dt}))
    env = hierarchy.SkillEnv(robot, skill, num_skills, args.switch_time)
    horizon = args.steps // args.switch_time

    def act(params, carry, obs, key):
      del params
      latent = jax.random.randint(key, (obs.shape[0],), 0, num_skills)
      return latent, carry, {'latent': latent}

  policy = rollout.Policy(lambda key, batch: (), act)
  tasks = jax.vmap(env.sample_task)(jax.random.split(
      jax.random.PRNGKey(args.seed), args.rollouts))
  start = time.time()
  traj, _, _ = jax.jit(lambda t, k: rollout.run_episodes(
      env, policy, None, t, k, horizon))(tasks,
                                         jax.random.PRNGKey(args.seed + 1))
  xy = np.stack([np.asarray(traj.metrics['com_x']),
                 np.asarray(traj.metrics['com_y'])], -1)  # [T, R, 2]
  seconds = time.time() - start
  latent = np.asarray(traj.extras['latent'])
  out = pathlib.Path(args.out)
  out.parent.mkdir(parents=True, exist_ok=True)
  what = ('N(0, I) actions' if args.gaussian else
          f'random manager, T = {args.switch_time}')
  low_steps = horizon * (1 if args.gaussian else args.switch_time)
  # The first rollout, one point per manager step (every step with
  # --gaussian, thinned to at most 5000 segments).
  stride = max(1, horizon // 5000)
  skill_plots.plot_skill_path(out, xy[::stride, 0], latent[::stride, 0],
                              num_skills, f'{what}: {low_steps:,} steps')
  farthest = np.linalg.norm(xy, axis=-1).max(0)
  summary = {'what': what, 'low_level_steps': low_steps,
             'rollouts': args.rollouts, 'seconds': round(seconds, 1),
             'farthest_m': [round(float(f), 2) for f in farthest],
             'visited_cells_m2': [_visited_area(xy[:, r])
                                  for r in range(args.rollouts)]}
  print(json.dumps(summary))
  if args.json:
    pathlib.Path(args.json).write_text(json.dumps(summary, indent=1))
  return 0


if __name__ == '__main__':
  sys.exit(main())
