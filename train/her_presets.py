"""Hindsight-replay presets: DDPG+HER, BC+HER and goalGAIL (thesis ch. 4.4-4.5).

HER is the baseline every goalGAIL curve of Fig. 4.3 is measured against,
and the learner goalGAIL adds its demonstrations to: behavioural cloning
(Eq. 4.1), expert relabelling and a goal-conditioned discriminator
(Algorithm 7). The values are
goalGAIL's DDPG+HER settings (docs/reference-facts.md, goalGAIL); where
that is silent the comment says whose default is used.
"""

from __future__ import annotations

import dataclasses
import os
import re
from typing import ClassVar

import jax
import jax.numpy as jp

import envs
from envs import c_physics
from envs import experts
from mjx_scales import behavior_cloning, ddpg, demos, discriminator
from mjx_scales import her_training, networks
from mjx_scales import sac, sweep
from train import goal_plots, learning_curve, registry
from train.experiment import Acting, Experiment, cycled


# 'bc': pure behavioural cloning on the demonstrations, no RL and no env
# steps but the evaluation's (Figs. 4.1, 4.4's dotted line).
LEARNERS = ('ddpg', 'sac', 'bc')


@dataclasses.dataclass(frozen=True)
class HERGoalReach:
  """Goal reaching with DDPG and hindsight replay ('her' mode, ch. 4.5)."""

  thesis_ref: ClassVar[str] = 'ch. 4.4-4.5, Algorithm 7 without demonstrations'
  description: ClassVar[str] = 'DDPG+HER'
  # Relabelling recomputes Eq. 3.1's indicator, so no other reward applies.
  reward: ClassVar[str] = 'indicator'

  task: str = 'point_four_rooms'
  # 'ddpg' (goalGAIL's learner), 'sac' (GUAPO's; the action_l2,
  # action_noise and random_eps fields are DDPG's only) or 'bc' (pure
  # cloning: cycles x updates_per_cycle steps of Eq. 4.1 per iteration on
  # expert batches of expert_batch).
  learner: str = 'ddpg'
  seed: int = 0
  # Who steps the physics: 'mjx', 'c' (MuJoCo C, envs/c_physics.py) or
  # 'auto', which the run resolves to 'c' on a CPU host, else 'mjx'.
  physics: str = 'auto'
  iterations: int = 100
  # One iteration is one HER epoch: `cycles` x (play num_envs episodes, take
  # updates_per_cycle gradient steps, move the targets).
  # baselines' rollout_batch_size (docs/reference-facts.md is silent).
  num_envs: int = 2
  horizon: int = 0  # 0: the task's own episode length (four rooms: 300).
  cycles: int = 50
  updates_per_cycle: int = 200  # the maze's n_batches.
  batch_size: int = 256
  replay_episodes: int = 3333  # 1e6 transitions at T = 300.
  future_p: float = 0.8  # 'future' with replay_k 4.
  hidden: tuple[int, ...] = (256, 256)
  activation: str = 'relu'
  # docs/reference-facts.md gives lr 1e-4 and gamma 1 - 1/300 (0 here picks
  # 1 - 1/horizon). Our episodes end at the goal, so a return is gamma^k
  # and at 1 - 1/300 a step of delay moves it by 0.3%: measured in the four
  # rooms at iteration 10 (seed 0, CPU, 2026-12-18, docs/experiment_log.md),
  # HER / BC+HER / goalGAIL read 0.06 / 0.42 / 0.27 with those values and
  # 0.38 / 0.65 / 0.65 with gamma 0.98 and baselines' lr 1e-3.
  learning_rate: float = 1e-3
  gamma: float = 0.98
  target_rate: float = 0.05  # polyak 0.95.
  # baselines weighs the squared action by 1 against returns of up to
  # 1 / (1 - gamma) = 300 in the four rooms; Eq. 3.1's episodic returns
  # are at most 1.
  action_l2: float = 1.0 / 300.0
  action_noise: float = 0.15
  # baselines' default (docs/reference-facts.md is silent).
  random_eps: float = 0.3
  eval_every: int = 1
  num_eval_goals: int = 256
  normalize_obs: bool = True
  # Demonstrations (ch. 4.4-4.5) from the maze planner; 0: plain HER.
  num_demos: int = 0
  # Fig. 4.5's sub-optimal expert: Gaussian action noise and an
  # epsilon-greedy uniform action.
  demo_noise: float = 0.0
  demo_random_eps: float = 0.0
  # Fig. 4.5 as one vmapped program: one run per (noise, epsilon) pair of
  # these equal-length lists (`mjx_scales.sweep.over_values`), replacing
  # demo_noise and demo_random_eps; empty: one run.
  demo_noise_sweep: tuple[float, ...] = ()
  demo_random_eps_sweep: tuple[float, ...] = ()
  # Behavioural cloning (Eq. 4.1) on the demonstrations; the thesis anneals
  # its weight without giving a schedule: x bc_anneal per iteration.
  bc_weight: float = 0.0
  bc_anneal: float = 1.0
  expert_batch: int = 96  # docs/reference-facts.md.
  expert_relabel: bool = True
  # Nair et al.'s Q-filter on the BC term (ch. 4.4's alternative to
  # annealing): clone only expert actions the critic rates above the actor's.
  q_filter: bool = False
  # goalGAIL (Algorithm 7): reward (1 - w) r + w log D, w = gail_weight
  # (docs/reference-facts.md: log D with weight 0.1), x gail_anneal per
  # iteration.
  gail_weight: float = 0.0
  gail_anneal: float = 1.0
  discriminator_updates: int = 100  # the maze's discriminator batches.
  discriminator_learning_rate: float = 1e-4
  # (s, s', g), goalGAIL's state-only discriminator; False: (s, a, g).
  state_only: bool = True

  def validate(self) -> None:
    if self.task not in envs.ALL_ENVS:
      raise ValueError(f'unknown task {self.task!r}; choose from '
                       f'{", ".join(envs.ALL_ENVS)}')
    c_physics.check(self.physics)
    if self.learner not in LEARNERS:
      raise ValueError(f'unknown learner {self.learner!r}; choose from '
                       f'{", ".join(LEARNERS)}')
    for name in ('iterations', 'num_envs', 'cycles', 'updates_per_cycle',
                 'batch_size', 'replay_episodes', 'eval_every'):
      if getattr(self, name) <= 0:
        raise ValueError(f'{name} must be a positive integer, got '
                         f'{getattr(self, name)}')
    if self.horizon < 0 or self.num_eval_goals < 0:
      raise ValueError('horizon and num_eval_goals must be >= 0 (0: the '
                       'task default)')
    if not self.hidden or any(w <= 0 for w in self.hidden):
      raise ValueError(f'hidden must be positive widths, got {self.hidden}')
    if self.activation not in ('tanh', 'relu', 'swish'):
      raise ValueError(f'unknown activation {self.activation!r}')
    if not 0.0 <= self.gamma < 1.0:
      raise ValueError(f'gamma must be in [0, 1) (0: 1 - 1/horizon), got '
                       f'{self.gamma}')
    if not 0.0 < self.target_rate <= 1.0:
      raise ValueError(f'target_rate must be in (0, 1], got '
                       f'{self.target_rate}')
    for name in ('future_p', 'random_eps'):
      if not 0.0 <= getattr(self, name) <= 1.0:
        raise ValueError(f'{name} must be in [0, 1], got '
                         f'{getattr(self, name)}')
    if not self.learning_rate > 0.0:
      raise ValueError(f'learning_rate must be > 0, got '
                       f'{self.learning_rate}')
    if self.action_l2 < 0 or self.action_noise < 0:
      raise ValueError('action_l2 and action_noise must be >= 0')
    if self.num_demos < 0 or self.expert_batch <= 0:
      raise ValueError('num_demos must be >= 0 and expert_batch > 0')
    if self.num_demos and self.learner == 'sac':
      raise ValueError('demonstrations train the DDPG learner only (or bc)')
    if self.learner == 'bc' and not self.num_demos:
      raise ValueError('learner bc clones demonstrations: pass num_demos > 0')
    if self.q_filter and not self.bc_weight:
      raise ValueError('q_filter filters behavioural cloning: set bc_weight')
    if self.bc_weight and not self.num_demos:
      raise ValueError('bc_weight needs demonstrations (num_demos > 0)')
    if self.bc_weight < 0 or not 0.0 < self.bc_anneal <= 1.0:
      raise ValueError('need bc_weight >= 0 and bc_anneal in (0, 1]')
    if not 0.0 <= self.gail_weight <= 1.0 or not 0.0 < self.gail_anneal <= 1.0:
      raise ValueError('need gail_weight in [0, 1] and gail_anneal in (0, 1]')
    if self.gail_weight and not self.num_demos:
      raise ValueError('gail_weight needs demonstrations (num_demos > 0)')
    if self.discriminator_updates <= 0 or (
        not self.discriminator_learning_rate > 0):
      raise ValueError('discriminator_updates and its learning rate must be '
                       'positive')
    if self.demo_noise < 0 or not 0.0 <= self.demo_random_eps <= 1.0:
      raise ValueError('need demo_noise >= 0 and demo_random_eps in [0, 1]')
    noise, eps = self.demo_noise_sweep, self.demo_random_eps_sweep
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
# from HERGoalReach's four-rooms values, the comment says whose they are.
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


def presets(derive) -> dict[str, type]:
  """The presets, METHODS x TASKS, each `derive(base, name, spec, ref,
  what)` (`train.registry.derive_preset`)."""
  out = {}
  for suffix, task_spec, panel, task_name in TASKS:
    for prefix, spec, ref, what in METHODS:
      if prefix in _FOUR_ROOMS_ONLY and suffix != 'four_rooms':
        continue
      name = f'{prefix}_{suffix}'
      out[name] = derive(HERGoalReach, name, dict(task_spec, **spec),
                         _panel(ref, panel), f'{what}, {task_name}')
  return out


def training_config(config: HERGoalReach,
                    horizon: int) -> her_training.HERTrainingConfig:
  return her_training.HERTrainingConfig(
      num_envs=config.num_envs, horizon=horizon, cycles=config.cycles,
      updates_per_cycle=config.updates_per_cycle,
      batch_size=config.batch_size, replay_episodes=config.replay_episodes,
      future_p=config.future_p, eval_every=config.eval_every,
      num_eval_goals=config.num_eval_goals,
      normalize_observations=config.normalize_obs,
      bc_weight=config.bc_weight, bc_anneal=config.bc_anneal,
      expert_batch=config.expert_batch, expert_relabel=config.expert_relabel,
      gail_weight=config.gail_weight, gail_anneal=config.gail_anneal,
      discriminator_updates=config.discriminator_updates)


def bc_config(config: HERGoalReach,
              horizon: int) -> behavior_cloning.BCConfig:
  return behavior_cloning.BCConfig(
      horizon=horizon,
      updates_per_iteration=config.cycles * config.updates_per_cycle,
      batch_size=config.expert_batch, learning_rate=config.learning_rate,
      expert_relabel=config.expert_relabel, eval_every=config.eval_every,
      num_eval_goals=config.num_eval_goals,
      normalize_observations=config.normalize_obs)


def discriminator_config(config: HERGoalReach):
  if not config.gail_weight:
    return None
  return discriminator.DiscriminatorConfig(
      learning_rate=config.discriminator_learning_rate,
      use_next_state=config.state_only)


def make_demo_maker(config: HERGoalReach, env):
  """key -> the expert's demonstrations of uniform feasible goals, each
  given the task's whole episode length."""
  if not config.num_demos:
    return None
  expert = experts.expert_for(env)
  policy = demos.expert_policy(expert.act_on_obs, config.demo_noise,
                               config.demo_random_eps)

  def make(key):
    goal_key, run_key = jax.random.split(key)
    goals = env.sample_goals(goal_key, config.num_demos)
    return demos.collect(env, policy, goals, run_key,
                         env.config.episode_length)[0]

  return make


def make_learner(config: HERGoalReach, obs_size: int, action_size: int,
                 horizon: int) -> her_training.OffPolicyLearner:
  gamma = config.gamma or 1.0 - 1.0 / horizon
  disc = discriminator_config(config)
  # log D (floored) lowers the least return a policy can get.
  min_return = (disc.min_log_d * config.gail_weight / (1.0 - gamma)
                if disc is not None else 0.0)
  critic = networks.q_network(obs_size, action_size, config.hidden,
                              config.activation)
  if config.learner == 'sac':
    nets = sac.SACNets(sac.tanh_gaussian_policy(
        obs_size, action_size, config.hidden, config.activation), critic)
    # SAC moves its targets every update: polyak per cycle spread over the
    # cycle's updates.
    return her_training.sac_learner(nets, sac.SACConfig(
        learning_rate=config.learning_rate, gamma=gamma,
        target_rate=config.target_rate / config.updates_per_cycle),
                                    obs_size, action_size)
  nets = ddpg.DDPGNets(networks.deterministic_policy(
      obs_size, action_size, config.hidden, config.activation), critic)
  return her_training.ddpg_learner(
      nets, ddpg.DDPGConfig(
          actor_learning_rate=config.learning_rate,
          critic_learning_rate=config.learning_rate, gamma=gamma,
          target_rate=config.target_rate, action_l2=config.action_l2,
          min_return=min_return, q_filter=config.q_filter),
      obs_size, config.action_noise, config.random_eps)


def noise_sweep_labels(config: HERGoalReach) -> tuple[str, ...]:
  """One label per run of a demo noise sweep, as its metrics are named
  (`coverage/noise=0.5,eps=0.2`)."""
  return tuple(f'noise={n:g},eps={e:g}' for n, e in zip(
      config.demo_noise_sweep, config.demo_random_eps_sweep))


def build_experiment(config: HERGoalReach, name: str = '') -> Experiment:
  config.validate()
  env = envs.make(config.task, reward=config.reward, physics=config.physics)
  horizon = config.horizon or env.config.episode_length
  obs_size, action_size = env.observation_size, env.action_size
  acting = None
  learner = (make_learner(config, obs_size, action_size, horizon)
             if config.learner != 'bc' else None)

  def make_trainer(demo_config: HERGoalReach):
    if config.learner == 'bc':
      return behavior_cloning.make_bc_trainer(
          env, networks.deterministic_policy(obs_size, action_size,
                                             config.hidden,
                                             config.activation),
          bc_config(config, horizon), make_demo_maker(demo_config, env))
    return her_training.make_her_trainer(
        env, learner, training_config(config, horizon),
        make_demo_maker(demo_config, env), discriminator_config(config))

  if config.demo_noise_sweep:
    # Each level's demonstrations are drawn inside the one program.
    labels = noise_sweep_labels(config)
    trainer = sweep.over_values(
        lambda v: make_trainer(dataclasses.replace(
            config, demo_noise=v[0], demo_random_eps=v[1])),
        jp.asarray(list(zip(config.demo_noise_sweep,
                            config.demo_random_eps_sweep)), jp.float32),
        labels)
    return Experiment(
        name=name or config.__class__.__name__, config=config,
        trainer=trainer, num_iterations=config.iterations,
        plot=lambda out, history, arrays: learning_curve.plot_lines(
            os.path.join(out, 'coverage_by_expert_noise.png'), history,
            [f'coverage/{label}' for label in labels], labels, 'coverage'))
  trainer = make_trainer(config)
  if learner is not None:
    goals = her_training.test_goals(env, config.num_eval_goals)
    acting = Acting(
        env=env, policy=lambda d: learner.greedy if d else learner.explore,
        params=lambda state, num: state.params,
        test_tasks=lambda key, num: env.make_tasks(key, cycled(goals, num)),
        horizon=horizon)
  return Experiment(
      name=name or config.__class__.__name__, config=config, trainer=trainer,
      num_iterations=config.iterations,
      plot=goal_plots.goal_plotter(env, her_training.test_goals(
          env, config.num_eval_goals)),
      acting=acting)


FAMILY = registry.Family(base=HERGoalReach, build=build_experiment,
                         presets=presets(registry.derive_preset))
