"""Skill-pretraining presets: SNN4HRL's (thesis ch. 2.4-2.5, Figs. 2.5 and A.3) and DIAYN's (ch. 2.7, Fig. 2.12).

One config per row of Fig. 2.5: an SNN with bilinear or concatenated latent,
with or without the mutual-information bonus, and the independently trained
single policies of the Multi-policy baseline. Where the thesis is silent,
values are those of rllab's released swimmer and snake scripts
(docs/reference-facts.md). Fig. 2.12's skills: the same SNN on the low-gear
Ant (for Ant Gather), and DIAYN (`method='diayn'`, mjx_scales/diayn.py) on
the wall-less Block Hopper and Half-Cheetah; a HiPPO preset then starts
from such a run (train/presets/hippo.py, `skill_run`).
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from typing import ClassVar

import envs
from envs import wrappers
from mjx_scales import diayn, networks, skill_training, skills
from mjx_scales import trainer as trainer_lib
from train import configs, registry, run_folder, run_state
from train.errors import UsageError
from train.experiment import Acting, Experiment, own_tasks
from train.plots import skill_plots
from train.presets import on_policy


@dataclasses.dataclass(frozen=True)
class RobotSpec:
  """The env group: the robot of the CoM-speed pretraining task."""

  task: str = 'swimmer'
  # Who steps the physics: 'mjx', 'c' (MuJoCo C, envs/c_physics.py) or
  # 'auto', which the run resolves to 'c' on a CPU host, else 'mjx'.
  physics: str = 'auto'
  # 0: the task's 1 ms physics step; larger values trade accuracy for
  # speed (CoM paths within 5% at 2.5 ms over 20 s, envs/swimmer.py).
  sim_dt: float = 0.0

  def validate(self) -> None:
    configs.check_env_group(self.task, self.physics)
    if self.sim_dt < 0:
      raise ValueError('horizon and sim_dt must be >= 0 (0: task default)')

  def make(self):
    overrides = {'sim_dt': self.sim_dt} if self.sim_dt else {}
    overrides['physics'] = self.physics
    return envs.make(self.task, **overrides)


@dataclasses.dataclass(frozen=True)
class SNNNets:
  """The networks group: the SNN policy (latent integrated into the MLP's
  input) and a value MLP that sees the latent too."""

  integration: str = 'bilinear'
  hidden: tuple[int, ...] = (64, 64)
  # rllab fits a linear baseline; a value MLP stands in for it.
  value_hidden: tuple[int, ...] = (64, 64)
  activation: str = 'tanh'
  init_std: float = 1.0
  learn_std: bool = True

  def validate(self) -> None:
    if self.integration not in networks.INTEGRATIONS:
      raise ValueError(f'unknown integration {self.integration!r}; choose '
                       f'from {", ".join(networks.INTEGRATIONS)}')
    if self.activation not in on_policy.ACTIVATIONS:
      raise ValueError(f'unknown activation {self.activation!r}; choose '
                       f'from {", ".join(on_policy.ACTIVATIONS)}')
    if not self.hidden or any(w <= 0 for w in self.hidden):
      raise ValueError(f'hidden must be positive widths, got {self.hidden}')
    if not self.init_std > 0.0:
      raise ValueError(f'init_std must be > 0, got {self.init_std}')

  def build(self, env, num_skills: int) -> networks.ActorCritic:
    obs_size = env.observation_size
    return networks.ActorCritic(
        networks.snn_policy(obs_size, env.action_size, num_skills,
                            self.integration, self.hidden, self.activation,
                            self.init_std, self.learn_std),
        # The value sees the latent too: each skill has its own returns.
        networks.value_net(obs_size + num_skills, self.value_hidden,
                           self.activation))


# 'snn': Algorithm 1's SNN with the MI bonus on the CoM-speed task; 'diayn':
# DIAYN's discriminator reward on the robot's own observation.
METHODS = ('snn', 'diayn')


@dataclasses.dataclass(frozen=True)
class DIAYNDiscriminator:
  """DIAYN's group: the classifier q(z | s') and its training."""

  discriminator_hidden: tuple[int, ...] = (64, 64)
  discriminator_learning_rate: float = 3e-4
  discriminator_updates: int = 10

  def validate(self) -> None:
    if not self.discriminator_hidden or any(
        w <= 0 for w in self.discriminator_hidden):
      raise ValueError('discriminator_hidden must be positive widths, got '
                       f'{self.discriminator_hidden}')
    if not self.discriminator_learning_rate > 0:
      raise ValueError('discriminator_learning_rate must be > 0, got '
                       f'{self.discriminator_learning_rate}')
    if self.discriminator_updates <= 0:
      raise ValueError('discriminator_updates must be a positive integer, '
                       f'got {self.discriminator_updates}')


@dataclasses.dataclass(frozen=True)
class SkillExperiment(configs.EnvGroup):
  """Skills from an SNN in the CoM-speed pretraining task (Algorithm 1):
  one config tree whose optimizer and training groups are the library's
  own configs (skill_training.SkillTrainingConfig)."""

  SHORT_FORMS: ClassVar[dict[str, tuple[str, ...]]] = {
      'normalize_obs': ('training.normalize_observations',),
      **on_policy.OPTIMIZER_SHORT_FORMS}

  seed: int = 0
  method: str = 'snn'
  iterations: int = 500
  env: RobotSpec = dataclasses.field(default_factory=RobotSpec)
  networks: SNNNets = dataclasses.field(default_factory=SNNNets)
  optimizer: on_policy.OnPolicyOptimizer = dataclasses.field(
      default_factory=on_policy.OnPolicyOptimizer)
  # Batch 50,000 steps: 100 episodes of 500; horizon 0: the task's own
  # episode length (500).
  training: skill_training.SkillTrainingConfig = dataclasses.field(
      default_factory=lambda: skill_training.SkillTrainingConfig(horizon=0))
  # DIAYN's discriminator (method 'diayn'; the training group's mi_bonus,
  # mesh_density and grid_half are then unused).
  diayn: DIAYNDiscriminator = dataclasses.field(
      default_factory=DIAYNDiscriminator)

  def validate(self) -> None:
    if self.iterations <= 0:
      raise ValueError(f'iterations must be a positive integer, got '
                       f'{self.iterations}')
    if self.method not in METHODS:
      raise ValueError(f'unknown method {self.method!r}; choose from '
                       f'{", ".join(METHODS)}')
    self.env.validate()
    if (self.method == 'snn'
        and envs.get_config(self.env.task).reward != 'com_speed'):
      raise ValueError(f'task {self.env.task!r} is not a skill-pretraining '
                       'robot; use swimmer, snake or low_gear_ant (or '
                       "method 'diayn')")
    self.optimizer.validate()
    self.networks.validate()
    self.training.validate()
    self.diayn.validate()


BASE = SkillExperiment()


def presets() -> dict[str, registry.Preset]:
  """{name: Preset}, one per row of Fig. 2.5 (and Fig. A.3's Snake)."""
  rows = {
      # Fig. 2.5d: bilinear SNN with the MI bonus (the released scripts'
      # alpha_H 0.05, 5 cells per metre).
      'snn_swimmer': ({}, 'ch. 2.4-2.5 Fig. 2.5d',
                      'SNN, bilinear latent, MI bonus 0.05, Swimmer'),
      'snn_no_mi_swimmer': (dict(mi_bonus=0.0), 'ch. 2.5 Fig. 2.5d',
                            'SNN, bilinear latent, no MI bonus, Swimmer'),
      # Fig. 2.5c: the latent concatenated to the observation.
      'snn_concat_swimmer': (dict(integration='concat'),
                             'ch. 2.5 Fig. 2.5c',
                             'SNN, concatenated latent, MI bonus 0.05, '
                             'Swimmer'),
      # Fig. 2.5a: one policy per seed (K = 1), the Multi-policy baseline's
      # skills; a 6-seed sweep trains the six.
      'single_policy_swimmer': (dict(num_skills=1, mi_bonus=0.0),
                                'ch. 2.5 Fig. 2.5a',
                                'one Gaussian policy per seed, CoM speed, '
                                'Swimmer'),
      # Fig. A.3: the Snake with alpha_H 0.05.
      'snn_snake': (dict(task='snake'), 'ch. 2.5, A.1 Fig. A.3',
                    'SNN, bilinear latent, MI bonus 0.05, Snake'),
      # Fig. 2.12's Ant Gather skills: "6 pretrained subpolicies encoded by
      # a Stochastic Neural Network" in the CoM-speed task, on HiPPO's
      # low-gear Ant (the thesis gives no Ant pretraining settings: the
      # Swimmer's).
      'snn_low_gear_ant': (dict(task='low_gear_ant'), 'ch. 2.7 Fig. 2.12',
                           'SNN, bilinear latent, MI bonus 0.05, low-gear '
                           'Ant'),
      # Fig. 2.12's Block skills: "DIAYN to train 6 differentiated
      # subpolicies in an environment without any walls", on the robot's
      # own observation, 50 episodes of 1000 steps (A.2's Block batch).
      **{f'diayn_{task}': (dict(method='diayn', task=f'{task}_no_walls',
                                num_envs=50),
                           'ch. 2.7 Fig. 2.12, A.2',
                           f'DIAYN, 6 skills, wall-less {title}')
         for task, title in (('block_hopper', 'Block Hopper'),
                             ('block_half_cheetah', 'Block Half-Cheetah'))},
  }
  return {name: registry.Preset(configs.replace_keys(BASE, spec), ref, what)
          for name, (spec, ref, what) in rows.items()}


def make_env(config: SkillExperiment):
  """The pretraining env; DIAYN's shows the skill the robot's own
  observation only, what HiPPO's skills read downstream."""
  env = config.env.make()
  return wrappers.AgentObservation(env) if config.method == 'diayn' else env


def diayn_config(config: SkillExperiment,
                 training: skill_training.SkillTrainingConfig
                 ) -> diayn.DIAYNConfig:
  return diayn.DIAYNConfig(
      num_skills=training.num_skills, num_envs=training.num_envs,
      horizon=training.horizon, gamma=training.gamma,
      gae_lambda=training.gae_lambda,
      discriminator_hidden=config.diayn.discriminator_hidden,
      discriminator_learning_rate=config.diayn.discriminator_learning_rate,
      discriminator_updates=config.diayn.discriminator_updates)


def make_nets(config: SkillExperiment, env) -> networks.ActorCritic:
  return config.networks.build(env, config.training.num_skills)


def build_experiment(config: SkillExperiment, name: str = '') -> Experiment:
  config.validate()
  env = make_env(config)
  training = trainer_lib.resolve_horizon(config.training, env)
  num_skills = training.num_skills
  nets = config.networks.build(env, num_skills)
  if config.method == 'diayn':
    trainer = diayn.make_diayn_trainer(env, nets, config.optimizer.make(nets),
                                       diayn_config(config, training))
    return Experiment(
        name=name or type(config).__name__, config=config, trainer=trainer,
        num_iterations=config.iterations,
        plot=lambda out, history, arrays: skill_plots.plot_curves(
            os.path.join(out, 'diayn.png'), history,
            ('mutual_information_bound', 'discriminator_accuracy')),
        acting=Acting(env=env, policy=lambda d: skills.latent_policy(
            nets, num_skills, d, assign='cycle'),
                      params=lambda state, num: state.params,
                      test_tasks=own_tasks(env), horizon=training.horizon))
  trainer = skill_training.make_skill_trainer(
      env, nets, config.optimizer.make(nets), training)
  return Experiment(
      name=name or type(config).__name__, config=config, trainer=trainer,
      num_iterations=config.iterations,
      plot=skill_plots.skill_plotter(num_skills),
      # Episode b plays skill b mod K: every skill in turn.
      acting=Acting(env=env, policy=lambda d: skills.latent_policy(
          nets, num_skills, d, assign='cycle'),
                    params=lambda state, num: state.params,
                    test_tasks=own_tasks(env), horizon=training.horizon))


FAMILY = registry.Family(base=SkillExperiment, build=build_experiment,
                         presets=presets())
_REGISTRY = registry.Registry((FAMILY,))


def load_skill_run(run_dir: str, checkpoint: int = -1, seed: int = 0):
  """A pretraining run folder's skills: (params, skill config, checkpoint,
  robot), params the latent policy's `agent.AgentParams` (seed `seed` of a
  sweep), checkpoint the iteration loaded (-1: the latest), robot the env
  they were trained in (`make_env`).

  Raises:
    UsageError: not a skill-pretraining run, no such checkpoint or seed.
  """
  # Deferred: the launcher's --help needs no JAX.
  import jax  # pylint: disable=import-outside-toplevel
  path, verb = pathlib.Path(run_dir), 'load skills from'
  if run_folder.read_config(path, verb).get('preset') not in FAMILY.presets:
    raise UsageError(f'{run_dir} is not a skill-pretraining run')
  _, config, _, step, state, options = run_state.load_run_state(
      path, None if checkpoint < 0 else checkpoint, _REGISTRY, verb)
  params = state.params
  if options.seeds > 1:
    if seed >= options.seeds:
      raise UsageError(f'skill_seed {seed} is not in the sweep of '
                       f'{options.seeds} seeds of {run_dir}')
    params = jax.tree.map(lambda x: x[seed], params)
  elif seed:
    raise UsageError(f'skill_seed {seed}: {run_dir} is a single run')
  return params, config, step, make_env(config)
