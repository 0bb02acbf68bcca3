"""HiPPO presets and the flat baselines on Gather and the Block tasks (thesis ch. 2.5-2.7, A.1-A.2).

Snake and Ant Gather from scratch (Figs. 2.9-2.11): HiPPO with a random time-commitment
p ~ U{5..15}, with a fixed p = 10 (Fig. 2.9), without the skill-conditioned
baseline (Fig. 2.10), and flat PPO. Appendix A.2 gives every value for
both PPO and HiPPO: learning rate 3e-3, clip 0.1, 10 updates per
iteration, discount 0.999, batch 100,000 steps (Gather) and 50,000 with
a horizon of 1000 (Block Hopper and Block Half-Cheetah, Fig. 2.8a-b, which
have HiPPO, its fixed-p ablation and flat PPO); docs/reference-facts.md
the networks and the period bounds. SNN4HRL's flat baseline, TRPO on Gather
and the mazes with the pretraining CoM reward added (Figs. 2.7, A.4a), is
here too.

Fig. 2.12 adapts given skills: `pretrained_skills` starts the skills from
a pretraining run folder (`skill_run`, a train/presets/skill.py run: DIAYN
on the wall-less Block robots, the SNN on the Snake or the low-gear Ant),
which HiPPO then fine-tunes, or (`train_skills` off) keeps fixed while a
manager learns over them; on Gather with a penalty on the CoM's speed.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from typing import ClassVar

import jax.numpy as jp

import envs
from envs import locomotion, wrappers
from mjx_scales import agent, hippo, hiro, networks, option_critic, ppo
from mjx_scales import sweep, task_training, trpo
from mjx_scales import trainer as trainer_lib
from train import configs, registry
from train.errors import UsageError
from train.experiment import Acting, Experiment, own_tasks
from train.plots import learning_curve, skill_plots
from train.presets import on_policy
from train.presets import skill as skill_presets

# 'flat': one Gaussian policy trained by --algo, PPO (Fig. 2.11's baseline)
# or TRPO (SNN4HRL's, Fig. 2.7, with `com_reward`); 'option_critic': the
# options of mjx_scales/option_critic.py (Fig. 2.11's Option-Critic);
# 'hiro': mjx_scales/hiro.py's two off-policy levels (Figs. 2.11, A.7).
METHODS = ('hippo', 'flat', 'option_critic', 'hiro')
# HIRO's goal spaces (Fig. A.7): the ground-truth (x, y) of the centre of
# mass, added to the observation (scale +-10 m, the original Ant's), or the
# robot's own joint positions (qpos[2:], the first entries of its
# egocentric observation; scale +-1).
HIRO_GOALS = ('xy', 'proprioceptive')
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
  # Gather's or a maze's weight on the pretraining CoM-speed reward (0:
  # sparse).
  com_reward: float = 0.0
  # Gather's penalty per metre the CoM moves (envs/gather.py; 0: none).
  com_penalty: float = 0.0
  # envs/locomotion.DynamicsFields, listed here so that --help shows them
  # with the task: multipliers on the robot's masses, joint damping,
  # inertias and frictions. Table 2.1 evaluates a run with each raised
  # (`python -m train.tables.transfer_table`); 1 trains on the thesis's robot.
  mass_scale: float = 1.0
  damping_scale: float = 1.0
  inertia_scale: float = 1.0
  friction_scale: float = 1.0
  # Each action held for this many control steps (Fig. 2.9's "PPO with
  # action repeat", `envs.wrappers.ActionRepeat`); 1: none.
  action_repeat: int = 1
  # The Block tasks' first wall, metres from the start (0: the task's own,
  # 3 m for the Hopper, 4 m for the Half-Cheetah); nearer, an untrained
  # robot clears it now and then, which short runs learn from.
  first_wall: float = 0.0

  def validate(self) -> None:
    configs.check_env_group(self.task, self.physics)
    if self.sim_dt < 0:
      raise ValueError('horizon and sim_dt must be >= 0 (0: the task '
                       'default)')
    for name in ('com_reward', 'com_penalty'):
      if getattr(self, name) < 0:
        raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
    for name in DYNAMICS:
      if not getattr(self, name) > 0:
        raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
    if self.action_repeat < 1:
      raise ValueError(f'action_repeat must be a positive integer, got '
                       f'{self.action_repeat}')
    if self.first_wall < 0:
      raise ValueError(f'first_wall must be >= 0, got {self.first_wall}')
    if self.first_wall and not self.task.startswith('block_'):
      raise ValueError(f'first_wall is a Block task setting; {self.task} '
                       'has no walls to place')

  def make(self):
    overrides = {name: getattr(self, name)
                 for name in ('com_reward', 'com_penalty')
                 if getattr(self, name)}
    overrides['physics'] = self.physics
    overrides.update({name: getattr(self, name) for name in DYNAMICS
                      if getattr(self, name) != 1.0})
    if self.sim_dt:
      overrides['sim_dt'] = self.sim_dt
    if self.first_wall:
      overrides['first_wall'] = self.first_wall
    env = envs.make(self.task, **overrides)
    if self.action_repeat > 1:
      env = wrappers.ActionRepeat(env, self.action_repeat)
    return env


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
class HiPPOExperiment(configs.EnvGroup):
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
      # The on-policy discount; HIRO's levels keep their own
      # (hiro.low.gamma, hiro.high.gamma).
      'gamma': ('training.gamma',),
      'termination_margin': ('option_critic.margin',),
      'hiro_updates': ('hiro.updates',),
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
  # Option-Critic's terminations (both levels are `hippo`'s).
  option_critic: option_critic.OptionCriticConfig = dataclasses.field(
      default_factory=option_critic.OptionCriticConfig)
  # HIRO's settings and its goal space (one of HIRO_GOALS); its networks are
  # `networks.skill_hidden` wide, its envs and horizon `training`'s.
  hiro: hiro.HIROConfig = dataclasses.field(default_factory=hiro.HIROConfig)
  hiro_goal: str = 'xy'
  # Fig. A.8 as one vmapped program: one HiPPO run per [p_min, p_max] pair
  # of these equal-length lists (`mjx_scales.sweep.over_values`), replacing
  # hippo.p_min and hippo.p_max; empty: one run.
  p_min_sweep: tuple[int, ...] = ()
  p_max_sweep: tuple[int, ...] = ()
  # Fig. 2.12: the skills (HiPPO's, MLSH's or the options) start from a
  # pretraining run folder's latent policy (train/presets/skill.py),
  # checkpoint skill_checkpoint (-1: its latest), seed skill_seed of a
  # sweep. Its network must be the skills': the same widths, integration
  # and number of skills, over this task's robot observation.
  pretrained_skills: bool = False
  skill_run: str = ''
  skill_checkpoint: int = -1
  skill_seed: int = 0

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
    if self.env.action_repeat > 1 and self.method != 'flat':
      raise ValueError('action_repeat is for --method flat: a hierarchy '
                       'holds its skills itself')
    if not 0 <= self.hippo.mlsh_warmup < max(self.hippo.mlsh_period, 1):
      raise ValueError(f'need 0 <= mlsh_warmup < mlsh_period, got '
                       f'{self.hippo.mlsh_warmup}, {self.hippo.mlsh_period}')
    if self.option_critic.margin < 0:
      raise ValueError(f'termination_margin must be >= 0, got '
                       f'{self.option_critic.margin}')
    if self.method == 'option_critic' and not self.hippo.skill_baseline:
      raise ValueError("Option-Critic's terminations read Q(s, w): "
                       'skill_baseline must stay on')
    if self.hiro_goal not in HIRO_GOALS:
      raise ValueError(f'unknown hiro_goal {self.hiro_goal!r}; choose from '
                       f'{", ".join(HIRO_GOALS)}')
    self.hiro.validate()
    lows, highs = self.p_min_sweep, self.p_max_sweep
    if len(lows) != len(highs):
      raise ValueError('p_min_sweep and p_max_sweep need one entry per run, '
                       f'got {len(lows)} and {len(highs)}')
    if lows and self.method != 'hippo':
      raise ValueError('a time-commitment sweep is for --method hippo')
    if any(lo < 1 or hi < lo for lo, hi in zip(lows, highs)):
      raise ValueError('every swept range needs 1 <= p_min <= p_max')
    if len(set(zip(lows, highs))) != len(lows):
      raise ValueError('the time-commitment sweep repeats a range')
    self.validate_skills()

  def validate_skills(self) -> None:
    if not self.pretrained_skills:
      if self.skill_run:
        raise ValueError('skill_run is for pretrained_skills')
      if not self.hippo.train_skills:
        raise ValueError('train_skills off keeps the skills as they start: '
                         'it needs pretrained_skills')
      return
    if self.method not in ('hippo', 'option_critic') or self.p_min_sweep:
      raise ValueError('pretrained skills are for --method hippo or '
                       'option_critic, without a sweep')
    if not self.skill_run:
      raise ValueError('pretrained skills need skill_run DIR, a '
                       'skill-pretraining (snn_* or diayn_*) run folder')
    if not pathlib.Path(self.skill_run, 'config.json').is_file():
      raise ValueError(f'skill_run {self.skill_run!r} is not a run folder '
                       '(no config.json)')
    if self.hippo.skill_time_feature:
      raise ValueError('a pretrained skill reads no time feature: '
                       'skill_time_feature must be off')
    if self.skill_seed < 0:
      raise ValueError(f'skill_seed must be >= 0, got {self.skill_seed}')


BASE = HiPPOExperiment()
# Fig. 2.9's four tasks and their batches (A.2): Block tasks 50 episodes of
# 1000 steps, Snake Gather 12 of 8000 and Ant Gather 20 of 5000.
_FIG_2_9_TASKS = (
    ('block_hopper', 'Block Hopper', dict(task='block_hopper', num_envs=50)),
    ('block_half_cheetah', 'Block Half-Cheetah',
     dict(task='block_half_cheetah', num_envs=50)),
    ('snake_gather', 'Snake Gather', dict(task='snake_gather')),
    ('ant_gather', 'Ant Gather', dict(task='ant_gather', num_envs=20)),
)
# HIRO at the original's settings: goals every 10 steps (hiro.goal_period),
# 300 x 300 ReLU nets, discount 0.99, 4 envs of one episode each.
_HIRO = dict(method='hiro', p_min=10, p_max=10, skill_hidden=(300, 300),
             gamma=0.99, num_envs=4)
# Fig. 2.12's Gather penalty on the CoM's speed, per metre the CoM moves
# (the thesis gives no weight): covering 10 m costs as much as one apple.
COM_PENALTY = 0.1
# Fig. 2.12's tasks, their A.2 batches, and the pretraining preset whose
# run folder gives each one's skills: DIAYN on the wall-less Block robots,
# the SNN on the Snake and the low-gear Ant (train/presets/skill.py).
_FIG_2_12_TASKS = (
    ('block_hopper', 'Block Hopper', dict(task='block_hopper', num_envs=50),
     'diayn'),
    ('block_half_cheetah', 'Block Half-Cheetah',
     dict(task='block_half_cheetah', num_envs=50), 'diayn'),
    ('snake_gather', 'Snake Gather',
     dict(task='snake_gather', com_penalty=COM_PENALTY), 'snn'),
    ('ant_gather', 'Ant Gather',
     dict(task='ant_gather', num_envs=20, com_penalty=COM_PENALTY), 'snn'),
)
SKILL_SOURCES = {'block_hopper': 'diayn_block_hopper',
                 'block_half_cheetah': 'diayn_block_half_cheetah',
                 'snake_gather': 'snn_snake',
                 'ant_gather': 'snn_low_gear_ant'}
# Skills from a run folder read the robot's observation and z only.
_GIVEN = dict(pretrained_skills=True, skill_time_feature=False)
_MLSH = dict(mlsh_period=60, mlsh_warmup=20, p_min=10, p_max=10)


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
      # Fig. 2.9's time-commitment ablation and temporally correlated flat
      # exploration, on all four tasks: the manager choosing at every step
      # (p = 1), and flat PPO holding each action for HiPPO's mean p = 10
      # steps (the thesis gives no repeat count).
      **{f'{prefix}_{task}': (dict(task_spec, **spec), 'ch. 2.7 Fig. 2.9',
                              f'{what}, {title}')
         for task, title, task_spec in _FIG_2_9_TASKS
         for prefix, spec, what in (
             ('hippo_p1', dict(p_min=1, p_max=1),
              'HiPPO, p = 1 (the manager chooses every step)'),
             ('ppo_action_repeat', dict(method='flat', action_repeat=10),
              'flat PPO, each action held 10 steps'))},
      # Fig. 2.11's comparisons on Gather, in HiPPO's engine and at its
      # A.2 settings: HierVPG (both levels' ratios unclipped), MLSH's
      # schedule (the manager restarts every 60 iterations, 20 of them
      # alone; fixed p = 10, as MLSH's sub-policy duration), Option-Critic
      # (PPOC: learned terminations, 6 options) and HIRO (Fig. A.7: goals
      # in the ground-truth (x, y), or in the joint positions).
      **{f'{prefix}_{task}': (dict(task_spec, **spec), 'ch. 2.7 Fig. 2.11',
                              f'{what}, {title}')
         for task, title, task_spec in _FIG_2_9_TASKS[2:]
         for prefix, spec, what in (
             ('hier_vpg', dict(clip_ratio=False),
              'HierVPG (HiPPO without PPO\'s clipping)'),
             ('mlsh', _MLSH, 'MLSH (manager reset every 60, warm-up 20)'),
             ('option_critic', dict(method='option_critic'),
              'Option-Critic (PPOC)'),
             ('hiro', dict(_HIRO, hiro_goal='xy'),
              'HIRO, goals in the ground-truth (x, y) (Fig. A.7)'),
             ('hiro_no_xy', dict(_HIRO, hiro_goal='proprioceptive'),
              'HIRO, goals in the joint positions (Fig. A.7)'))},
      # Figs. A.8 and A.9: HiPPO's sensitivity to the time-commitment range
      # (the five ranges in one program) and to the number of skills (one
      # preset per count: the networks' shapes differ), 1000 iterations.
      **{f'{prefix}_{task}': (dict(task_spec, iterations=1000, **spec),
                              ref, f'{what}, {title}')
         for task, title, task_spec in _FIG_2_9_TASKS[2:]
         for prefix, spec, ref, what in (
             ('hippo_period_sweep', dict(
                 p_min_sweep=(1, 5, 10, 20, 35),
                 p_max_sweep=(5, 15, 20, 30, 45)),
              'ch. 2.7, A.2 Fig. A.8',
              'HiPPO with p in [1, 5], [5, 15], [10, 20], [20, 30] and '
              '[35, 45] in one program'),
             *((f'hippo_skills{n}', dict(num_skills=n),
                'ch. 2.7, A.2 Fig. A.9',
                f'HiPPO with {n} skills') for n in (3, 9, 12)))},
      # SNN4HRL's baseline (Fig. 2.7d): a flat TRPO policy on Gather with
      # the pretraining CoM reward added, at the manager's A.1 batch, with
      # rllab's baseline step size.
      'com_reward_swimmer_gather': (
          dict(task='swimmer_gather', num_envs=20, method='flat',
               algo='trpo', value_learning_rate=1e-3, com_reward=1.0,
               gamma=0.99), 'ch. 2.5 Fig. 2.7d, A.1',
          'flat TRPO with the CoM proxy reward added, Swimmer Gather'),
      # The same baseline on the mazes (Figs. 2.7a-c, A.4a) at A.1's maze
      # batch, 1M steps: 100 episodes of 10k (Swimmer), 28 of 35k (Snake).
      **{f'com_reward_{task}': (
          dict(task=task, num_envs=envs_, method='flat', algo='trpo',
               value_learning_rate=1e-3, com_reward=1.0, gamma=0.99), ref,
          f'flat TRPO with the CoM proxy reward added, {title}')
         for task, envs_, ref, title in (
             *((f'swimmer_maze{k}', 100, f'ch. 2.5 Fig. 2.7{"abcc"[k]}, A.1',
                f'Swimmer Maze {k}') for k in range(4)),
             ('snake_maze0', 28, 'ch. 2.5, A.1 Figs. A.4a, A.6b',
              'Snake Maze 0'))},
      # Fig. 2.12: given skills (a pretraining run folder, `skill_run`)
      # fine-tuned by HiPPO, kept fixed under a manager trained with PPO,
      # and fine-tuned by MLSH's schedule and by Option-Critic; on Gather
      # with the CoM-speed penalty.
      **{f'{prefix}_{source}_{task}': (
          dict(task_spec, **_GIVEN, **spec), 'ch. 2.7 Fig. 2.12, A.2',
          f'{what}, {title}')
         for task, title, task_spec, source in _FIG_2_12_TASKS
         for prefix, spec, what in (
             ('hippo', {}, f'HiPPO fine-tuning {source.upper()} skills'),
             ('ppo_manager', dict(train_skills=False),
              f'PPO manager over fixed {source.upper()} skills'),
             ('mlsh', _MLSH, f'MLSH fine-tuning {source.upper()} skills'),
             ('option_critic', dict(method='option_critic'),
              f'Option-Critic fine-tuning {source.upper()} skills'))},
      # Fig. 2.12's Gather from scratch (HiPPO) and HIRO, under the
      # penalty; on the Block tasks hippo_block_* are the same setting.
      **{f'{prefix}_com_penalty_{task}': (
          dict(task_spec, **spec), 'ch. 2.7 Fig. 2.12',
          f'{what}, {title} with the CoM-speed penalty')
         for task, title, task_spec, _ in _FIG_2_12_TASKS[2:]
         for prefix, spec, what in (
             ('hippo', {}, 'HiPPO from scratch'),
             ('hiro', dict(_HIRO, hiro_goal='xy'),
              'HIRO, goals in the ground-truth (x, y)'))},
  }
  return {name: registry.Preset(
      configs.replace_keys(BASE, spec), ref, what,
      required_fields=('skill_run',) if spec.get('pretrained_skills') else ())
          for name, (spec, ref, what) in rows.items()}


def load_skills(config: HiPPOExperiment, env):
  """(pretrained skills' params, config naming the checkpoint loaded) for
  a `pretrained_skills` config; (None, config) otherwise.

  Raises:
    UsageError: the run folder holds no skills, or skills for another
      robot or number of skills.
  """
  if not config.pretrained_skills:
    return None, config
  params, skill_config, step, robot = skill_presets.load_skill_run(
      config.skill_run, config.skill_checkpoint, config.skill_seed)
  run, k = config.skill_run, skill_config.training.num_skills
  if k != config.hippo.num_skills:
    raise UsageError(f'{run} has {k} skills, this preset '
                     f'{config.hippo.num_skills} (num_skills)')
  if (robot.observation_size, robot.action_size) != (env.agent_obs_size,
                                                     env.action_size):
    raise UsageError(
        f'the skills of {run} see {robot.observation_size} robot inputs and '
        f'act on {robot.action_size}; {config.env.task} gives '
        f'{env.agent_obs_size} and {env.action_size}')
  # config.json names the checkpoint loaded, so a resume gets the same
  # skills while the pretraining run goes on.
  return params, dataclasses.replace(config, skill_checkpoint=step)


def _pretrained_trainer(make, config: HiPPOExperiment, skill):
  """`make(skill_params, skill_obs_stats)`, a trainer, with a shape mismatch
  of the pretrained skills as a one-line UsageError."""
  if skill is None:
    return make(None, None)
  try:
    return make(skill.policy, skill.obs_stats)
  except ValueError as e:
    raise UsageError(f'cannot load the skills of {config.skill_run}: {e}'
                     ) from None


def build_experiment(config: HiPPOExperiment, name: str = '') -> Experiment:
  config.validate()
  env = config.env.make()
  skill, config = load_skills(config, env)
  training = trainer_lib.resolve_horizon(config.training, env)
  nets_config = config.networks
  hippo_config = config.hippo
  level_nets = dict(skill_hidden=nets_config.skill_hidden,
                    manager_hidden=nets_config.manager_hidden,
                    value_hidden=nets_config.value_hidden,
                    integration=nets_config.integration,
                    init_std=nets_config.init_std,
                    act=nets_config.activation)
  if config.method == 'hippo' and config.p_min_sweep:
    nets = hippo.make_nets(env.observation_size, env.agent_obs_size,
                           env.action_size, hippo_config, **level_nets)
    labels = tuple(f'p={lo}-{hi}' for lo, hi in zip(config.p_min_sweep,
                                                     config.p_max_sweep))
    trainer = sweep.over_values(
        lambda p: hippo.make_hippo_trainer(env, nets, dataclasses.replace(
            hippo_config, p_min=p[0], p_max=p[1]), training),
        jp.asarray(list(zip(config.p_min_sweep, config.p_max_sweep))),
        labels)
    return Experiment(
        name=name or type(config).__name__, config=config, trainer=trainer,
        num_iterations=config.iterations,
        plot=lambda out, history, arrays: learning_curve.plot_lines(
            os.path.join(out, 'return_by_time_commitment.png'), history,
            [f'return/{label}' for label in labels], labels,
            'average return'))
  if config.method == 'hippo':
    nets = hippo.make_nets(env.observation_size, env.agent_obs_size,
                           env.action_size, hippo_config, **level_nets)
    trainer = _pretrained_trainer(
        lambda weights, stats: hippo.make_hippo_trainer(
            env, nets, hippo_config, training, skill_params=weights,
            skill_obs_stats=stats), config, skill)
    policies = {d: hippo.hippo_policy(nets, hippo_config, env.agent_obs_size,
                                      deterministic=d) for d in (False, True)}
  elif config.method == 'option_critic':
    nets = option_critic.make_nets(env.observation_size, env.agent_obs_size,
                                   env.action_size, hippo_config,
                                   config.option_critic, **level_nets)
    trainer = _pretrained_trainer(
        lambda weights, stats: option_critic.make_option_critic_trainer(
            env, nets, hippo_config, config.option_critic, training,
            skill_params=weights, skill_obs_stats=stats), config, skill)
    policies = {d: option_critic.option_critic_policy(
        nets, hippo_config, env.agent_obs_size, deterministic=d)
                for d in (False, True)}
  elif config.method == 'hiro':
    if config.hiro_goal == 'xy':
      env = wrappers.WithPosition(env)
      size = env.observation_size
      goals = hiro.GoalSpace((size - 2, size - 1), (10.0, 10.0))
    else:
      dims = tuple(range(env.mj_model.nq - 2))
      goals = hiro.GoalSpace(dims, (1.0,) * len(dims))
    nets = hiro.make_nets(env.observation_size, env.action_size,
                          len(goals.dims), nets_config.skill_hidden)
    trainer = hiro.make_hiro_trainer(env, nets, config.hiro, goals,
                                     training.num_envs, training.horizon)
    policies = {d: hiro.hiro_policy(nets, config.hiro, goals, explore=not d)
                for d in (False, True)}
  else:
    nets = networks.ActorCritic(
        networks.gaussian_policy(env.observation_size, env.action_size,
                                 nets_config.skill_hidden,
                                 nets_config.activation,
                                 init_std=nets_config.init_std),
        networks.value_net(env.observation_size, nets_config.value_hidden,
                           nets_config.activation))
    trainer = task_training.make_task_trainer(
        env, nets, config.optimizer.make(nets), training,
        steps_per_env_step=config.env.action_repeat)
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
