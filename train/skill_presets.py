"""SNN4HRL skill-pretraining presets (thesis ch. 2.4-2.5, Figs. 2.5 and A.3).

One config per row of Fig. 2.5: an SNN with bilinear or concatenated latent,
with or without the mutual-information bonus, and the independently trained
single policies of the Multi-policy baseline. Where the thesis is silent,
values are those of rllab's released swimmer and snake scripts
(docs/reference-facts.md).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import envs
from envs import c_physics
from mjx_scales import networks, skill_training, skills
from train import on_policy, registry, skill_plots
from train.experiment import Acting, Experiment, own_tasks


@dataclasses.dataclass(frozen=True)
class SNNPretrain(on_policy.OnPolicyFields):
  """Skills from an SNN in the CoM-speed pretraining task (Algorithm 1)."""

  thesis_ref: ClassVar[str] = 'ch. 2.4, Algorithm 1'
  description: ClassVar[str] = 'SNN skill pretraining'

  task: str = 'swimmer'
  seed: int = 0
  # Who steps the physics: 'mjx', 'c' (MuJoCo C, envs/c_physics.py) or
  # 'auto', which the run resolves to 'c' on a CPU host, else 'mjx'.
  physics: str = 'auto'
  iterations: int = 500
  # Batch 50,000 steps: 100 episodes of 500.
  num_envs: int = 100
  horizon: int = 0  # 0: the task's own episode length (500).
  # 0: the task's 1 ms physics step; larger values trade accuracy for
  # speed (CoM paths within 5% at 2.5 ms over 20 s, envs/swimmer.py).
  sim_dt: float = 0.0
  num_skills: int = 6
  integration: str = 'bilinear'
  mi_bonus: float = 0.05  # alpha_H.
  mesh_density: float = 5.0
  grid_half: float = 20.0
  hidden: tuple[int, ...] = (64, 64)
  # rllab fits a linear baseline; a value MLP stands in for it.
  value_hidden: tuple[int, ...] = (64, 64)
  init_std: float = 1.0
  learn_std: bool = True

  def validate(self) -> None:
    if self.task not in envs.ALL_ENVS:
      raise ValueError(f'unknown task {self.task!r}; choose from '
                       f'{", ".join(envs.ALL_ENVS)}')
    c_physics.check(self.physics)
    if envs.get_config(self.task).reward != 'com_speed':
      raise ValueError(f'task {self.task!r} is not a skill-pretraining '
                       'robot; use swimmer, snake or low_gear_ant')
    self.validate_optimizer()
    if self.integration not in networks.INTEGRATIONS:
      raise ValueError(f'unknown integration {self.integration!r}; choose '
                       f'from {", ".join(networks.INTEGRATIONS)}')
    for name in ('iterations', 'num_envs', 'num_skills'):
      if getattr(self, name) <= 0:
        raise ValueError(f'{name} must be a positive integer, got '
                         f'{getattr(self, name)}')
    if self.horizon < 0 or self.sim_dt < 0:
      raise ValueError('horizon and sim_dt must be >= 0 (0: task default)')
    if self.mi_bonus < 0:
      raise ValueError(f'mi_bonus must be >= 0, got {self.mi_bonus}')
    if not self.mesh_density > 0 or not self.grid_half > 0:
      raise ValueError('mesh_density and grid_half must be > 0')
    if self.mesh_density * self.grid_half > 2000:
      raise ValueError('the MI grid would exceed 4000 x 4000 cells')
    if not self.hidden or any(w <= 0 for w in self.hidden):
      raise ValueError(f'hidden must be positive widths, got {self.hidden}')
    if not self.init_std > 0.0:
      raise ValueError(f'init_std must be > 0, got {self.init_std}')


def presets(derive) -> dict[str, type]:
  """The presets, each `derive(base, name, spec, ref, what)`
  (`train.registry.derive_preset`)."""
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
  }
  return {name: derive(SNNPretrain, name, spec, ref, what)
          for name, (spec, ref, what) in rows.items()}


def make_env(config: SNNPretrain):
  overrides = {'sim_dt': config.sim_dt} if config.sim_dt else {}
  overrides['physics'] = config.physics
  return envs.make(config.task, **overrides)


def make_nets(config: SNNPretrain, env) -> networks.ActorCritic:
  obs_size = env.observation_size
  return networks.ActorCritic(
      networks.snn_policy(obs_size, env.action_size, config.num_skills,
                          config.integration, config.hidden,
                          config.activation, config.init_std,
                          config.learn_std),
      # The value sees the latent too: each skill has its own returns.
      networks.value_net(obs_size + config.num_skills, config.value_hidden,
                         config.activation))


def training_config(config: SNNPretrain,
                    horizon: int) -> skill_training.SkillTrainingConfig:
  return skill_training.SkillTrainingConfig(
      num_skills=config.num_skills, num_envs=config.num_envs,
      horizon=horizon, gamma=config.gamma, gae_lambda=config.gae_lambda,
      mi_bonus=config.mi_bonus, mesh_density=config.mesh_density,
      grid_half=config.grid_half,
      normalize_observations=config.normalize_obs)


def build_experiment(config: SNNPretrain, name: str = '') -> Experiment:
  config.validate()
  env = make_env(config)
  horizon = config.horizon or env.config.episode_length
  nets = make_nets(config, env)
  training = training_config(config, horizon)
  trainer = skill_training.make_skill_trainer(
      env, nets, on_policy.make_optimizer(config, nets), training)
  return Experiment(
      name=name or config.__class__.__name__, config=config, trainer=trainer,
      num_iterations=config.iterations,
      plot=skill_plots.skill_plotter(config.num_skills),
      # Episode b plays skill b mod K: every skill in turn.
      acting=Acting(env=env, policy=lambda d: skills.latent_policy(
          nets, config.num_skills, d, assign='cycle'),
                    params=lambda state, num: state.params,
                    test_tasks=own_tasks(env), horizon=horizon))


FAMILY = registry.Family(base=SNNPretrain, build=build_experiment,
                         presets=presets(registry.derive_preset))
