"""Reverse-curriculum presets (thesis ch. 3.6-3.7, Algorithm 5, A.4).

Every task trains a fixed-goal policy from start states a curriculum picks,
and is scored by its mean success from rho_0 (A.4). Methods (Sec. 3.7):
Brownian on good starts (Algorithm 5), Brownian from all starts (select =
identity), Uniform Sampling from rho_0, the rejection-sampling oracle (point
maze) and asymmetric self-play.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjx_scales import curricula, curriculum_training, task_spaces
from mjx_scales import trainer as trainer_lib
from mjx_scales.curricula import brownian
from train import configs, registry
from train.experiment import Experiment
from train.plots import start_plots
from train.presets import on_policy
from train.presets import goal as presets_lib

START_CURRICULA = ('brownian', 'brownian_all', 'uniform', 'rejection',
                   'self_play')


@dataclasses.dataclass(frozen=True)
class StartTaskSpec(presets_lib.TaskSpec):
  """The env group of a reverse-curriculum preset: the task, and its fixed
  rho_0 test starts."""

  task: str = 'point_g_maze'
  num_eval_starts: int = 500  # rho_0 test starts (A.4).

  def validate(self) -> None:
    super().validate()
    presets_lib._check_positive('num_eval_starts', self.num_eval_starts)  # pylint: disable=protected-access


@dataclasses.dataclass(frozen=True)
class StartCurriculum:
  """The curriculum group: Algorithm 5 / Procedure 6 (A.4) and the
  baselines of Sec. 3.7."""

  method: str = 'brownian'
  # Algorithm 5 / Procedure 6 (A.4): N_new = 200, N_old = 100, M = 10000
  # states from Brownian rollouts of T_B = 50 steps with Sigma = I.
  num_new_starts: int = 200
  num_old_starts: int = 100
  brownian_horizon: int = 50
  brownian_rollouts: int = 200  # M / T_B.
  brownian_rounds: int = 4
  brownian_std: float = 1.0
  # Ours (Algorithm 5 is silent): when no start is good and most are
  # mastered, expand the mastered ones with rollouts k, then k^2 times longer
  # (recording every k-th state, so the pool keeps M states); 1: never.
  brownian_escape_factor: int = 10
  replay_capacity: int = 10000
  # The oracle: uniform rho_0 candidates per iteration, each labelled by
  # `label_episodes` fresh rollouts (the thesis gives neither number).
  oracle_candidates: int = 3000
  # Good starts' bounds on the success rate (ch. 3.6: 0.1 and 0.9).
  r_min: float = 0.1
  r_max: float = 0.9
  alice_horizon: int = 100  # self-play: Alice's step budget.

  def validate(self) -> None:
    presets_lib._check_choice('curriculum', self.method, START_CURRICULA)  # pylint: disable=protected-access
    for name in ('num_new_starts', 'num_old_starts', 'brownian_horizon',
                 'brownian_rollouts', 'brownian_rounds',
                 'brownian_escape_factor', 'replay_capacity',
                 'oracle_candidates', 'alice_horizon'):
      presets_lib._check_positive(name, getattr(self, name))  # pylint: disable=protected-access
    if self.brownian_rollouts % self.brownian_rounds:
      raise ValueError('brownian_rollouts must be a multiple of '
                       'brownian_rounds')
    if not self.brownian_std > 0:
      raise ValueError(f'brownian_std must be > 0, got {self.brownian_std}')
    presets_lib._check_bounds(self.r_min, self.r_max)  # pylint: disable=protected-access

  @property
  def num_starts(self) -> int:
    return self.num_new_starts + self.num_old_starts


@dataclasses.dataclass(frozen=True)
class StartExperiment(presets_lib.GoalExperiment):
  """Reach one goal from any start in rho_0 (ch. 3.6), values from A.4."""

  iterations: int = 200
  env: StartTaskSpec = dataclasses.field(default_factory=StartTaskSpec)
  # A.4: (64, 64) Gaussian MLP policy, (32, 32) MLP baseline; the original
  # code keeps the std fixed at 1 (docs/reference-facts.md).
  networks: on_policy.ActorCriticNets = dataclasses.field(
      default_factory=lambda: on_policy.ActorCriticNets(
          hidden=(64, 64), value_hidden=(32, 32), init_std=1.0,
          learn_std=False))
  curriculum: StartCurriculum = dataclasses.field(
      default_factory=StartCurriculum)
  # A.4: a 50k-timestep batch with T = 500. Episodes end at the goal, so
  # rllab's batch held several episodes per start; a fixed 300 episodes per
  # policy iteration gives each of the 300 starts 5 episodes per outer
  # iteration, enough to tell R_min < R < R_max apart from 0 and 1; 5 TRPO
  # iterations per outer iteration, gamma 0.998 (A.4). Raw observations, as
  # rllab's TRPO saw them: starts near s_g give episodes of a few steps, so
  # the first far starts' long episodes swing running obs statistics, and
  # the policy with them, outside the trust region. Measured on the G maze
  # (docs/experiment_log.md): with normalization, train success fell from
  # 0.98 to 0.31 in one outer iteration; without, the same run reached
  # success 1.0 from rho_0. One bootstrap point: the curriculum seeds
  # itself from s_g.
  training: curriculum_training.CurriculumTrainingConfig = dataclasses.field(
      default_factory=lambda: curriculum_training.CurriculumTrainingConfig(
          num_envs=300, horizon=0, policy_iterations=5, gamma=0.998,
          gae_lambda=0.995, normalize_observations=False,
          bootstrap_points=1))

  def validate(self) -> None:
    presets_lib._check_positive('iterations', self.iterations)  # pylint: disable=protected-access
    self.env.validate()
    self.networks.validate()
    self.optimizer.validate()
    self.training.validate()
    self.curriculum.validate()
    presets_lib.check_batch(self, self.curriculum.num_starts,
                            'num_new_starts + num_old_starts')


BASE = StartExperiment()


# One entry per task of Sec. 3.7 (A.4 values; docs/reference-facts.md where
# the thesis is silent).
_START_TASKS = {
    # Fig. 3.9a: point mass in the G maze, goal (4, 4), eps 0.3, T = 500.
    'gmaze': dict(task='point_g_maze', iterations=200,
                  ref='ch. 3.7 Fig. 3.9a, A.4'),
    # Fig. 3.9b: Ant U-maze, goal (0, 4), eps 0.5, T = 2000.
    'antmaze': dict(task='ant_maze_rc', iterations=300, num_envs=300,
                    ref='ch. 3.7 Fig. 3.9b, A.4'),
    # Figs. 3.9c-d, 3.10: the 7-DoF arm (envs/arm.py); eps 3 cm, T = 500;
    # rho_0 is the stored proxy set of A.4 (train/tables/make_start_set.py).
    'ring': dict(task='arm_ring_peg', iterations=1000,
                 ref='ch. 3.7 Figs. 3.9c, 3.10a, A.4'),
    'key': dict(task='arm_key', iterations=2000,
                ref='ch. 3.7 Figs. 3.9d, 3.10b, A.4'),
}
_START_METHODS = {
    'brownian': dict(curriculum='brownian',
                     what='Brownian on good starts (Algorithm 5)'),
    'brownian_all': dict(curriculum='brownian_all',
                         what='Brownian from all starts (select = identity)'),
    'uniform': dict(curriculum='uniform', what='Uniform Sampling from rho_0'),
    # Fig. A.17: the distance to the goal state added as a penalty to the
    # indicator reward, which the thesis found does not help (the key
    # suffers, the ring barely changes).
    'brownian_distance': dict(
        curriculum='brownian', reward='indicator_l2', tasks=('ring', 'key'),
        ref='ch. 3.7 and Appendix A.4, Fig. A.17',
        what='Brownian on good starts, indicator minus distance (Fig. A.17)'),
    'oracle': dict(curriculum='rejection', what='rejection-sampling oracle',
                   tasks=('gmaze',)),
    'self_play': dict(curriculum='self_play', what='asymmetric self-play'),
}


def presets() -> dict[str, registry.Preset]:
  """{name: Preset} for every task x method of Sec. 3.7."""
  out = {}
  for task_name, task_spec in _START_TASKS.items():
    for method_name, method_spec in _START_METHODS.items():
      method_spec = dict(method_spec)
      if task_name not in method_spec.pop('tasks', (task_name,)):
        continue
      spec = dict(task_spec, **method_spec)
      # Ours (rllab has none): keep the policy's means inside the clipped
      # action box, where the fixed std-1 noise still explores. Without it
      # G-maze seed 1 stopped at 0.75 with means of 3-7 where it failed;
      # with it seeds 0-2 read 1.0 by iteration 25-30 (CPU, 2026-12-15,
      # docs/experiment_log.md).
      spec.setdefault('mean_bound_coef', 1.0)
      ref, what = spec.pop('ref'), spec.pop('what')
      name = f'{method_name}_{task_name}'
      out[name] = registry.Preset(configs.replace_keys(BASE, spec), ref,
                                  f'{what}, {spec["task"]}')
  return out


def eval_starts(env, num: int) -> np.ndarray:
  """The fixed rho_0 test starts: the first `num` of the env's set."""
  starts = np.asarray(env.rho0_starts())
  if starts.shape[0] < num:
    raise ValueError(f'{type(env).__name__} has {starts.shape[0]} rho_0 '
                     f'starts, fewer than num_eval_starts={num}')
  return starts[:num]


def make_curriculum(curriculum: StartCurriculum, env, space, horizon: int):
  """The curriculum of a start preset whose episodes last `horizon`
  steps."""
  num = curriculum.num_starts
  method = curriculum.method
  if method in ('brownian', 'brownian_all'):
    def nearby(factor):
      return brownian.make_sample_nearby(
          env, horizon=curriculum.brownian_horizon * factor,
          num_rollouts=curriculum.brownian_rollouts,
          rounds=curriculum.brownian_rounds,
          action_std=curriculum.brownian_std, record_every=factor)

    factor = curriculum.brownian_escape_factor
    escapes = () if factor == 1 else (nearby(factor), nearby(factor ** 2))
    return brownian.make_brownian(
        nearby(1), escape_nearby=escapes,
        num_new=curriculum.num_new_starts,
        num_old=curriculum.num_old_starts,
        replay_capacity=curriculum.replay_capacity,
        select='good' if method == 'brownian' else 'all',
        r_min=curriculum.r_min, r_max=curriculum.r_max)
  if method == 'uniform':
    return curricula.make_uniform(task_spaces.rho0_sampler(env), num)
  if method == 'rejection':
    return curricula.make_rejection_oracle(
        task_spaces.rho0_sampler(env), num, num_candidates=curriculum.oracle_candidates,
        r_min=curriculum.r_min, r_max=curriculum.r_max)
  # Asymmetric self-play: Alice starts at s_g and proposes where she stops.
  from mjx_scales.curricula import alice  # pylint: disable=import-outside-toplevel
  return alice.make_alice(env, space, num_points=num,
                          alice_horizon=curriculum.alice_horizon,
                          reward_scale=1.0 / horizon)


def build_experiment(config: StartExperiment, name: str = '') -> Experiment:
  config.validate()
  env = config.env.make()
  space = task_spaces.start_space(env, eval_starts(
      env, config.env.num_eval_starts))
  training = trainer_lib.resolve_horizon(config.training, env)
  nets = config.networks.build(env)
  curriculum = make_curriculum(config.curriculum, env, space,
                               training.horizon)
  trainer = curriculum_training.make_curriculum_trainer(
      env, nets, config.optimizer.make(nets), curriculum, training, space)
  return Experiment(
      name=name or type(config).__name__, config=config, trainer=trainer,
      num_iterations=config.iterations,
      plot=start_plots.start_plotter(env, space),
      acting=presets_lib.flat_acting(env, nets, space, training.horizon))


FAMILY = registry.Family(base=StartExperiment, build=build_experiment,
                         presets=presets())
