"""Hindsight-replay presets: DDPG+HER, BC+HER and goalGAIL (thesis ch. 4.4-4.5).

HER is the baseline every goalGAIL curve of Fig. 4.3 is measured against,
and the learner goalGAIL adds its demonstrations to: behavioural cloning
(Eq. 4.1), expert relabelling and a goal-conditioned discriminator
(Algorithm 7). The values are goalGAIL's DDPG+HER settings
(docs/reference-facts.md, goalGAIL); where that is silent the comment says
whose default is used.

A preset is a named instance of one config tree, `HERExperiment`, whose
groups are the library's own configs (optimizer.ddpg / optimizer.sac /
optimizer.bc, training: her_training.HERTrainingConfig, discriminator); the
old flat names set every leaf they fed (`--learning_rate` sets DDPG's two
rates, SAC's and BC's).
"""

from __future__ import annotations

import dataclasses
import os
import re
from typing import ClassVar

import jax
import jax.numpy as jp

import envs
from envs import experts
from mjx_scales import behavior_cloning, ddpg, demos, discriminator
from mjx_scales import her_training, networks
from mjx_scales import sac, sweep
from mjx_scales import trainer as trainer_lib
from train import configs, registry
from train.experiment import Acting, Experiment, cycled
from train.plots import goal_plots, learning_curve


# 'bc': pure behavioural cloning on the demonstrations, no RL and no env
# steps but the evaluation's (Figs. 4.1, 4.4's dotted line).
LEARNERS = ('ddpg', 'sac', 'bc')
ACTIVATIONS = ('tanh', 'relu', 'swish')


@dataclasses.dataclass(frozen=True)
class GoalTaskSpec:
  """The env group: a goal-reaching task and who steps its physics."""

  # Relabelling recomputes Eq. 3.1's indicator, so no other reward applies.
  reward: ClassVar[str] = 'indicator'

  task: str = 'point_four_rooms'
  # Who steps the physics: 'mjx', 'c' (MuJoCo C, envs/c_physics.py) or
  # 'auto', which the run resolves to 'c' on a CPU host, else 'mjx'.
  physics: str = 'auto'

  def validate(self) -> None:
    configs.check_env_group(self.task, self.physics)

  def make(self):
    return envs.make(self.task, reward=self.reward, physics=self.physics)


@dataclasses.dataclass(frozen=True)
class HERNets:
  """The networks group: the actor's and the critic's MLPs (goalGAIL's DDPG:
  2 x 256)."""

  hidden: tuple[int, ...] = (256, 256)
  activation: str = 'relu'

  def validate(self) -> None:
    if not self.hidden or any(w <= 0 for w in self.hidden):
      raise ValueError(f'hidden must be positive widths, got {self.hidden}')
    if self.activation not in ACTIVATIONS:
      raise ValueError(f'unknown activation {self.activation!r}')


@dataclasses.dataclass(frozen=True)
class OffPolicyLearners:
  """The optimizer group: `learner` picks which of the library's configs
  trains the policy: DDPG (goalGAIL's), SAC (GUAPO's) or pure cloning (BC:
  `bc.updates_per_iteration` steps of Eq. 4.1 per iteration on expert
  batches of `bc.batch_size`)."""

  learner: str = 'ddpg'
  # docs/reference-facts.md gives lr 1e-4 and gamma 1 - 1/300 (0 here picks
  # 1 - 1/horizon). Our episodes end at the goal, so a return is gamma^k
  # and at 1 - 1/300 a step of delay moves it by 0.3%: measured in the four
  # rooms at iteration 10 (seed 0, CPU, 2026-12-18, docs/experiment_log.md),
  # HER / BC+HER / goalGAIL read 0.06 / 0.42 / 0.27 with those values and
  # 0.38 / 0.65 / 0.65 with gamma 0.98 and baselines' lr 1e-3.
  # target_rate: polyak 0.95, once per cycle. baselines weighs the squared
  # action by 1 against returns of up to 1 / (1 - gamma) = 300 in the four
  # rooms; Eq. 3.1's episodic returns are at most 1. min_return: the least
  # return of the task reward; goalGAIL's floored log D lowers it further
  # (by min_log_d x gail_weight / (1 - gamma), added when the trainer is
  # built).
  ddpg: ddpg.DDPGConfig = dataclasses.field(
      default_factory=lambda: ddpg.DDPGConfig(
          actor_learning_rate=1e-3, critic_learning_rate=1e-3, gamma=0.98,
          target_rate=0.05, action_l2=1.0 / 300.0))
  # DDPG's exploration: Gaussian action noise and, with probability
  # random_eps, a uniform action (baselines' defaults; docs/reference-facts.md
  # is silent).
  action_noise: float = 0.15
  random_eps: float = 0.3
  # SAC moves its targets every update. target_rate 0: DDPG's per-cycle
  # rate spread over the cycle's updates (ddpg.target_rate /
  # training.updates_per_cycle), as one flat target_rate meant for both.
  sac: sac.SACConfig = dataclasses.field(
      default_factory=lambda: sac.SACConfig(learning_rate=1e-3, gamma=0.98,
                                            target_rate=0.0))
  # Pure cloning. horizon 0: the training horizon (the task's episode
  # length); updates_per_iteration 0: HER's epoch in gradient steps
  # (training.cycles x training.updates_per_cycle), so a BC iteration takes
  # as many actor steps as BC+HER's.
  bc: behavior_cloning.BCConfig = dataclasses.field(
      default_factory=lambda: behavior_cloning.BCConfig(
          horizon=0, updates_per_iteration=0))

  def validate(self) -> None:
    if self.learner not in LEARNERS:
      raise ValueError(f'unknown learner {self.learner!r}; choose from '
                       f'{", ".join(LEARNERS)}')
    for owner in (self.ddpg, self.sac):
      if not 0.0 <= owner.gamma < 1.0:
        raise ValueError(f'gamma must be in [0, 1) (0: 1 - 1/horizon), got '
                         f'{owner.gamma}')
    if not 0.0 < self.ddpg.target_rate <= 1.0:
      raise ValueError(f'target_rate must be in (0, 1], got '
                       f'{self.ddpg.target_rate}')
    if not 0.0 <= self.sac.target_rate <= 1.0:
      raise ValueError('optimizer.sac.target_rate must be in [0, 1] (0: '
                       'the per-cycle target_rate spread over the cycle), '
                       f'got {self.sac.target_rate}')
    if not 0.0 <= self.random_eps <= 1.0:
      raise ValueError(f'random_eps must be in [0, 1], got {self.random_eps}')
    for value in (self.ddpg.actor_learning_rate,
                  self.ddpg.critic_learning_rate, self.sac.learning_rate,
                  self.bc.learning_rate):
      if not value > 0.0:
        raise ValueError(f'learning_rate must be > 0, got {value}')
    if self.ddpg.action_l2 < 0 or self.action_noise < 0:
      raise ValueError('action_l2 and action_noise must be >= 0')
    if self.ddpg.min_return > self.ddpg.clip_return:
      raise ValueError('need optimizer.ddpg.min_return <= clip_return')
    if self.sac.min_return > self.sac.clip_return:
      raise ValueError('need optimizer.sac.min_return <= clip_return')
    if self.bc.horizon < 0 or self.bc.updates_per_iteration < 0:
      raise ValueError('optimizer.bc.horizon and updates_per_iteration must '
                       'be >= 0 (0: the training loop\'s)')
    if self.bc.batch_size <= 0:
      raise ValueError('expert_batch must be > 0')


@dataclasses.dataclass(frozen=True)
class DemoSpec:
  """The demonstrations group (ch. 4.4-4.5): the maze planner's, or the
  robot tasks' scripted expert's; num_demos 0: plain HER."""

  num_demos: int = 0
  # Fig. 4.5's sub-optimal expert: Gaussian action noise and an
  # epsilon-greedy uniform action.
  noise: float = 0.0
  random_eps: float = 0.0
  # Fig. 4.5 as one vmapped program: one run per (noise, epsilon) pair of
  # these equal-length lists (`mjx_scales.sweep.over_values`), replacing
  # noise and random_eps; empty: one run.
  noise_sweep: tuple[float, ...] = ()
  random_eps_sweep: tuple[float, ...] = ()

  def validate(self) -> None:
    if self.num_demos < 0:
      raise ValueError('num_demos must be >= 0 and expert_batch > 0')
    if self.noise < 0 or not 0.0 <= self.random_eps <= 1.0:
      raise ValueError('need demo_noise >= 0 and demo_random_eps in [0, 1]')
    noise, eps = self.noise_sweep, self.random_eps_sweep
    if len(noise) != len(eps):
      raise ValueError('demo_noise_sweep and demo_random_eps_sweep need one '
                       f'entry per run, got {len(noise)} and {len(eps)}')
    if noise and not self.num_demos:
      raise ValueError('demo_noise_sweep needs demonstrations (num_demos > 0)')
    if any(n < 0 for n in noise) or not all(0.0 <= e <= 1.0 for e in eps):
      raise ValueError('need every demo_noise_sweep entry >= 0 and every '
                       'demo_random_eps_sweep entry in [0, 1]')
    if len(set(zip(noise, eps))) != len(noise):
      raise ValueError('the demo noise sweep repeats a (noise, epsilon) pair')


@dataclasses.dataclass(frozen=True)
class HERExperiment(configs.EnvGroup):
  """Goal reaching with hindsight replay (ch. 4.4-4.5): DDPG+HER, BC+HER,
  GAIL and goalGAIL, one config tree whose groups are the library's own
  configs (her_training.HERTrainingConfig, ddpg.DDPGConfig, sac.SACConfig,
  behavior_cloning.BCConfig, discriminator.DiscriminatorConfig)."""

  # The flat preset fields' names that are not a unique leaf name (train/
  # configs.py `short_forms`): old commands and old run folders read
  # through these, each setting every leaf the old field fed.
  SHORT_FORMS: ClassVar[dict[str, tuple[str, ...]]] = {
      'learning_rate': ('optimizer.ddpg.actor_learning_rate',
                        'optimizer.ddpg.critic_learning_rate',
                        'optimizer.sac.learning_rate',
                        'optimizer.bc.learning_rate'),
      'gamma': ('optimizer.ddpg.gamma', 'optimizer.sac.gamma'),
      'target_rate': ('optimizer.ddpg.target_rate',),
      'random_eps': ('optimizer.random_eps',),
      'hidden': ('networks.hidden',),
      'activation': ('networks.activation',),
      'horizon': ('training.horizon', 'optimizer.bc.horizon'),
      'batch_size': ('training.batch_size',),
      'expert_batch': ('training.expert_batch', 'optimizer.bc.batch_size'),
      'expert_relabel': ('training.expert_relabel',
                         'optimizer.bc.expert_relabel'),
      'eval_every': ('training.eval_every', 'optimizer.bc.eval_every'),
      'num_eval_goals': ('training.num_eval_goals',
                         'optimizer.bc.num_eval_goals'),
      'normalize_obs': ('training.normalize_observations',
                        'optimizer.bc.normalize_observations'),
      'demo_noise': ('demos.noise',),
      'demo_random_eps': ('demos.random_eps',),
      'demo_noise_sweep': ('demos.noise_sweep',),
      'demo_random_eps_sweep': ('demos.random_eps_sweep',),
      'discriminator_learning_rate': ('discriminator.learning_rate',),
      'state_only': ('discriminator.use_next_state',),
  }

  seed: int = 0
  iterations: int = 100
  env: GoalTaskSpec = dataclasses.field(default_factory=GoalTaskSpec)
  networks: HERNets = dataclasses.field(default_factory=HERNets)
  optimizer: OffPolicyLearners = dataclasses.field(
      default_factory=OffPolicyLearners)
  # One iteration is one HER epoch: `cycles` x (play num_envs episodes, take
  # updates_per_cycle gradient steps, move the targets); num_envs is
  # baselines' rollout_batch_size (docs/reference-facts.md is silent).
  # Horizon 0: the task's own episode length (four rooms: 300). Behavioural
  # cloning (Eq. 4.1): the thesis anneals its weight without giving a
  # schedule: x bc_anneal per iteration; q_filter (optimizer.ddpg) is Nair
  # et al.'s alternative. goalGAIL (Algorithm 7): reward (1 - w) r + w log D,
  # w = gail_weight (docs/reference-facts.md: log D with weight 0.1), x
  # gail_anneal per iteration.
  training: her_training.HERTrainingConfig = dataclasses.field(
      default_factory=lambda: her_training.HERTrainingConfig(horizon=0))
  demos: DemoSpec = dataclasses.field(default_factory=DemoSpec)
  # goalGAIL's discriminator (docs/reference-facts.md), used where
  # training.gail_weight > 0; use_next_state: (s, s', g), goalGAIL's
  # state-only discriminator; False: (s, a, g).
  discriminator: discriminator.DiscriminatorConfig = dataclasses.field(
      default_factory=discriminator.DiscriminatorConfig)

  def validate(self) -> None:
    self.env.validate()
    self.networks.validate()
    self.optimizer.validate()
    self.demos.validate()
    training, learner = self.training, self.optimizer.learner
    for name in ('iterations',):
      if getattr(self, name) <= 0:
        raise ValueError(f'{name} must be a positive integer, got '
                         f'{getattr(self, name)}')
    for name in ('num_envs', 'cycles', 'updates_per_cycle', 'batch_size',
                 'replay_episodes', 'eval_every', 'eval_episodes_per_goal'):
      if getattr(training, name) <= 0:
        raise ValueError(f'{name} must be a positive integer, got '
                         f'{getattr(training, name)}')
    if training.horizon < 0 or training.num_eval_goals < 0:
      raise ValueError('horizon and num_eval_goals must be >= 0 (0: the '
                       'task default)')
    if not 0.0 <= training.future_p <= 1.0:
      raise ValueError(f'future_p must be in [0, 1], got {training.future_p}')
    num_demos = self.demos.num_demos
    if training.expert_batch <= 0:
      raise ValueError('num_demos must be >= 0 and expert_batch > 0')
    if num_demos and learner == 'sac':
      raise ValueError('demonstrations train the DDPG learner only (or bc)')
    if learner == 'bc' and not num_demos:
      raise ValueError('learner bc clones demonstrations: pass num_demos > 0')
    if self.optimizer.ddpg.q_filter and not training.bc_weight:
      raise ValueError('q_filter filters behavioural cloning: set bc_weight')
    if training.bc_weight and not num_demos:
      raise ValueError('bc_weight needs demonstrations (num_demos > 0)')
    if training.bc_weight < 0 or not 0.0 < training.bc_anneal <= 1.0:
      raise ValueError('need bc_weight >= 0 and bc_anneal in (0, 1]')
    if (not 0.0 <= training.gail_weight <= 1.0
        or not 0.0 < training.gail_anneal <= 1.0):
      raise ValueError('need gail_weight in [0, 1] and gail_anneal in (0, 1]')
    if training.gail_weight and not num_demos:
      raise ValueError('gail_weight needs demonstrations (num_demos > 0)')
    if training.discriminator_updates <= 0 or (
        not self.discriminator.learning_rate > 0):
      raise ValueError('discriminator_updates and its learning rate must be '
                       'positive')


BASE = HERExperiment()


# Each method once: (preset prefix, spec, thesis section, description), the
# description naming the task after a comma. 20 demonstrations for every
# task: "All the results use 20 demonstrations reaching uniformly sampled
# goals" (ch. 4.5).
_DEMOS = 20
# Pure BC: 10 iterations of 50 x 200 Adam steps on every task (the robot
# tasks' 40 updates per cycle are DDPG's).
_BC = dict(learner='bc', num_demos=_DEMOS, iterations=10,
           updates_per_cycle=200)
# Fig. 4.5's sub-optimal experts: Gaussian noise sigma on the action and an
# epsilon-greedy uniform action, together.
_NOISE_LEVELS = dict(demo_noise_sweep=(0.0, 0.25, 0.5, 1.0),
                     demo_random_eps_sweep=(0.0, 0.1, 0.2, 0.3))
METHODS = (
    # Fig. 4.3's 'her' curve.
    ('her', {}, 'ch. 4.5 Fig. 4.3 (HER)',
     'DDPG+HER (the goalGAIL baseline)'),
    # Fig. 4.4's BC + HER with expert relabelling.
    ('bc_her', dict(num_demos=_DEMOS, bc_weight=1.0, bc_anneal=0.95),
     'ch. 4.4-4.5 Eq. 4.1, Fig. 4.4',
     f'DDPG+HER with behavioural cloning on {_DEMOS} relabelled demos'),
    # ch. 4.4's other way to let the agent outgrow the expert: a constant
    # BC weight behind Nair et al.'s Q-filter instead of annealing.
    ('bc_her_q_filter', dict(num_demos=_DEMOS, bc_weight=1.0, q_filter=True),
     'ch. 4.4 (BC with a Q-filter, Nair et al.)',
     f'DDPG+HER with Q-filtered behavioural cloning on {_DEMOS} relabelled '
     'demos'),
    # Fig. 4.1 and Fig. 4.4's dotted line: pure BC on the same
    # demonstrations, with expert relabelling (bottom row) and without (top
    # row); no env steps, 10 x 10k Adam steps.
    ('bc', _BC,
     'ch. 4.4-4.5 Eq. 4.1, Figs. 4.1 and 4.4 (BC)',
     f'pure behavioural cloning on {_DEMOS} relabelled demos'),
    ('bc_no_relabel', dict(_BC, expert_relabel=False),
     'ch. 4.4 Figs. 4.1 (top row) and 4.4 (BC without relabelling)',
     f'pure behavioural cloning on {_DEMOS} demos, no expert relabelling'),
    # Fig. 4.3: goalGAIL ('gail_her': HER relabelling for the policy plus
    # 0.1 log D) and GAIL alone ('gail': goal reward weight 0, no
    # relabelling for the policy), both on relabelled demos.
    ('goalgail', dict(num_demos=_DEMOS, gail_weight=0.1, gail_anneal=0.95),
     'ch. 4.4-4.5 Algorithm 7, Fig. 4.3',
     'goalGAIL: HER + state-only discriminator reward'),
    ('gail', dict(num_demos=_DEMOS, gail_weight=1.0, future_p=0.0),
     'ch. 4.5 Fig. 4.3 (GAIL)',
     'goal-conditioned GAIL without hindsight for the policy'),
    # Fig. 4.4's ablation of expert relabelling on BC+HER and goalGAIL.
    ('bc_her_no_relabel', dict(num_demos=_DEMOS, bc_weight=1.0,
                               bc_anneal=0.95, expert_relabel=False),
     'ch. 4.4-4.5 Fig. 4.4 (BC+HER without relabelling)',
     f'DDPG+HER with behavioural cloning on {_DEMOS} demos, no expert '
     'relabelling'),
    ('goalgail_no_relabel', dict(num_demos=_DEMOS, gail_weight=0.1,
                                 gail_anneal=0.95, expert_relabel=False),
     'ch. 4.4-4.5 Fig. 4.4 (goalGAIL without relabelling)',
     'goalGAIL on demos without expert relabelling'),
    # Fig. 4.5: goalGAIL and BC from sub-optimal experts, every level in one
    # program. The thesis names the corruption (epsilon-greedy plus
    # Gaussian noise) but not its levels: these four are ours.
    ('goalgail_noisy_expert', dict(num_demos=_DEMOS, gail_weight=0.1,
                                   gail_anneal=0.95, **_NOISE_LEVELS),
     'ch. 4.5 Fig. 4.5 (goalGAIL)',
     'goalGAIL from experts with noise 0-1 and epsilon 0-0.3'),
    ('bc_noisy_expert', dict(_BC, **_NOISE_LEVELS),
     'ch. 4.5 Fig. 4.5 (BC)',
     'pure behavioural cloning from experts with noise 0-1 and epsilon '
     '0-0.3'),
)

# The tasks of Fig. 4.2: (preset suffix, the task's settings, figure panel,
# the description's task). The thesis gives no learner values for any of
# them (ch. 4.5 names the tasks, 20 demos and 5 seeds); where they differ
# from the base config's four-rooms values, the comment says whose they are.
# Horizons are the tasks' own episode lengths (envs/block_pusher.py,
# envs/fetch.py: 100, 100 and 150 steps).
# The original code's Fetch Pick & Place runs (docs/reference-facts.md)
# take 40 gradient steps and 20 discriminator batches per cycle; we use
# them for the block pusher and Stack Two too, whose settings our reference
# lacks. The replay holds baselines' 1e6 transitions. Iterations: the
# thesis's text gives none (Fig. 4.3's axes are not in it); the original
# Fetch Pick & Place logs reach a goalGAIL success of 1.0 by iteration 81
# and 176 (two seeds) and HER 0.61 at 200, so 200 covers that figure; the
# block pusher takes the same; Stack Two, a two-block sequence, the 1000
# outer iterations those Pick & Place runs were configured for.
_ROBOT = dict(updates_per_cycle=40, discriminator_updates=20)
TASKS = (
    ('four_rooms', {}, 'a', 'four rooms'),
    ('block_pusher', dict(task='block_pusher', iterations=200,
                          replay_episodes=10_000, **_ROBOT),
     'b', 'block pusher'),
    ('fetch_pick_place', dict(task='fetch_pick_place', iterations=200,
                              replay_episodes=10_000, **_ROBOT),
     'c', 'Fetch Pick & Place'),
    ('fetch_stack_two', dict(task='fetch_stack_two', iterations=1000,
                             replay_episodes=6_667, **_ROBOT),
     'd', 'Fetch Stack Two'),
)
# The four rooms alone has the Q-filter variant (ch. 4.4 shows no curve of
# it).
_FOUR_ROOMS_ONLY = ('bc_her_q_filter',)


def _panel(ref: str, panel: str) -> str:
  """'Fig. 4.3' -> 'Fig. 4.3b', the task's panel of Figs. 4.2-4.5; Fig. 4.1
  shows the four rooms only."""
  if panel != 'a':
    ref = re.sub(r'Figs\. 4\.1 (\(top row\) )?and ', 'Fig. ', ref)
  return re.sub(r'(Figs?\. (?:[^,]*? and )?4\.[2-5])(?![0-9a-z])',
                rf'\g<1>{panel}', ref)


def presets() -> dict[str, registry.Preset]:
  """{name: Preset}, METHODS x TASKS, each citing its figure panel."""
  out = {}
  for suffix, task_spec, panel, task_name in TASKS:
    for prefix, spec, ref, what in METHODS:
      if prefix in _FOUR_ROOMS_ONLY and suffix != 'four_rooms':
        continue
      out[f'{prefix}_{suffix}'] = registry.Preset(
          configs.replace_keys(BASE, dict(task_spec, **spec)),
          _panel(ref, panel), f'{what}, {task_name}')
  return out


def _gamma(gamma: float, horizon: int) -> float:
  """A learner's discount: 0 picks 1 - 1/horizon."""
  return gamma or 1.0 - 1.0 / horizon


def training_config(config: HERExperiment,
                    horizon: int) -> her_training.HERTrainingConfig:
  """The HER loop's config with the horizon resolved to `horizon`."""
  return dataclasses.replace(config.training, horizon=horizon)


def bc_config(config: HERExperiment,
              horizon: int) -> behavior_cloning.BCConfig:
  """Pure cloning's config with its 0s resolved: the training horizon and
  HER's epoch in gradient steps."""
  bc = config.optimizer.bc
  training = config.training
  return dataclasses.replace(
      bc, horizon=bc.horizon or horizon,
      updates_per_iteration=(bc.updates_per_iteration or
                             training.cycles * training.updates_per_cycle))


def discriminator_config(config: HERExperiment):
  """goalGAIL's discriminator config, or None where no GAIL reward is
  used."""
  if not config.training.gail_weight:
    return None
  return config.discriminator


def make_demo_maker(config: HERExperiment, env):
  """key -> the expert's demonstrations of uniform feasible goals, each
  given the task's whole episode length."""
  spec = config.demos
  if not spec.num_demos:
    return None
  expert = experts.expert_for(env)
  policy = demos.expert_policy(expert.act_on_obs, spec.noise,
                               spec.random_eps)

  def make(key):
    goal_key, run_key = jax.random.split(key)
    goals = env.sample_goals(goal_key, spec.num_demos)
    return demos.collect(env, policy, goals, run_key,
                         env.config.episode_length)[0]

  return make


def make_learner(config: HERExperiment, obs_size: int, action_size: int,
                 horizon: int) -> her_training.OffPolicyLearner:
  """The DDPG or SAC learner `optimizer.learner` names, its 0s resolved."""
  opt, nets_config = config.optimizer, config.networks
  hidden, act = nets_config.hidden, nets_config.activation
  critic = networks.q_network(obs_size, action_size, hidden, act)
  if opt.learner == 'sac':
    nets = sac.SACNets(sac.tanh_gaussian_policy(
        obs_size, action_size, hidden, act), critic)
    return her_training.sac_learner(nets, dataclasses.replace(
        opt.sac, gamma=_gamma(opt.sac.gamma, horizon),
        target_rate=(opt.sac.target_rate or opt.ddpg.target_rate /
                     config.training.updates_per_cycle)),
                                    obs_size, action_size)
  gamma = _gamma(opt.ddpg.gamma, horizon)
  disc = discriminator_config(config)
  # log D (floored) lowers the least return a policy can get.
  min_return = opt.ddpg.min_return + (
      disc.min_log_d * config.training.gail_weight / (1.0 - gamma)
      if disc is not None else 0.0)
  nets = ddpg.DDPGNets(networks.deterministic_policy(
      obs_size, action_size, hidden, act), critic)
  return her_training.ddpg_learner(
      nets, dataclasses.replace(opt.ddpg, gamma=gamma, min_return=min_return),
      obs_size, opt.action_noise, opt.random_eps)


def noise_sweep_labels(config: HERExperiment) -> tuple[str, ...]:
  """One label per run of a demo noise sweep, as its metrics are named
  (`coverage/noise=0.5,eps=0.2`)."""
  return tuple(f'noise={n:g},eps={e:g}' for n, e in zip(
      config.demos.noise_sweep, config.demos.random_eps_sweep))


def build_experiment(config: HERExperiment, name: str = '') -> Experiment:
  config.validate()
  env = config.env.make()
  training = trainer_lib.resolve_horizon(config.training, env)
  horizon = training.horizon
  obs_size, action_size = env.observation_size, env.action_size
  learner_name = config.optimizer.learner
  acting = None
  learner = (make_learner(config, obs_size, action_size, horizon)
             if learner_name != 'bc' else None)

  def make_trainer(demo_config: HERExperiment):
    if learner_name == 'bc':
      return behavior_cloning.make_bc_trainer(
          env, networks.deterministic_policy(obs_size, action_size,
                                             config.networks.hidden,
                                             config.networks.activation),
          bc_config(config, horizon), make_demo_maker(demo_config, env))
    return her_training.make_her_trainer(
        env, learner, training, make_demo_maker(demo_config, env),
        discriminator_config(config))

  sweep_spec = config.demos
  if sweep_spec.noise_sweep:
    # Each level's demonstrations are drawn inside the one program.
    labels = noise_sweep_labels(config)
    trainer = sweep.over_values(
        lambda v: make_trainer(dataclasses.replace(
            config, demos=dataclasses.replace(sweep_spec, noise=v[0],
                                              random_eps=v[1]))),
        jp.asarray(list(zip(sweep_spec.noise_sweep,
                            sweep_spec.random_eps_sweep)), jp.float32),
        labels)
    return Experiment(
        name=name or type(config).__name__, config=config,
        trainer=trainer, num_iterations=config.iterations,
        plot=lambda out, history, arrays: learning_curve.plot_lines(
            os.path.join(out, 'coverage_by_expert_noise.png'), history,
            [f'coverage/{label}' for label in labels], labels, 'coverage'))
  trainer = make_trainer(config)
  num_eval_goals = training.num_eval_goals
  if learner is not None:
    goals = her_training.test_goals(env, num_eval_goals)
    acting = Acting(
        env=env, policy=lambda d: learner.greedy if d else learner.explore,
        params=lambda state, num: state.params,
        test_tasks=lambda key, num: env.make_tasks(key, cycled(goals, num)),
        horizon=horizon)
  return Experiment(
      name=name or type(config).__name__, config=config, trainer=trainer,
      num_iterations=config.iterations,
      plot=goal_plots.goal_plotter(env, her_training.test_goals(
          env, num_eval_goals)),
      acting=acting)


FAMILY = registry.Family(base=HERExperiment, build=build_experiment,
                         presets=presets())
