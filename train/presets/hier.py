"""SNN4HRL downstream presets: a manager over frozen pretrained skills (thesis ch. 2.4-2.5, A.1).

The skills come from a pretraining run folder (`--skill_run DIR`, a
`snn_*` or, for the Multi-policy baseline, a `single_policy_*` sweep of K
seeds). The manager, a categorical MLP, picks a skill every `switch_time`
low-level steps and is trained with TRPO on the sparse task (Fig. 2.7).
Values are appendix A.1's table, or docs/reference-facts.md where it is silent.

A preset is a named instance of one config tree, `HierExperiment`: groups
env, skills (the frozen skills and their switch time), networks, optimizer
(TRPO or PPO, the library's configs) and training
(task_training.TaskTrainingConfig); the old flat names (`--skill_run`,
`--switch_time`, `--max_kl`) still set the leaves they fed.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from typing import ClassVar

import jax

import envs
from mjx_scales import agent, distributions, hierarchy, networks, task_training
from mjx_scales import trainer as trainer_lib
from train import configs, registry, run_folder, run_state
from train.errors import UsageError
from train.experiment import Acting, Experiment, own_tasks
from train.plots import skill_plots
from train.presets import on_policy
from train.presets import skill as skill_presets

SKILL_KINDS = ('snn', 'multi_policy')
_SKILL_REGISTRY = registry.Registry((skill_presets.FAMILY,))


@dataclasses.dataclass(frozen=True)
class DownstreamTaskSpec:
  """The env group: the sparse downstream task."""

  task: str = 'swimmer_gather'
  # Who steps the physics: 'mjx', 'c' (MuJoCo C, envs/c_physics.py) or
  # 'auto', which the run resolves to 'c' on a CPU host, else 'mjx'.
  physics: str = 'auto'
  # The task's physics step; 0: the one the skills were trained at.
  sim_dt: float = 0.0

  def validate(self) -> None:
    configs.check_env_group(self.task, self.physics)
    if self.sim_dt < 0:
      raise ValueError('horizon, skill_seed and sim_dt must be >= 0')


@dataclasses.dataclass(frozen=True)
class FrozenSkills:
  """The skills group: which pretrained skills the manager picks among, and
  every how many low-level steps."""

  # The pretraining run folder whose skills are frozen; for 'multi_policy',
  # a sweep of single-skill policies, one per seed.
  run: str = ''
  kind: str = 'snn'
  seed: int = 0  # which seed of an 'snn' sweep.
  checkpoint: int = -1  # -1: the run's latest.
  deterministic: bool = False
  # A.1, Gather: T = 10 (the mazes' presets: 500).
  switch_time: int = 10

  def validate(self) -> None:
    if not self.run:
      raise ValueError('a manager needs pretrained skills: pass --skill_run '
                       'DIR, a snn_* (or single_policy_* sweep) run folder')
    if not pathlib.Path(self.run, 'config.json').is_file():
      raise ValueError(f'skill_run {self.run!r} is not a run folder '
                       '(no config.json)')
    if self.kind not in SKILL_KINDS:
      raise ValueError(f'unknown skill_kind {self.kind!r}; choose '
                       f'from {", ".join(SKILL_KINDS)}')
    if self.switch_time <= 0:
      raise ValueError(f'switch_time must be a positive integer, got '
                       f'{self.switch_time}')
    if self.seed < 0:
      raise ValueError('horizon, skill_seed and sim_dt must be >= 0')


@dataclasses.dataclass(frozen=True)
class ManagerNets:
  """The networks group: the manager, a categorical MLP over the skills
  (rllab's CategoricalMLPPolicy, 32x32), and its value MLP."""

  hidden: tuple[int, ...] = (32, 32)
  value_hidden: tuple[int, ...] = (32, 32)
  activation: str = 'tanh'

  def validate(self) -> None:
    if self.activation not in on_policy.ACTIVATIONS:
      raise ValueError(f'unknown activation {self.activation!r}; choose '
                       f'from {", ".join(on_policy.ACTIVATIONS)}')
    if not self.hidden or any(w <= 0 for w in self.hidden):
      raise ValueError(f'hidden must be positive widths, got {self.hidden}')

  def build(self, env, num_skills: int) -> networks.ActorCritic:
    return networks.ActorCritic(
        networks.categorical_policy(env.observation_size, num_skills,
                                    self.hidden, self.activation),
        networks.value_net(env.observation_size, self.value_hidden,
                           self.activation), distributions.Categorical())


@dataclasses.dataclass(frozen=True)
class HierExperiment(configs.EnvGroup):
  """A TRPO manager over frozen skills on a sparse downstream task: one
  config tree whose optimizer and training groups are the library's own
  configs (task_training.TaskTrainingConfig)."""

  # Fields without a usable default: the command line must give them.
  required_fields: ClassVar[tuple[str, ...]] = ('skill_run',)
  # The flat preset fields' names (train/configs.py `short_forms`): old
  # commands and old run folders read through these.
  SHORT_FORMS: ClassVar[dict[str, tuple[str, ...]]] = {
      'skill_run': ('skills.run',),
      'skill_kind': ('skills.kind',),
      'skill_seed': ('skills.seed',),
      'skill_checkpoint': ('skills.checkpoint',),
      'skill_deterministic': ('skills.deterministic',),
      'normalize_obs': ('training.normalize_observations',),
      **on_policy.OPTIMIZER_SHORT_FORMS}

  seed: int = 0
  iterations: int = 2000  # docs/reference-facts.md (Gather).
  env: DownstreamTaskSpec = dataclasses.field(
      default_factory=DownstreamTaskSpec)
  skills: FrozenSkills = dataclasses.field(default_factory=FrozenSkills)
  networks: ManagerNets = dataclasses.field(default_factory=ManagerNets)
  optimizer: on_policy.OnPolicyOptimizer = dataclasses.field(
      default_factory=on_policy.OnPolicyOptimizer)
  # A.1, Gather: batch 100k low-level steps, episodes of 5k, T = 10: 20
  # episodes. Horizon 0 (in manager steps): the task's episode over
  # skills.switch_time (mjx_scales.trainer.resolve_horizon).
  training: task_training.TaskTrainingConfig = dataclasses.field(
      default_factory=lambda: task_training.TaskTrainingConfig(
          num_envs=20, horizon=0))

  def validate(self) -> None:
    self.env.validate()
    self.skills.validate()
    self.networks.validate()
    self.optimizer.validate()
    self.training.validate()
    if self.iterations <= 0:
      raise ValueError(f'iterations must be a positive integer, got '
                       f'{self.iterations}')


BASE = HierExperiment()


def presets() -> dict[str, registry.Preset]:
  """{name: Preset}, every downstream task x both kinds of skills."""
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
      out[f'hier_{kind}_{task}'] = registry.Preset(
          configs.replace_keys(BASE, dict(spec, **kind_spec)), ref,
          f'{kind_what}, {what}')
  return out


def load_skills(config: HierExperiment):
  """(skill, num_skills, skill config, checkpoint, robot) from the
  pretraining run folder; checkpoint is the iteration whose skills were
  loaded, robot the env they were trained in."""
  source = config.skills
  checkpoint = None if source.checkpoint < 0 else source.checkpoint
  run_dir = pathlib.Path(source.run)
  verb = 'load skills from'
  # Only a skill-pretraining run holds skills: the registry to read it
  # with is the skill family's.
  if (run_folder.read_config(run_dir, verb).get('preset')
      not in skill_presets.FAMILY.presets):
    raise UsageError(f'{source.run} is not a skill-pretraining run')
  _, skill_config, _, step, state, options = run_state.load_run_state(
      run_dir, checkpoint, _SKILL_REGISTRY, verb)
  if not isinstance(skill_config, skill_presets.SkillExperiment):
    raise UsageError(f'{source.run} is not a skill-pretraining run')
  robot = skill_presets.make_env(skill_config)
  nets = skill_presets.make_nets(skill_config, robot)
  params = state.params
  num_skills = skill_config.training.num_skills
  if source.kind == 'multi_policy':
    if num_skills != 1 or options.seeds < 2:
      raise UsageError('multi_policy skills need a sweep (--seeds K) of '
                       'single-skill runs (num_skills 1)')
    return (hierarchy.multi_policy_skill(nets, params, source.deterministic),
            options.seeds, skill_config, step, robot)
  if options.seeds > 1:
    if source.seed >= options.seeds:
      raise UsageError(f'skill_seed {source.seed} is not in the '
                       f'sweep of {options.seeds} seeds')
    params = jax.tree.map(lambda x: x[source.seed], params)
  return (hierarchy.snn_skill(nets, params, num_skills, source.deterministic),
          num_skills, skill_config, step, robot)


def make_env(config: HierExperiment, skill_config=None):
  """The task at the skills' physics step, unless `env.sim_dt` sets one."""
  sim_dt = config.env.sim_dt or (skill_config.env.sim_dt if skill_config
                                 else 0.0)
  return envs.make(config.task, physics=config.physics,
                   **({'sim_dt': sim_dt} if sim_dt else {}))


def build_experiment(config: HierExperiment, name: str = '') -> Experiment:
  config.validate()
  skill, num_skills, skill_config, step, robot = load_skills(config)
  task_env = make_env(config, skill_config)
  # config.json names the checkpoint loaded, so a resume gets the same skills
  # while the pretraining run goes on.
  config = configs.replace_keys(config, {'skills.checkpoint': step})
  if robot.agent_obs_size != task_env.agent_obs_size:
    raise UsageError(f'the skills of {config.skills.run} see '
                     f'{robot.agent_obs_size} robot inputs but '
                     f'{config.task} gives {task_env.agent_obs_size}')
  switch_time = config.skills.switch_time
  env = hierarchy.SkillEnv(task_env, skill, num_skills, switch_time)
  training = trainer_lib.resolve_horizon(config.training, task_env,
                                         steps_per_step=switch_time)
  nets = config.networks.build(env, num_skills)
  trainer = task_training.make_task_trainer(
      env, nets, config.optimizer.make(nets), training,
      steps_per_env_step=switch_time)
  return Experiment(
      name=name or type(config).__name__, config=config, trainer=trainer,
      num_iterations=config.iterations,
      plot=lambda out, history, arrays: skill_plots.plot_curves(
          os.path.join(out, 'return.png'), history, ('return', 'episode_steps')),
      acting=Acting(
          env=task_env, policy=lambda d: hierarchy.flat_manager_policy(
              agent.make_policy(nets, d), skill, switch_time,
              env.agent_obs_size),
          params=lambda state, num: state.params,
          test_tasks=own_tasks(task_env),
          horizon=training.horizon * switch_time))


FAMILY = registry.Family(base=HierExperiment, build=build_experiment,
                         presets=presets())
