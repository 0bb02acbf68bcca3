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

import jax.numpy as jp

import envs
from envs import c_physics
from envs import locomotion, wrappers
from mjx_scales import agent, hippo, hiro, networks, option_critic
from mjx_scales import sweep, task_training
from train import learning_curve, on_policy, registry, skill_plots
from train.experiment import Acting, Experiment, own_tasks

# 'flat': one Gaussian policy trained by --algo, PPO (Fig. 2.11's baseline)
# or TRPO (SNN4HRL's, Fig. 2.7, with `com_reward`); 'option_critic': the
# options of mjx_scales/option_critic.py (Fig. 2.11's Option-Critic);
# 'hiro': mjx_scales/hiro.py's two off-policy levels (Figs. 2.11, A.7).
METHODS = ('hippo', 'flat', 'option_critic', 'hiro')
# HIRO's goal spaces (Fig. A.7): the ground-truth (x, y) of the centre of
# mass, added to the observation, or the robot's own joint positions
# (qpos[2:], the first entries of its egocentric observation).
HIRO_GOALS = ('xy', 'proprioceptive')
# The env's dynamics multipliers, passed on when not 1.
DYNAMICS = tuple(f.name for f in dataclasses.fields(locomotion.DynamicsFields))


@dataclasses.dataclass(frozen=True)
class HiPPOTask(on_policy.OnPolicyFields):
  """End-to-end hierarchical PPO (Algorithm 3), or a flat PPO or TRPO
  policy, on a task."""

  thesis_ref: ClassVar[str] = 'ch. 2.6, Algorithms 2-3'
  description: ClassVar[str] = 'HiPPO'

  task: str = 'snake_gather'
  method: str = 'hippo'
  seed: int = 0
  # Who steps the physics: 'mjx', 'c' (MuJoCo C, envs/c_physics.py) or
  # 'auto', which the run resolves to 'c' on a CPU host, else 'mjx'.
  physics: str = 'auto'
  iterations: int = 2000  # the original's command (docs/reference-facts.md).
  # Batch 100k low-level steps (A.2): 12 episodes of Snake Gather's 8000.
  num_envs: int = 12
  horizon: int = 0  # 0: the task's own episode length.
  sim_dt: float = 0.0  # 0: the task's physics step (1 ms).
  num_skills: int = 6
  p_min: int = 5
  p_max: int = 15
  skill_baseline: bool = True
  # False: both levels' PPO ratios unclipped, HierVPG (Fig. 2.11).
  clip_ratio: bool = True
  # MLSH's schedule (Fig. 2.11) when mlsh_period > 0: the manager restarts
  # every mlsh_period iterations and trains alone for mlsh_warmup of them.
  mlsh_period: int = 0
  mlsh_warmup: int = 0
  # Option-Critic's deliberation cost on its termination advantage.
  termination_margin: float = 0.01
  # Fig. A.8 as one vmapped program: one HiPPO run per [p_min, p_max] pair
  # of these equal-length lists (`mjx_scales.sweep.over_values`), replacing
  # p_min and p_max; empty: one run.
  p_min_sweep: tuple[int, ...] = ()
  p_max_sweep: tuple[int, ...] = ()
  # HIRO: the goal space, and low-level DDPG steps per iteration (0: one per
  # step of an episode, a quarter of the original's one per env step at the
  # presets' 4 envs). Its period is p_min (= p_max); skill_hidden sizes both
  # levels' actors and critics.
  hiro_goal: str = 'xy'
  hiro_updates: int = 0
  # Flat policies only: each action held for this many control steps
  # (Fig. 2.9's "PPO with action repeat"); 1: none.
  action_repeat: int = 1
  skill_hidden: tuple[int, ...] = (64, 64)
  manager_hidden: tuple[int, ...] = (32, 32)
  value_hidden: tuple[int, ...] = (64, 64)
  integration: str = 'bilinear'
  init_std: float = 1.0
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
  # A.2, for HiPPO and flat PPO alike: one learning rate for policies and
  # baselines, clip 0.1, 10 full-batch updates per iteration, discount
  # 0.999; gae_lambda is rllab's default (A.2 is silent).
  algo: str = 'ppo'
  gamma: float = 0.999
  learning_rate: float = 3e-3
  value_learning_rate: float = 3e-3
  clip_eps: float = 0.1
  ppo_epochs: int = 10
  ppo_minibatches: int = 1

  def validate(self) -> None:
    if self.task not in envs.ALL_ENVS:
      raise ValueError(f'unknown task {self.task!r}; choose from '
                       f'{", ".join(envs.ALL_ENVS)}')
    c_physics.check(self.physics)
    if self.method not in METHODS:
      raise ValueError(f'unknown method {self.method!r}; choose from '
                       f'{", ".join(METHODS)}')
    self.validate_optimizer()
    if self.action_repeat < 1:
      raise ValueError(f'action_repeat must be a positive integer, got '
                       f'{self.action_repeat}')
    if self.action_repeat > 1 and self.method != 'flat':
      raise ValueError('action_repeat is for --method flat: a hierarchy '
                       'holds its skills itself')
    if not 0 <= self.mlsh_warmup < max(self.mlsh_period, 1):
      raise ValueError(f'need 0 <= mlsh_warmup < mlsh_period, got '
                       f'{self.mlsh_warmup}, {self.mlsh_period}')
    if self.termination_margin < 0:
      raise ValueError(f'termination_margin must be >= 0, got '
                       f'{self.termination_margin}')
    if self.method == 'hiro':
      if self.hiro_goal not in HIRO_GOALS:
        raise ValueError(f'unknown hiro_goal {self.hiro_goal!r}; choose from '
                         f'{", ".join(HIRO_GOALS)}')
      if self.p_min != self.p_max:
        raise ValueError('HIRO proposes a goal every p_min = p_max steps')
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
    if self.hiro_updates < 0:
      raise ValueError(f'hiro_updates must be >= 0, got {self.hiro_updates}')
    if self.method == 'option_critic' and not self.skill_baseline:
      raise ValueError("Option-Critic's terminations read Q(s, w): "
                       'skill_baseline must stay on')
    if self.method in ('hippo', 'option_critic'):
      # Algorithm 3's own PPO on raw observations (rllab's), no mean bound.
      if self.algo != 'ppo':
        raise ValueError('HiPPO trains with PPO (Algorithm 3); --algo '
                         f'{self.algo} is for --method flat')
      if self.normalize_obs or self.mean_bound_coef:
        raise ValueError('HiPPO feeds raw observations and bounds no means: '
                         'normalize_obs and mean_bound_coef are for '
                         '--method flat')
    for name in ('iterations', 'num_envs', 'num_skills', 'p_min'):
      if getattr(self, name) <= 0:
        raise ValueError(f'{name} must be a positive integer, got '
                         f'{getattr(self, name)}')
    if self.p_max < self.p_min:
      raise ValueError(f'need p_min <= p_max, got {self.p_min} > '
                       f'{self.p_max}')
    if self.horizon < 0 or self.sim_dt < 0:
      raise ValueError('horizon and sim_dt must be >= 0 (0: the task '
                       'default)')
    if self.integration not in networks.INTEGRATIONS:
      raise ValueError(f'unknown integration {self.integration!r}')
    if self.com_reward < 0:
      raise ValueError(f'com_reward must be >= 0, got {self.com_reward}')
    for name in DYNAMICS:
      if not getattr(self, name) > 0:
        raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
    if not self.init_std > 0.0:
      raise ValueError(f'init_std must be > 0, got {self.init_std}')


# Fig. 2.9's four tasks and their batches (A.2): Block tasks 50 episodes of
# 1000 steps, Snake Gather 12 of 8000 and Ant Gather 20 of 5000.
_FIG_2_9_TASKS = (
    ('block_hopper', 'Block Hopper', dict(task='block_hopper', num_envs=50)),
    ('block_half_cheetah', 'Block Half-Cheetah',
     dict(task='block_half_cheetah', num_envs=50)),
    ('snake_gather', 'Snake Gather', dict(task='snake_gather')),
    ('ant_gather', 'Ant Gather', dict(task='ant_gather', num_envs=20)),
)


_HIRO = dict(method='hiro', p_min=10, p_max=10, skill_hidden=(300, 300),
             gamma=0.99, num_envs=4)


def presets(derive) -> dict[str, type]:
  """The presets, each `derive(base, name, spec, ref, what)`
  (`train.registry.derive_preset`)."""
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
      # alone; fixed p = 10, as MLSH's sub-policy duration) and
      # Option-Critic (PPOC: learned terminations, 6 options).
      **{f'{prefix}_{task}': (dict(task_spec, **spec), 'ch. 2.7 Fig. 2.11',
                              f'{what}, {title}')
         for task, title, task_spec in _FIG_2_9_TASKS[2:]
         for prefix, spec, what in (
             ('hier_vpg', dict(clip_ratio=False),
              'HierVPG (HiPPO without PPO\'s clipping)'),
             ('mlsh', dict(mlsh_period=60, mlsh_warmup=20, p_min=10,
                           p_max=10), 'MLSH (manager reset every 60, '
              'warm-up 20)'),
             ('option_critic', dict(method='option_critic'),
              'Option-Critic (PPOC)'),
             # HIRO at the original's settings: goals every 10 steps,
             # 300 x 300 ReLU nets, discount 0.99, 4 envs of one episode.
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
                 p_max_sweep=(5, 15, 20, 30, 45)), 'A.2 Fig. A.8',
              'HiPPO with p in [1, 5], [5, 15], [10, 20], [20, 30] and '
              '[35, 45] in one program'),
             *((f'hippo_skills{n}', dict(num_skills=n), 'A.2 Fig. A.9',
                f'HiPPO with {n} skills') for n in (3, 9, 12)))},
      # SNN4HRL's baseline (Fig. 2.7d): a flat TRPO policy on Gather with
      # the pretraining CoM reward added, at the manager's A.1 batch, with
      # rllab's baseline step size.
      'com_reward_swimmer_gather': (
          dict(task='swimmer_gather', num_envs=20, method='flat',
               algo='trpo', value_learning_rate=1e-3, com_reward=1.0,
               gamma=0.99), 'ch. 2.5 Fig. 2.7d, A.1',
          'flat TRPO with the CoM proxy reward added, Swimmer Gather'),
  }
  return {name: derive(HiPPOTask, name, spec, ref, what)
          for name, (spec, ref, what) in rows.items()}


def build_experiment(config: HiPPOTask, name: str = '') -> Experiment:
  config.validate()
  overrides = {'com_reward': config.com_reward} if config.com_reward else {}
  overrides['physics'] = config.physics
  overrides.update({name: getattr(config, name) for name in DYNAMICS
                    if getattr(config, name) != 1.0})
  if config.sim_dt:
    overrides['sim_dt'] = config.sim_dt
  env = envs.make(config.task, **overrides)
  if config.action_repeat > 1:
    env = wrappers.ActionRepeat(env, config.action_repeat)
  horizon = config.horizon or env.config.episode_length
  training = task_training.TaskTrainingConfig(
      num_envs=config.num_envs, horizon=horizon, gamma=config.gamma,
      gae_lambda=config.gae_lambda,
      normalize_observations=config.normalize_obs)
  hippo_config = hippo.HiPPOConfig(
      num_skills=config.num_skills, p_min=config.p_min, p_max=config.p_max,
      clip_eps=config.clip_eps, clip_ratio=config.clip_ratio,
      learning_rate=config.learning_rate,
      value_learning_rate=config.value_learning_rate,
      epochs=config.ppo_epochs, num_minibatches=config.ppo_minibatches,
      entropy_coef=config.entropy_coef,
      skill_baseline=config.skill_baseline, mlsh_period=config.mlsh_period,
      mlsh_warmup=config.mlsh_warmup)
  level_nets = dict(skill_hidden=config.skill_hidden,
                    manager_hidden=config.manager_hidden,
                    value_hidden=config.value_hidden,
                    integration=config.integration,
                    init_std=config.init_std, act=config.activation)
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
        name=name or config.__class__.__name__, config=config,
        trainer=trainer, num_iterations=config.iterations,
        plot=lambda out, history, arrays: learning_curve.plot_lines(
            os.path.join(out, 'return_by_time_commitment.png'), history,
            [f'return/{label}' for label in labels], labels,
            'average return'))
  if config.method == 'hippo':
    nets = hippo.make_nets(env.observation_size, env.agent_obs_size,
                           env.action_size, hippo_config, **level_nets)
    trainer = hippo.make_hippo_trainer(env, nets, hippo_config, training)
    policies = {d: hippo.hippo_policy(nets, hippo_config, env.agent_obs_size,
                                      deterministic=d) for d in (False, True)}
  elif config.method == 'option_critic':
    oc_config = option_critic.OptionCriticConfig(
        hippo=hippo_config, margin=config.termination_margin)
    nets = option_critic.make_nets(env.observation_size, env.agent_obs_size,
                                   env.action_size, oc_config, **level_nets)
    trainer = option_critic.make_option_critic_trainer(env, nets, oc_config,
                                                       training)
    policies = {d: option_critic.option_critic_policy(
        nets, oc_config, env.agent_obs_size, deterministic=d)
                for d in (False, True)}
  elif config.method == 'hiro':
    if config.hiro_goal == 'xy':
      env = wrappers.WithPosition(env)
      size = env.observation_size
      dims, scale = (size - 2, size - 1), (10.0, 10.0)
    else:
      dims = tuple(range(env.mj_model.nq - 2))
      scale = (1.0,) * len(dims)
    levels = {name: dataclasses.replace(getattr(hiro.HIROConfig, name),
                                        gamma=config.gamma)
              for name in ('low', 'high')}
    hiro_config = hiro.HIROConfig(
        goal_dims=dims, goal_range=scale, goal_period=config.p_min,
        num_envs=config.num_envs, horizon=horizon,
        updates=config.hiro_updates or horizon, **levels)
    nets = hiro.make_nets(env.observation_size, env.action_size, hiro_config,
                          config.skill_hidden)
    trainer = hiro.make_hiro_trainer(env, nets, hiro_config)
    policies = {d: hiro.hiro_policy(nets, hiro_config, explore=not d)
                for d in (False, True)}
  else:
    nets = networks.ActorCritic(
        networks.gaussian_policy(env.observation_size, env.action_size,
                                 config.skill_hidden, config.activation,
                                 init_std=config.init_std),
        networks.value_net(env.observation_size, config.value_hidden,
                           config.activation))
    trainer = task_training.make_task_trainer(
        env, nets, on_policy.make_optimizer(config, nets), training,
        steps_per_env_step=config.action_repeat)
    policies = {d: agent.make_policy(nets, deterministic=d)
                for d in (False, True)}
  return Experiment(
      name=name or config.__class__.__name__, config=config, trainer=trainer,
      num_iterations=config.iterations,
      acting=Acting(env=env, policy=policies.__getitem__,
                    params=lambda state, num: state.params,
                    test_tasks=own_tasks(env), horizon=horizon),
      plot=lambda out, history, arrays: skill_plots.plot_curves(
          os.path.join(out, 'return.png'), history,
          ('return', 'episode_steps')))


FAMILY = registry.Family(base=HiPPOTask, build=build_experiment,
                         presets=presets(registry.derive_preset))
