"""Goal-reaching presets: the point-mass quick start and the Goal GAN
experiments of ch. 3.3-3.5, each citing the thesis section it reproduces.

A preset is a named instance of one config tree, `GoalExperiment`, whose
groups are the library's own configs (env, networks, optimizer.trpo /
optimizer.ppo, curriculum,
training: curriculum_training.CurriculumTrainingConfig);
command-line overrides set leaves by dotted path or short form
(`--training.num_envs 128`, `--num_envs 128`). `build_experiment(config)`
turns one into the launcher's `Experiment`, passing the library configs
through as they are. The groups and the helpers below are shared with the
reverse-curriculum presets (train/presets/start.py); train/presets/__init__.py
gathers every family into the registry.
"""

import dataclasses
from typing import ClassVar

import numpy as np

import envs
from envs import c_physics
from mjx_scales import agent, curriculum_training, networks, ppo, task_spaces
from mjx_scales import curricula
from mjx_scales import trainer as trainer_lib
from train import configs, registry
from train.experiment import Acting, Experiment, cycled
from train.plots import goal_plots
from train.presets import on_policy

# 'uniform_feasible' samples the feasible goals directly (a sanity baseline,
# not in the thesis); the rest are ch. 3.5 / A.3's methods.
CURRICULA = ('uniform_feasible', 'uniform', 'goal_gan', 'gan_fit_all',
             'learning_progress', 'rejection', 'sagg_riac', 'self_play')


@dataclasses.dataclass(frozen=True)
class TaskSpec:
  """The env group: which task, its reward, and who steps its physics."""

  task: str = 'point_2d'
  reward: str = 'indicator'
  # Who steps the physics: 'mjx', 'c' (MuJoCo C, envs/c_physics.py) or
  # 'auto', which the run resolves to 'c' on a CPU host, else 'mjx'.
  physics: str = 'auto'

  def validate(self) -> None:
    _check_choice('task', self.task, envs.ALL_ENVS)
    _check_choice('reward', self.reward, ('indicator', 'l2', 'indicator_l2'))
    c_physics.check(self.physics)

  def make(self):
    return envs.make(self.task, physics=self.physics, reward=self.reward)


@dataclasses.dataclass(frozen=True)
class GoalCurriculum:
  """The curriculum group of the goal presets (ch. 3.4-3.5, A.3)."""

  # 'uniform_feasible' samples the feasible goals directly (a sanity
  # baseline, not in the thesis); the rest are ch. 3.5 / A.3's methods.
  method: str = 'uniform_feasible'
  num_goals: int = 300  # A.3: 200 generated + 100 replayed.
  # Goal GAN (ch. 3.4, A.3).
  num_new_goals: int = 200  # generated; num_goals - num_new_goals replayed.
  goal_noise: float = 1.0  # A.3: unit-variance noise on generated goals.
  gan_iterations: int = 200  # A.3.
  gan_pretrain_iterations: int = 500
  gan_generator_target: float = 0.0  # c of Eq. 3.5 (a = -1, b = 1).
  replay_eps: float = 0.0  # 0: the task's success radius (A.3).
  # Which trained goals join the replay (curricula.goal_gan): 'not_low'
  # (R >= R_min, A.3's "not the low-reward ones"), 'goid' or 'all'.
  replay_filter: str = 'not_low'
  # Good / GOID bounds on the success rate (ch. 3.4, 3.6: 0.1 and 0.9).
  r_min: float = 0.1
  r_max: float = 0.9
  # Asymmetric self-play: Alice's step budget (the thesis gives none; the
  # task's horizon halved leaves Bob room to be slower than her).
  alice_horizon: int = 200

  def validate(self) -> None:
    _check_positive('alice_horizon', self.alice_horizon)
    _check_choice('curriculum', self.method, CURRICULA)
    _check_positive('num_goals', self.num_goals)
    if not 0 < self.num_new_goals <= self.num_goals:
      raise ValueError('num_new_goals must be in 1..num_goals')
    if self.goal_noise < 0 or self.replay_eps < 0:
      raise ValueError('goal_noise and replay_eps must be >= 0')
    _check_positive('gan_iterations', self.gan_iterations)
    _check_choice('replay_filter', self.replay_filter,
                  curricula.REPLAY_FILTERS)
    _check_bounds(self.r_min, self.r_max)

  def build(self, env, horizon: int):
    """The curriculum for `env`, whose episodes last `horizon` steps."""
    return make_curriculum(self, env, horizon)


# What the curriculum's update and propose were fed, which run folders
# before the typed feedback struct (curricula.Feedback) saved.
RETIRED_TRAINING_FIELDS = ('training.update_inputs', 'training.propose_inputs')


@dataclasses.dataclass(frozen=True)
class GoalExperiment(configs.EnvGroup):
  """Goal-conditioned reaching with a sparse indicator reward (ch. 3.3),
  goals from a curriculum (ch. 3.4-3.5): one config tree whose groups are
  the library's own configs, passed to it as they are."""

  # The flat preset fields' names whose leaf name differs (train/configs.py
  # `short_forms`): old commands and old run folders read through these.
  SHORT_FORMS: ClassVar[dict[str, tuple[str, ...]]] = {
      'curriculum': ('curriculum.method',),
      'normalize_obs': ('training.normalize_observations',),
      **on_policy.OPTIMIZER_SHORT_FORMS}
  RETIRED: ClassVar[tuple[str, ...]] = RETIRED_TRAINING_FIELDS

  seed: int = 0
  iterations: int = 40
  env: TaskSpec = dataclasses.field(default_factory=TaskSpec)
  networks: on_policy.ActorCriticNets = dataclasses.field(
      default_factory=on_policy.ActorCriticNets)
  # PPO: without the entropy bonus PPO shrinks its std before the sparse
  # reward is found and stalls near 0.3 coverage (measured on point_2d).
  optimizer: on_policy.OnPolicyOptimizer = dataclasses.field(
      default_factory=lambda: on_policy.OnPolicyOptimizer(
          ppo=ppo.PPOConfig(learning_rate=1e-3, entropy_coef=0.005)))
  curriculum: GoalCurriculum = dataclasses.field(
      default_factory=GoalCurriculum)
  # Rollouts: episodes per policy iteration and policy iterations per outer
  # iteration (A.3: 5). 64 episodes x 400 steps is close to rllab's 20k
  # batch. Horizon 0: the task's own episode length.
  training: curriculum_training.CurriculumTrainingConfig = dataclasses.field(
      default_factory=lambda: curriculum_training.CurriculumTrainingConfig(
          horizon=0, gamma=0.99, gae_lambda=0.95))

  def validate(self) -> None:
    _check_positive('iterations', self.iterations)
    self.env.validate()
    self.networks.validate()
    self.optimizer.validate()
    self.training.validate()
    self.curriculum.validate()
    check_batch(self, self.curriculum.num_goals, 'num_goals')


def check_batch(config, points: int, what: str) -> None:
  """The checks that tie the rollouts to the optimiser and curriculum."""
  training = config.training
  if config.optimizer.ppo.num_minibatches > training.num_envs * max(
      training.horizon, 1):
    raise ValueError('ppo_minibatches exceeds the samples per iteration')
  if training.num_envs * training.policy_iterations < points:
    raise ValueError(
        f'num_envs * policy_iterations = {training.num_envs} * '
        f'{training.policy_iterations} must be >= {what} = {points} so that '
        f'every {"proposed goal" if what == "num_goals" else "start"} gets '
        'an episode')


def _check_bounds(r_min, r_max):
  if not 0.0 <= r_min < r_max <= 1.0:
    raise ValueError(f'need 0 <= r_min < r_max <= 1, got {r_min}, {r_max}')


BASE = GoalExperiment()
# The point-mass quick start. PPO: seed 0 reached 0.98 at 40 on one CPU kind
# and 0.58 at 40 (0.90 at 50, 1.0 at 60) on another, whose float rounding
# differs; seeds 1-3 there reached 1.0 by 30. 60 leaves margin on both.
_QUICK_START = {
    'point_ppo': registry.Preset(
        configs.replace_keys(BASE, dict(algo='ppo', iterations=60)),
        'ch. 3.3 (Eq. 3.3 coverage), A.3 point mass',
        'PPO, 2-D point mass, goals uniform over the feasible strip: the '
        'quick-start run'),
    'point_trpo': registry.Preset(
        configs.replace_keys(BASE, dict(algo='trpo')),
        'ch. 3.3-3.4 (TRPO+GAE), A.3 point mass',
        'TRPO (KL 0.01, CG, line search), 2-D point mass, goals uniform over '
        'the feasible strip'),
}


# Goal GAN experiments of ch. 3.5: one config per task (values from A.3, or
# docs/reference-facts.md where the thesis is silent), crossed with every
# method.
_GOAL_TASKS = {
    # Fig. 3.7: N-dim point mass; A.3: horizon 400, 100 episodes per policy
    # iteration, policy 32x32 tanh, discount 0.998, GAE lambda 0.995.
    # 4 queued episodes per env give each goal A.3's "at most four attempts"
    # (with one, a goal's 1-2 episodes can only read 0, 0.5 or 1). Measured
    # on CPU, seeds 0-4, coverage at 200: N = 2 0.987 +- 0.010, N = 3
    # 0.977 +- 0.021, never below 0.92 after 50; with one episode 0.939 and
    # 0.949, with dips to 0.66-0.72.
    # N = 4 keeps A.3's unit goal noise and Eq. 3.5's c = 0: 5 seeds read
    # 0.984 +- 0.012 at 200, and GAN fit all 0.553 +- 0.276 at 168, below it
    # as in Fig. 3.7 (one H200, 2026-12-21); under noise 0.1 fit all had
    # matched Goal GAN (CPU, 2026-12-16).
    **{f'point{n}d': dict(task=f'point_{n}d', iterations=200, num_envs=100,
                          episodes_per_env=4,
                          ref='ch. 3.5 Fig. 3.7, A.3') for n in (2, 3, 4)},
    # N = 5 and 6 depart from A.3's unit goal noise for the original
    # implementation's 0.5: with unit noise 0.6 % (N = 5) and 0.1 % (N = 6)
    # of the generated goals land in the feasible set and 5 seeds read
    # 0.780 +- 0.131 and 0.560 +- 0.213 at 200; with 0.5, 2.5 % and 0.7 %,
    # and 0.997 +- 0.005 and 0.920 +- 0.132 (one H200, 2026-12-21,
    # docs/experiment_log.md).
    **{f'point{n}d': dict(task=f'point_{n}d', iterations=200, num_envs=100,
                          episodes_per_env=4, gan=dict(goal_noise=0.5),
                          ref='ch. 3.5 Fig. 3.7, A.3') for n in (5, 6)},
    # Figs. 3.5, 3.6, A.13: multi-path point-mass maze (horizon 500, batch
    # 20k, fixed std: docs/reference-facts.md). 4 queued episodes per env give
    # A.3's "at most four attempts" per goal; measured on CPU, seeds 0 and 1:
    # coverage 0.977 +- 0.020 at 100 against 0.887 +- 0.061 with one.
    'multipath': dict(task='point_multi_path_maze', iterations=100,
                      num_envs=100, learn_std=False, episodes_per_env=4,
                      ref='ch. 3.5 Figs. 3.5, 3.6, A.13'),
    # Figs. 3.2a, A.11, A.12: Free Ant; 3.2b, 3.3, 3.4: Ant U-maze
    # (docs/reference-facts.md: horizon 500, batch 100k = 200 episodes,
    # policy 64x64).
    'free_ant': dict(task='ant_free', iterations=300, num_envs=200,
                     hidden=(64, 64), goal_noise=0.3,
                     ref='ch. 3.5 Figs. 3.2a, A.11, A.12'),
    'ant_maze': dict(task='ant_u_maze', iterations=300, num_envs=200,
                     hidden=(64, 64), goal_noise=0.5,
                     ref='ch. 3.5 Figs. 3.2b, 3.3, 3.4'),
}
_GOAL_METHODS = {
    'goalgan': dict(curriculum='goal_gan', what='Goal GAN (Algorithm 4)'),
    'goalgan_true_labels': dict(curriculum='goal_gan', label_source='fresh',
                                what='Goal GAN, labels from fresh rollouts'),
    'gan_fit_all': dict(curriculum='gan_fit_all', what='GAN fit all ablation'),
    'learning_progress': dict(curriculum='learning_progress',
                              what='Goal GAN, learning-progress labels'),
    'rejection': dict(curriculum='rejection',
                      what='Rejection Sampling oracle'),
    'uniform': dict(curriculum='uniform', what='Uniform Sampling'),
    'uniform_l2': dict(curriculum='uniform', reward='l2',
                       what='Uniform Sampling with L2 reward'),
    'sagg_riac': dict(curriculum='sagg_riac', what='SAGG-RIAC (Algorithm 9)'),
    'self_play': dict(curriculum='self_play',
                      what='Asymmetric Self-play (Alice proposes, Bob learns)'),
}
# rllab's GaussianMLPPolicy starts at std 1 (docs/reference-facts.md, Goal
# GAN);
# measured on point_4d, seed 0: coverage 0.91 at iteration 40 against 0.57
# with the base config's 0.5.
_THESIS_GOAL_DEFAULTS = dict(algo='trpo', gamma=0.998, gae_lambda=0.995,
                             init_std=1.0)


# The curricula that train a Goal GAN, and the label each trains it on.
_GAN_LABEL_MODES = {'goal_gan': 'goid', 'gan_fit_all': 'fit_all',
                    'learning_progress': 'learning_progress'}
GAN_CURRICULA = tuple(_GAN_LABEL_MODES)


def _goal_preset(task_name, method_name):
  spec = dict(_THESIS_GOAL_DEFAULTS, **_GOAL_TASKS[task_name],
              **_GOAL_METHODS[method_name])
  ref, what = spec.pop('ref'), spec.pop('what')
  # A task's GAN settings reach only the methods that have a GAN.
  gan_settings = spec.pop('gan', {})
  if spec['curriculum'] in GAN_CURRICULA:
    spec.update(gan_settings)
  return registry.Preset(configs.replace_keys(BASE, spec), ref,
                         f'{what}, {spec["task"]}')


def _check_choice(name, value, choices):
  if value not in choices:
    raise ValueError(f'unknown {name} {value!r}; choose from '
                     f'{", ".join(choices)}')


def _check_positive(name, value):
  if value <= 0:
    raise ValueError(f'{name} must be a positive integer, got {value}')


def make_env(config):
  """The task env of a config tree's env group."""
  return config.env.make()


def _feasibility(env):
  """The env's feasible-goal test, or None where it has none."""
  try:
    env.is_feasible_goal(np.zeros((1, env.goal_size), np.float32))
  except NotImplementedError:
    return None
  return env.is_feasible_goal


def make_curriculum(curriculum: GoalCurriculum, env, horizon: int):
  """The curriculum of a goal preset."""
  num = curriculum.num_goals
  low, high = env.goal_bounds()
  method = curriculum.method
  if method == 'uniform_feasible':
    return curricula.make_uniform(env.sample_goals, num)
  if method == 'uniform':
    return curricula.make_uniform(env.sample_goal_space, num)
  if method == 'rejection':
    return curricula.make_rejection_oracle(env.sample_goals, num)
  if method == 'self_play':
    # Alice starts where Bob does and proposes where she stops (A.3).
    from mjx_scales.curricula import alice  # pylint: disable=import-outside-toplevel
    return alice.make_alice(env, task_spaces.goal_space(env), num_points=num,
                            alice_horizon=curriculum.alice_horizon,
                            reward_scale=1.0 / horizon)
  if method == 'sagg_riac':
    start = np.asarray(env.achieved_goal_of_start())
    return curricula.make_sagg_riac(
        low, high, num_goals=num, start=start,
        reach_eps=env.goal_eps)
  label_mode = _GAN_LABEL_MODES[method]
  return curricula.make_goal_gan(
      low, high, num_new=curriculum.num_new_goals,
      num_replay=num - curriculum.num_new_goals, r_min=curriculum.r_min,
      r_max=curriculum.r_max, goal_noise=curriculum.goal_noise,
      gan_iterations=curriculum.gan_iterations,
      pretrain_iterations=curriculum.gan_pretrain_iterations,
      generator_target=curriculum.gan_generator_target,
      replay_eps=curriculum.replay_eps or env.goal_eps,
      label_mode=label_mode, replay_filter=curriculum.replay_filter,
      is_feasible=_feasibility(env))


def make_nets(config, env) -> networks.ActorCritic:
  return config.networks.build(env)


def trainer_parts(config, env):
  """(training, nets, optimizer, curriculum) of a goal or start config tree:
  its library configs as they are, with the horizon resolved."""
  training = trainer_lib.resolve_horizon(config.training, env)
  nets = config.networks.build(env)
  curriculum = config.curriculum.build(env, training.horizon)
  return training, nets, config.optimizer.make(nets), curriculum


def build_experiment(config: GoalExperiment, name: str = '') -> Experiment:
  """The launcher's Experiment for a goal (Goal GAN) preset."""
  config.validate()
  env = config.env.make()
  training, nets, optimizer, curriculum = trainer_parts(config, env)
  trainer = curriculum_training.make_curriculum_trainer(
      env, nets, optimizer, curriculum, training)
  return Experiment(
      name=name or type(config).__name__, config=config, trainer=trainer,
      num_iterations=config.iterations, plot=goal_plots.goal_plotter(env),
      acting=flat_acting(env, nets, task_spaces.goal_space(env),
                         training.horizon))


def flat_acting(env, nets, space, horizon: int) -> Acting:
  """The Acting of a flat policy trained on a task space's points."""
  eval_points = space.eval_points
  return Acting(
      env=env, policy=lambda d: agent.make_policy(nets, d),
      params=lambda state, num: state.params,
      test_tasks=lambda key, num: space.to_tasks(
          key, cycled(eval_points, num)), horizon=horizon)


FAMILY = registry.Family(
    base=GoalExperiment, build=build_experiment,
    presets={**_QUICK_START,
             **{f'{method}_{task}': _goal_preset(task, method)
                for task in _GOAL_TASKS for method in _GOAL_METHODS}})
