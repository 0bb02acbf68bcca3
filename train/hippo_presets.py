"""HiPPO presets and the flat baselines on Gather and the Block tasks (thesis ch. 2.5-2.7, A.1-A.2).

Snake and Ant Gather from scratch (Figs. 2.9-2.11): HiPPO with a random time-commitment
p ~ U{5..15}, with a fixed p = 10 (Fig. 2.9), without the skill-conditioned
baseline (Fig. 2.10), and flat PPO. Appendix A.2 gives every value for
both PPO and HiPPO: learning rate 3e-3, clip 0.1, 10 updates per
iteration, discount 0.999, batch 100,000 steps (Gather) and 50,000 with
a horizon of 1000 (Block Hopper and Block Half-Cheetah, Fig. 2.8a-b, which
have HiPPO, its fixed-p ablation and flat PPO); docs/reference-facts.md
the networks and the period bounds. SNN4HRL's flat baseline, TRPO on Gather
with the pretraining CoM reward added (Fig. 2.7), is here too.
"""

from __future__ import annotations

import dataclasses
import os
from typing import ClassVar

import envs
from envs import c_physics
from envs import locomotion
from mjx_scales import agent, hippo, networks, ppo, task_training, trpo
from mjx_scales import trainer as trainer_lib
from train import configs, on_policy, registry, skill_plots
from train.experiment import Acting, Experiment, own_tasks

# 'flat': one Gaussian policy trained by --algo, PPO (Fig. 2.11's baseline)
# or TRPO (SNN4HRL's, Fig. 2.7, with `com_reward`).
METHODS = ('hippo', 'flat')
# The env's dynamics multipliers, passed on when not 1.
DYNAMICS = tuple(f.name for f in dataclasses.fields(locomotion.DynamicsFields))


@dataclasses.dataclass(frozen=True)
class GatherTaskSpec:
  """The env group: the task, its physics, and the robot's dynamics."""

  task: str = 'snake_gather'
  # Who steps the physics: 'mjx', 'c' (MuJoCo C, envs/c_physics.py) or
  # 'auto', which the run resolves to 'c' on a CPU host, else 'mjx'.
  physics: str = 'auto'
  sim_dt: float = 0.0  # 0: the task's physics step (1 ms).
  # Gather's weight on the pretraining CoM-speed reward (0: sparse).
  com_reward: float = 0.0
  # envs/locomotion.DynamicsFields, listed here so that --help shows them
  # with the task: multipliers on the robot's masses, joint damping,
  # inertias and frictions. Table 2.1 evaluates a run with each raised
  # (`python -m train.transfer_table`); 1 trains on the thesis's robot.
  mass_scale: float = 1.0
  damping_scale: float = 1.0
  inertia_scale: float = 1.0
  friction_scale: float = 1.0

  def validate(self) -> None:
    if self.task not in envs.ALL_ENVS:
      raise ValueError(f'unknown task {self.task!r}; choose from '
                       f'{", ".join(envs.ALL_ENVS)}')
    c_physics.check(self.physics)
    if self.sim_dt < 0:
      raise ValueError('horizon and sim_dt must be >= 0 (0: the task '
                       'default)')
    if self.com_reward < 0:
      raise ValueError(f'com_reward must be >= 0, got {self.com_reward}')
    for name in DYNAMICS:
      if not getattr(self, name) > 0:
        raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')

  def make(self):
    overrides = {'com_reward': self.com_reward} if self.com_reward else {}
    overrides['physics'] = self.physics
    overrides.update({name: getattr(self, name) for name in DYNAMICS
                      if getattr(self, name) != 1.0})
    if self.sim_dt:
      overrides['sim_dt'] = self.sim_dt
    return envs.make(self.task, **overrides)


@dataclasses.dataclass(frozen=True)
class HiPPONetworks:
  """The networks group: HiPPO's skills (an SNN) and manager, or, for the
  flat method, one Gaussian policy of `skill_hidden`."""

  skill_hidden: tuple[int, ...] = (64, 64)
  manager_hidden: tuple[int, ...] = (32, 32)
  value_hidden: tuple[int, ...] = (64, 64)
  integration: str = 'bilinear'
  activation: str = 'tanh'
  init_std: float = 1.0

  def validate(self) -> None:
    if self.integration not in networks.INTEGRATIONS:
      raise ValueError(f'unknown integration {self.integration!r}')
    if self.activation not in on_policy.ACTIVATIONS:
      raise ValueError(f'unknown activation {self.activation!r}; choose '
                       f'from {", ".join(on_policy.ACTIVATIONS)}')
    if not self.init_std > 0.0:
      raise ValueError(f'init_std must be > 0, got {self.init_std}')


# A.2, for HiPPO and flat PPO alike: one learning rate for policies and
# baselines, clip 0.1, 10 full-batch updates per iteration (hippo.HiPPOConfig's
# defaults); the flat names set both optimisers' leaves.
_SHARED_PPO = ('learning_rate', 'value_learning_rate', 'clip_eps',
               'entropy_coef')


@dataclasses.dataclass(frozen=True)
class HiPPOExperiment:
  """End-to-end hierarchical PPO (Algorithm 3), or a flat PPO or TRPO
  policy, on a task: one config tree whose optimizer, hippo and training
  groups are the library's own configs."""

  SHORT_FORMS: ClassVar[dict[str, tuple[str, ...]]] = {
      'normalize_obs': ('training.normalize_observations',),
      **on_policy.OPTIMIZER_SHORT_FORMS,
      **{name: (f'optimizer.ppo.{name}', f'hippo.{name}')
         for name in _SHARED_PPO},
      'value_learning_rate': ('optimizer.trpo.value_learning_rate',
                              'optimizer.ppo.value_learning_rate',
                              'hippo.value_learning_rate'),
      'ppo_epochs': ('optimizer.ppo.epochs', 'hippo.epochs'),
      'ppo_minibatches': ('optimizer.ppo.num_minibatches',
                          'hippo.num_minibatches'),
  }

  seed: int = 0
  # 'flat': one Gaussian policy trained by optimizer.algo.
  method: str = 'hippo'
  iterations: int = 2000  # the original's command (docs/reference-facts.md).
  env: GatherTaskSpec = dataclasses.field(default_factory=GatherTaskSpec)
  networks: HiPPONetworks = dataclasses.field(default_factory=HiPPONetworks)
  # The flat method's optimiser, at A.2's values.
  optimizer: on_policy.OnPolicyOptimizer = dataclasses.field(
      default_factory=lambda: on_policy.OnPolicyOptimizer(
          algo='ppo', trpo=trpo.TRPOConfig(value_learning_rate=3e-3),
          ppo=ppo.PPOConfig(learning_rate=3e-3, value_learning_rate=3e-3,
                            clip_eps=0.1, epochs=10, num_minibatches=1)))
  hippo: hippo.HiPPOConfig = dataclasses.field(
      default_factory=hippo.HiPPOConfig)
  # Batch 100k low-level steps (A.2): 12 episodes of Snake Gather's 8000;
  # discount 0.999 (A.2), gae_lambda rllab's default (A.2 is silent);
  # horizon 0: the task's own episode length.
  training: task_training.TaskTrainingConfig = dataclasses.field(
      default_factory=lambda: task_training.TaskTrainingConfig(
          num_envs=12, horizon=0, gamma=0.999))

  @property
  def task(self) -> str:
    return self.env.task

  @property
  def physics(self) -> str:
    return self.env.physics

  def validate(self) -> None:
    self.env.validate()
    if self.method not in METHODS:
      raise ValueError(f'unknown method {self.method!r}; choose from '
                       f'{", ".join(METHODS)}')
    self.optimizer.validate()
    self.training.validate()
    if self.method == 'hippo':
      # Algorithm 3's own PPO on raw observations (rllab's), no mean bound.
      if self.optimizer.algo != 'ppo':
        raise ValueError('HiPPO trains with PPO (Algorithm 3); --algo '
                         f'{self.optimizer.algo} is for --method flat')
      if (self.training.normalize_observations
          or self.optimizer.trpo.mean_bound_coef
          or self.optimizer.ppo.mean_bound_coef):
        raise ValueError('HiPPO feeds raw observations and bounds no means: '
                         'normalize_obs and mean_bound_coef are for '
                         '--method flat')
    if self.iterations <= 0:
      raise ValueError(f'iterations must be a positive integer, got '
                       f'{self.iterations}')
    for name in ('num_skills', 'p_min', 'epochs', 'num_minibatches'):
      if getattr(self.hippo, name) <= 0:
        raise ValueError(f'{name} must be a positive integer, got '
                         f'{getattr(self.hippo, name)}')
    if self.hippo.p_max < self.hippo.p_min:
      raise ValueError(f'need p_min <= p_max, got {self.hippo.p_min} > '
                       f'{self.hippo.p_max}')
    self.networks.validate()


BASE = HiPPOExperiment()


def presets() -> dict[str, registry.Preset]:
  """{name: Preset} for every task x method of ch. 2.7 (and Fig. 2.7d's
  flat TRPO)."""
  rows = {
      'hippo_snake_gather': ({}, 'ch. 2.7 Figs. 2.9-2.11, A.2',
                             'HiPPO, p ~ U{5..15}, Snake Gather'),
      'hippo_fixed_p_snake_gather': (dict(p_min=10, p_max=10),
                                     'ch. 2.7 Fig. 2.9',
                                     'HiPPO, fixed p = 10, Snake Gather'),
      'hippo_no_skill_baseline_snake_gather': (
          dict(skill_baseline=False), 'ch. 2.7 Fig. 2.10',
          'HiPPO without the skill-conditioned baseline, Snake Gather'),
      'ppo_snake_gather': (dict(method='flat'), 'ch. 2.7 Fig. 2.11, A.2',
                           'flat PPO, Snake Gather'),
      # Ant Gather (Fig. 2.8d): 5000 steps (A.2), 20 episodes = 100k.
      'hippo_ant_gather': (dict(task='ant_gather', num_envs=20),
                           'ch. 2.7 Figs. 2.9-2.11, A.2',
                           'HiPPO, p ~ U{5..15}, Ant Gather'),
      'hippo_fixed_p_ant_gather': (dict(task='ant_gather', num_envs=20,
                                        p_min=10, p_max=10),
                                   'ch. 2.7 Fig. 2.9',
                                   'HiPPO, fixed p = 10, Ant Gather'),
      'hippo_no_skill_baseline_ant_gather': (
          dict(task='ant_gather', num_envs=20, skill_baseline=False),
          'ch. 2.7 Fig. 2.10',
          'HiPPO without the skill-conditioned baseline, Ant Gather'),
      'ppo_ant_gather': (dict(task='ant_gather', num_envs=20, method='flat'),
                         'ch. 2.7 Fig. 2.11, A.2', 'flat PPO, Ant Gather'),
      # Swimmer Gather: 5000 steps (docs/reference-facts.md), 20 episodes =
      # 100k.
      'hippo_swimmer_gather': (dict(task='swimmer_gather', num_envs=20),
                               'ch. 2.7, A.2',
                               'HiPPO, p ~ U{5..15}, Swimmer Gather'),
      'ppo_swimmer_gather': (dict(task='swimmer_gather', num_envs=20,
                                  method='flat'), 'ch. 2.7, A.2',
                             'flat PPO, Swimmer Gather'),
      # The Block tasks (Fig. 2.8a-b): 1000 steps, batch 50k (A.2), 50
      # episodes.
      **{f'{prefix}_{task}': (dict(task=task, num_envs=50, **spec), ref,
                              f'{what}, {title}')
         for task, title in (('block_hopper', 'Block Hopper'),
                             ('block_half_cheetah', 'Block Half-Cheetah'))
         for prefix, spec, ref, what in (
             ('hippo', {}, 'ch. 2.7 Fig. 2.9, A.2', 'HiPPO, p ~ U{5..15}'),
             ('hippo_fixed_p', dict(p_min=10, p_max=10), 'ch. 2.7 Fig. 2.9',
              'HiPPO, fixed p = 10'),
             ('ppo', dict(method='flat'), 'ch. 2.7 Fig. 2.9, A.2',
              'flat PPO'))},
      # SNN4HRL's baseline (Fig. 2.7d): a flat TRPO policy on Gather with
      # the pretraining CoM reward added, at the manager's A.1 batch, with
      # rllab's baseline step size.
      'com_reward_swimmer_gather': (
          dict(task='swimmer_gather', num_envs=20, method='flat',
               algo='trpo', value_learning_rate=1e-3, com_reward=1.0,
               gamma=0.99), 'ch. 2.5 Fig. 2.7d, A.1',
          'flat TRPO with the CoM proxy reward added, Swimmer Gather'),
  }
  return {name: registry.Preset(configs.replace_keys(BASE, spec), ref, what)
          for name, (spec, ref, what) in rows.items()}


def build_experiment(config: HiPPOExperiment, name: str = '') -> Experiment:
  config.validate()
  env = config.env.make()
  training = trainer_lib.resolve_horizon(config.training, env)
  nets_config = config.networks
  if config.method == 'hippo':
    hippo_config = config.hippo
    nets = hippo.make_nets(env.observation_size, env.agent_obs_size,
                           env.action_size, hippo_config,
                           nets_config.skill_hidden,
                           nets_config.manager_hidden,
                           nets_config.value_hidden, nets_config.integration,
                           nets_config.init_std, nets_config.activation)
    trainer = hippo.make_hippo_trainer(env, nets, hippo_config, training)
    policies = {d: hippo.hippo_policy(nets, hippo_config, env.agent_obs_size,
                                      deterministic=d) for d in (False, True)}
  else:
    nets = networks.ActorCritic(
        networks.gaussian_policy(env.observation_size, env.action_size,
                                 nets_config.skill_hidden,
                                 nets_config.activation,
                                 init_std=nets_config.init_std),
        networks.value_net(env.observation_size, nets_config.value_hidden,
                           nets_config.activation))
    trainer = task_training.make_task_trainer(
        env, nets, config.optimizer.make(nets), training)
    policies = {d: agent.make_policy(nets, deterministic=d)
                for d in (False, True)}
  return Experiment(
      name=name or type(config).__name__, config=config, trainer=trainer,
      num_iterations=config.iterations,
      acting=Acting(env=env, policy=policies.__getitem__,
                    params=lambda state, num: state.params,
                    test_tasks=own_tasks(env), horizon=training.horizon),
      plot=lambda out, history, arrays: skill_plots.plot_curves(
          os.path.join(out, 'return.png'), history,
          ('return', 'episode_steps')))


FAMILY = registry.Family(base=HiPPOExperiment, build=build_experiment,
                         presets=presets())
