"""GUAPO presets: peg insertion under coarse perception, with Table 4.1's baselines (thesis ch. 4.6-4.7).

GUAPO (Algorithm 8) and, on the same task and loop, SAC alone, the residual
policy, and the scripted model-based policy with perfect or DOPE-like
estimates, with and without random actions (Table 4.1, Fig. 4.9). The
thesis's robot and its hyperparameters are not published. What the thesis
gives is used (20 Hz, 1000-step episodes, DOPE's 2.5-3.5 cm error, a start
75 cm from the goal); its one robot playing two episodes per iteration
becomes 16 robots playing one each (`iterations` says why), and the rest is
SAC's usual values (Haarnoja et al. 2018), said where set.

A preset is a named instance of one config tree, `GUAPOExperiment`: groups
env, networks, optimizer (the library's `sac.SACConfig`) and training (the
library's `guapo.GUAPOConfig`); the old flat names (`--region_radius`,
`--normalize_obs`) still set the leaves they fed.
"""

from __future__ import annotations

import dataclasses
import math
import os
import types
from typing import ClassVar

import jax.numpy as jp

import envs
from mjx_scales import guapo, networks, sac
from mjx_scales import trainer as trainer_lib
from train import configs, registry
from train.experiment import Acting, Experiment, cycled
from train.plots import guapo_plots


@dataclasses.dataclass(frozen=True)
class PegTaskSpec:
  """The env group: peg insertion under coarse perception, and the
  scripted approach over the estimated hole."""

  task: str = 'peg_insertion'
  # Who steps the physics: 'mjx', 'c' (MuJoCo C, envs/c_physics.py) or
  # 'auto', which the run resolves to 'c' on a CPU host, else 'mjx'.
  physics: str = 'auto'
  # DOPE's error, per horizontal axis (ch. 4.7); 0: perfect perception.
  perception_std: float = 0.03
  approach_height: float = 0.03  # pi_MB's target above the estimate.

  def validate(self) -> None:
    configs.check_env_group(self.task, self.physics)
    if self.perception_std < 0:
      raise ValueError('horizon and perception_std must be >= 0')

  def make(self):
    return envs.make(self.task, perception_std=self.perception_std,
                     physics=self.physics)


@dataclasses.dataclass(frozen=True)
class SACNetsSpec:
  """The networks group: SAC's tanh-Gaussian actor and twin critics."""

  hidden: tuple[int, ...] = (256, 256)

  def validate(self) -> None:
    if not self.hidden or any(w <= 0 for w in self.hidden):
      raise ValueError(f'hidden must be positive widths, got {self.hidden}')


@dataclasses.dataclass(frozen=True)
class SACLearner:
  """The optimizer group: the library's SAC config (the thesis names the
  learner, not its values: Haarnoja et al.'s defaults), and the two
  settings that tie it to the task."""

  sac: sac.SACConfig = dataclasses.field(default_factory=sac.SACConfig)
  # sac.target_entropy none: this per action dimension (-1: the usual
  # -|A|).
  target_entropy_per_dim: float = -1.0
  # Clip SAC's critic targets at 1 / (1 - gamma), the largest return the
  # 0/1 reward allows, instead of at sac.clip_return. Unclipped, seed 1's Q
  # passed that bound at iteration 18 and success fell from 1.0 to 0;
  # clipped, seeds 0 and 1 held 1.0 from iteration 6 to 30 (CPU,
  # 2026-12-20).
  clip_targets: bool = True

  def validate(self) -> None:
    config = self.sac
    if not 0.0 <= config.gamma < 1.0:
      raise ValueError(f'gamma must be in [0, 1), got {config.gamma}')
    if not 0.0 < config.target_rate <= 1.0:
      raise ValueError(f'target_rate must be in (0, 1], got '
                       f'{config.target_rate}')
    if not config.learning_rate > 0.0:
      raise ValueError(f'learning_rate must be > 0, got '
                       f'{config.learning_rate}')
    if config.min_return > config.clip_return:
      raise ValueError('need optimizer.sac.min_return <= clip_return')
    if self.clip_targets and math.isfinite(config.clip_return):
      raise ValueError('clip_targets clips at 1 / (1 - gamma): set it false '
                       'to clip at optimizer.sac.clip_return')
    if config.target_entropy is not None and (
        self.target_entropy_per_dim != -1.0):
      raise ValueError('set optimizer.sac.target_entropy or '
                       'target_entropy_per_dim, not both')

  def resolve(self, action_size: int) -> sac.SACConfig:
    """SAC's config with the task's bounds filled in."""
    config = self.sac
    return dataclasses.replace(
        config,
        target_entropy=(config.target_entropy
                        if config.target_entropy is not None
                        else self.target_entropy_per_dim * action_size),
        clip_return=(1.0 / (1.0 - config.gamma) if self.clip_targets
                     else config.clip_return))


@dataclasses.dataclass(frozen=True)
class GUAPOExperiment(configs.EnvGroup):
  """GUAPO or one of its baselines on peg insertion: one config tree whose
  training and optimizer groups are the library's own configs
  (guapo.GUAPOConfig, sac.SACConfig)."""

  # The flat preset fields' names whose leaf name differs (train/configs.py
  # `short_forms`): old commands and old run folders read through these.
  SHORT_FORMS: ClassVar[dict[str, tuple[str, ...]]] = {
      'normalize_obs': ('training.normalize_observations',),
      'region_radius': ('training.region.radius',),
      'region_height': ('training.region.height',),
  }

  seed: int = 0
  # Fig. 4.9 trains one robot for 60 iterations of two episodes (120
  # episodes). Here 16 robots, each with its own hole, play one episode
  # each per iteration, and 30 iterations are 480 episodes. At two a
  # iteration with 2000 SAC steps each (`--num_envs 2 --iterations 60`),
  # the critic diverged on so little data (2026-12-18: Q 250 against the
  # bound 1 / (1 - gamma) = 100 at iteration 32).
  iterations: int = 30
  env: PegTaskSpec = dataclasses.field(default_factory=PegTaskSpec)
  networks: SACNetsSpec = dataclasses.field(default_factory=SACNetsSpec)
  optimizer: SACLearner = dataclasses.field(default_factory=SACLearner)
  # Horizon 0: the task's 1000 steps. One gradient step per env step
  # collected, SAC's usual ratio (the thesis is silent). MB-Rand (Table
  # 4.1): model_based_noise is Gaussian noise added to the scripted actions,
  # in units of the 1 cm step (the thesis's is "defined by the perception
  # uncertainty"; 3 cm would saturate every step). S_u(g) (training.region):
  # where contacts with the box near the hole may happen; threshold: eps of
  # hat S_u. eval_episodes: greedy trials per robot, 16 per evaluation.
  training: guapo.GUAPOConfig = dataclasses.field(
      default_factory=lambda: guapo.GUAPOConfig(num_envs=16, horizon=0,
                                                eval_episodes=1))

  def validate(self) -> None:
    self.env.validate()
    self.networks.validate()
    self.optimizer.validate()
    if self.iterations <= 0:
      raise ValueError(f'iterations must be positive, got {self.iterations}')
    if self.training.horizon < 0:
      raise ValueError('horizon and perception_std must be >= 0')
    guapo.validate(trainer_lib.resolve_horizon(
        self.training, types.SimpleNamespace(
            config=envs.get_config(self.env.task))))


BASE = GUAPOExperiment()


def presets() -> dict[str, registry.Preset]:
  """{name: Preset}: GUAPO and Table 4.1's baselines."""
  # The scripted baselines learn nothing: two iterations of 2 trials per
  # robot are Table 4.1's 30 trials (32), twice.
  scripted = dict(method='model_based', iterations=2, eval_episodes=2)
  rows = {
      'guapo_peg': ({}, 'ch. 4.6-4.7 Algorithm 8, Fig. 4.9, Table 4.1',
                    'GUAPO: MB outside hat S_u, local SAC inside'),
      'guapo_open_loop_peg': (
          dict(close_loop=False), 'ch. 4.6 (closing the MB-RL loop)',
          'GUAPO without localising the hole from the reward'),
      'sac_peg': (dict(method='sac'), 'ch. 4.7 Fig. 4.9, Table 4.1 (SAC)',
                  'SAC alone, sparse reward'),
      'residual_peg': (dict(method='residual'),
                       'ch. 4.7 Fig. 4.9, Table 4.1 (Residual)',
                       'scripted MB policy plus a learned SAC residual'),
      'mb_perfect_peg': (dict(scripted, perception_std=0.0),
                         'ch. 4.7 Table 4.1 (MB-Perfect)',
                         'scripted insertion, perfect estimate'),
      'mb_dope_peg': (dict(scripted), 'ch. 4.7 Table 4.1 (MB-DOPE)',
                      'scripted insertion, DOPE-like estimate'),
      'mb_rand_perfect_peg': (
          dict(scripted, perception_std=0.0, model_based_noise=1.0),
          'ch. 4.7 Table 4.1 (MB-Rand-Perfect)',
          'scripted insertion with random actions, perfect estimate'),
      'mb_rand_dope_peg': (
          dict(scripted, model_based_noise=1.0),
          'ch. 4.7 Table 4.1 (MB-Rand-DOPE)',
          'scripted insertion with random actions, DOPE-like estimate'),
  }
  return {name: registry.Preset(configs.replace_keys(BASE, spec), ref, what)
          for name, (spec, ref, what) in rows.items()}


def guapo_task(env, config: GUAPOExperiment) -> guapo.GUAPOTask:
  """The peg env's parts as GUAPO sees them."""
  part = env.obs_part
  std = config.env.perception_std
  return guapo.GUAPOTask(
      point=lambda obs: part(obs, 'tip'),
      estimate=lambda obs: part(obs, 'estimate'),
      local_obs=lambda obs: jp.concatenate(
          [part(obs, 'velocity'), part(obs, 'depth')], -1),
      approach=lambda point, goal: env.approach_action(
          point, goal, config.env.approach_height),
      script=env.insertion_action, locate=env.locate_goal,
      std=jp.asarray([std, std, 0.0]))


def build_experiment(config: GUAPOExperiment, name: str = '') -> Experiment:
  config.validate()
  env = config.env.make()
  training = trainer_lib.resolve_horizon(config.training, env)
  horizon = training.horizon
  task = guapo_task(env, config)
  in_size = guapo.rl_input_size(task, env.observation_size, training)
  hidden = config.networks.hidden
  nets = sac.SACNets(
      sac.tanh_gaussian_policy(in_size, env.action_size, hidden),
      networks.q_network(in_size, env.action_size, hidden))
  trainer = guapo.make_guapo_trainer(
      env, task, nets, config.optimizer.resolve(env.action_size), training)
  return Experiment(
      name=name or type(config).__name__, config=config, trainer=trainer,
      num_iterations=config.iterations,
      plot=lambda out, history, arrays: guapo_plots.plot_fig_4_9(
          os.path.join(out, 'fig_4_9.png'), history),
      acting=Acting(
          env=env,
          policy=lambda d: guapo.make_policy(task, nets, training, d)[0],
          # Every goal unlocalized, as the greedy trials of a fresh hole.
          params=lambda state, num: (state.params, guapo.Belief(
              jp.zeros((num,), bool), jp.zeros((num, 3)))),
          test_tasks=lambda key, num: env.make_tasks(key, cycled(
              jp.asarray(env.eval_goals(), jp.float32), num)),
          horizon=horizon))


FAMILY = registry.Family(base=GUAPOExperiment, build=build_experiment,
                         presets=presets())
