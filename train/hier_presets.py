"""SNN4HRL downstream presets: a manager over frozen pretrained skills (thesis ch. 2.4-2.5, A.1).

The skills come from a pretraining run folder (`--skill_run DIR`, a
`snn_*` or, for the Multi-policy baseline, a `single_policy_*` sweep of K
seeds). The manager, a categorical MLP, picks a skill every `switch_time`
low-level steps and is trained with TRPO on the sparse task (Fig. 2.7).
Values are appendix A.1's table, or docs/reference-facts.md where it is silent.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from typing import ClassVar

import jax

import envs
from envs import c_physics
from mjx_scales import agent, distributions, hierarchy, networks, task_training
from train import on_policy, registry, run_folder, run_state, skill_plots
from train import skill_presets
from train.errors import UsageError
from train.experiment import Acting, Experiment, own_tasks

SKILL_KINDS = ('snn', 'multi_policy')
_SKILL_REGISTRY = registry.Registry((skill_presets.FAMILY,))


@dataclasses.dataclass(frozen=True)
class HierarchicalTask(on_policy.OnPolicyFields):
  """A TRPO manager over frozen skills on a sparse downstream task."""

  thesis_ref: ClassVar[str] = 'ch. 2.4 (Fig. 2.3), 2.5'
  description: ClassVar[str] = 'manager over frozen SNN skills'
  # Fields without a usable default: the command line must give them.
  required_fields: ClassVar[tuple[str, ...]] = ('skill_run',)

  task: str = 'swimmer_gather'
  # The pretraining run folder whose skills are frozen; for 'multi_policy',
  # a sweep of single-skill policies, one per seed.
  skill_run: str = ''
  skill_kind: str = 'snn'
  skill_seed: int = 0  # which seed of an 'snn' sweep.
  skill_checkpoint: int = -1  # -1: the run's latest.
  skill_deterministic: bool = False
  # The task's physics step; 0: the one the skills were trained at.
  sim_dt: float = 0.0
  seed: int = 0
  # Who steps the physics: 'mjx', 'c' (MuJoCo C, envs/c_physics.py) or
  # 'auto', which the run resolves to 'c' on a CPU host, else 'mjx'.
  physics: str = 'auto'
  iterations: int = 2000  # docs/reference-facts.md (Gather).
  # A.1, Gather: batch 100k low-level steps, episodes of 5k, T = 10.
  num_envs: int = 20
  horizon: int = 0  # manager steps; 0: the task's episode over switch_time.
  switch_time: int = 10
  hidden: tuple[int, ...] = (32, 32)  # rllab's CategoricalMLPPolicy.
  value_hidden: tuple[int, ...] = (32, 32)

  def validate(self) -> None:
    if self.task not in envs.ALL_ENVS:
      raise ValueError(f'unknown task {self.task!r}; choose from '
                       f'{", ".join(envs.ALL_ENVS)}')
    c_physics.check(self.physics)
    if not self.skill_run:
      raise ValueError('a manager needs pretrained skills: pass --skill_run '
                       'DIR, a snn_* (or single_policy_* sweep) run folder')
    if not pathlib.Path(self.skill_run, 'config.json').is_file():
      raise ValueError(f'skill_run {self.skill_run!r} is not a run folder '
                       '(no config.json)')
    if self.skill_kind not in SKILL_KINDS:
      raise ValueError(f'unknown skill_kind {self.skill_kind!r}; choose '
                       f'from {", ".join(SKILL_KINDS)}')
    self.validate_optimizer()
    for name in ('iterations', 'num_envs', 'switch_time'):
      if getattr(self, name) <= 0:
        raise ValueError(f'{name} must be a positive integer, got '
                         f'{getattr(self, name)}')
    if self.horizon < 0 or self.skill_seed < 0 or self.sim_dt < 0:
      raise ValueError('horizon, skill_seed and sim_dt must be >= 0')


def presets(derive) -> dict[str, type]:
  """The presets, each `derive(base, name, spec, ref, what)`
  (`train.registry.derive_preset`)."""
  # A.1's table: Gather batch 100k, paths of 5k, T = 10; mazes batch 1M,
  # paths of 10k, T = 500. The Snake (A.1, docs/reference-facts.md): Gather of
  # size 10 with paths in proportion; Maze 0 at s = 7, T = 500.
  tasks = {
      'swimmer_gather': (dict(), 'ch. 2.5 Fig. 2.7d, A.1',
                         'Swimmer Gather (T = 10)'),
      'snake_gather': (dict(task='snake_gather_10', num_envs=12),
                       'ch. 2.5, A.1 Fig. A.4b', 'Snake Gather, size 10'),
      **{f'swimmer_maze{k}': (
          dict(task=f'swimmer_maze{k}', switch_time=500, num_envs=100),
          f'ch. 2.5 Fig. 2.7{"abcc"[k]}, A.1', f'Swimmer Maze {k} (T = 500)')
         for k in range(4)},
      'snake_maze0': (dict(task='snake_maze0', switch_time=500, num_envs=28),
                      'ch. 2.5, A.1 Fig. A.4a', 'Snake Maze 0 (T = 500)'),
  }
  kinds = {'snn': (dict(), 'manager over frozen SNN skills'),
           'multi_policy': (dict(skill_kind='multi_policy'),
                            'manager over K independently pretrained '
                            'policies')}
  out = {}
  for task, (spec, ref, what) in tasks.items():
    for kind, (kind_spec, kind_what) in kinds.items():
      name = f'hier_{kind}_{task}'
      out[name] = derive(HierarchicalTask, name, dict(spec, **kind_spec), ref,
                         f'{kind_what}, {what}')
  return out


def load_skills(config: HierarchicalTask):
  """(skill, num_skills, skill config, checkpoint, robot) from the
  pretraining run folder; checkpoint is the iteration whose skills were
  loaded, robot the env they were trained in."""
  checkpoint = None if config.skill_checkpoint < 0 else config.skill_checkpoint
  run_dir = pathlib.Path(config.skill_run)
  verb = 'load skills from'
  # Only a skill-pretraining run holds skills: the registry to read it
  # with is the skill family's.
  if (run_folder.read_config(run_dir, verb).get('preset')
      not in skill_presets.FAMILY.presets):
    raise UsageError(f'{config.skill_run} is not a skill-pretraining run')
  _, skill_config, _, step, state, options = run_state.load_run_state(
      run_dir, checkpoint, _SKILL_REGISTRY, verb)
  if not isinstance(skill_config, skill_presets.SkillExperiment):
    raise UsageError(f'{config.skill_run} is not a skill-pretraining run')
  robot = skill_presets.make_env(skill_config)
  nets = skill_presets.make_nets(skill_config, robot)
  params = state.params
  num_skills = skill_config.training.num_skills
  if config.skill_kind == 'multi_policy':
    if num_skills != 1 or options.seeds < 2:
      raise UsageError('multi_policy skills need a sweep (--seeds K) of '
                       'single-skill runs (num_skills 1)')
    return (hierarchy.multi_policy_skill(nets, params,
                                         config.skill_deterministic),
            options.seeds, skill_config, step, robot)
  if options.seeds > 1:
    if config.skill_seed >= options.seeds:
      raise UsageError(f'skill_seed {config.skill_seed} is not in the '
                       f'sweep of {options.seeds} seeds')
    params = jax.tree.map(lambda x: x[config.skill_seed], params)
  return (hierarchy.snn_skill(nets, params, num_skills,
                              config.skill_deterministic),
          num_skills, skill_config, step, robot)


def make_env(config: HierarchicalTask, skill_config=None):
  """The task at the skills' physics step, unless `sim_dt` sets one."""
  sim_dt = config.sim_dt or (skill_config.env.sim_dt if skill_config
                             else 0.0)
  return envs.make(config.task, physics=config.physics,
                   **({'sim_dt': sim_dt} if sim_dt else {}))


def build_experiment(config: HierarchicalTask, name: str = '') -> Experiment:
  config.validate()
  skill, num_skills, skill_config, step, robot = load_skills(config)
  task_env = make_env(config, skill_config)
  # config.json names the checkpoint loaded, so a resume gets the same skills
  # while the pretraining run goes on.
  config = dataclasses.replace(config, skill_checkpoint=step)
  if robot.agent_obs_size != task_env.agent_obs_size:
    raise UsageError(f'the skills of {config.skill_run} see '
                     f'{robot.agent_obs_size} robot inputs but '
                     f'{config.task} gives {task_env.agent_obs_size}')
  env = hierarchy.SkillEnv(task_env, skill, num_skills, config.switch_time)
  horizon = config.horizon or max(
      1, task_env.config.episode_length // config.switch_time)
  nets = networks.ActorCritic(
      networks.categorical_policy(env.observation_size, num_skills,
                                  config.hidden, config.activation),
      networks.value_net(env.observation_size, config.value_hidden,
                         config.activation), distributions.Categorical())
  training = task_training.TaskTrainingConfig(
      num_envs=config.num_envs, horizon=horizon, gamma=config.gamma,
      gae_lambda=config.gae_lambda,
      normalize_observations=config.normalize_obs)
  trainer = task_training.make_task_trainer(
      env, nets, on_policy.make_optimizer(config, nets), training,
      steps_per_env_step=config.switch_time)
  return Experiment(
      name=name or config.__class__.__name__, config=config, trainer=trainer,
      num_iterations=config.iterations,
      plot=lambda out, history, arrays: skill_plots.plot_curves(
          os.path.join(out, 'return.png'), history, ('return', 'episode_steps')),
      acting=Acting(
          env=task_env, policy=lambda d: hierarchy.flat_manager_policy(
              agent.make_policy(nets, d), skill, config.switch_time,
              env.agent_obs_size),
          params=lambda state, num: state.params,
          test_tasks=own_tasks(task_env),
          horizon=horizon * config.switch_time))


FAMILY = registry.Family(base=HierarchicalTask, build=build_experiment,
                         presets=presets(registry.derive_preset))
