"""GUAPO presets: peg insertion under coarse perception, with Table 4.1's baselines (thesis ch. 4.6-4.7).

GUAPO (Algorithm 8) and, on the same task and loop, SAC alone, the residual
policy, and the scripted model-based policy with perfect or DOPE-like
estimates, with and without random actions (Table 4.1, Fig. 4.9). The
thesis's robot and its hyperparameters are not published. What the thesis
gives is used (20 Hz, 1000-step episodes, DOPE's 2.5-3.5 cm error, a start
75 cm from the goal); its one robot playing two episodes per iteration
becomes 16 robots playing one each (`num_envs` says why), and the rest is
SAC's usual values (Haarnoja et al. 2018), said where set.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import ClassVar

import jax.numpy as jp
import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import envs  # noqa: E402
from envs import c_physics  # noqa: E402
from mjx_scales import guapo, networks, sac  # noqa: E402
from train import learning_curve, registry  # noqa: E402
from train.experiment import Acting, Experiment, cycled  # noqa: E402


@dataclasses.dataclass(frozen=True)
class PegInsertionTask:
  """GUAPO or one of its baselines on peg insertion."""

  thesis_ref: ClassVar[str] = 'ch. 4.6-4.7, Algorithm 8'
  description: ClassVar[str] = 'GUAPO'

  task: str = 'peg_insertion'
  method: str = 'guapo'
  seed: int = 0
  # Who steps the physics: 'mjx', 'c' (MuJoCo C, envs/c_physics.py) or
  # 'auto', which the run resolves to 'c' on a CPU host, else 'mjx'.
  physics: str = 'auto'
  # Fig. 4.9 trains one robot for 60 iterations of two episodes (120
  # episodes). Here 16 robots, each with its own hole, play one episode
  # each per iteration, and 30 iterations are 480 episodes. At two a
  # iteration with 2000 SAC steps each (`--num_envs 2 --iterations 60`),
  # the critic diverged on so little data (2026-12-18: Q 250 against the
  # bound 1 / (1 - gamma) = 100 at iteration 32).
  iterations: int = 30
  num_envs: int = 16
  episodes_per_iteration: int = 1
  horizon: int = 0  # 0: the task's 1000 steps.
  # DOPE's error, per horizontal axis (ch. 4.7); 0: perfect perception.
  perception_std: float = 0.03
  # SAC (the thesis names the learner, not its values): Haarnoja et al.'s
  # defaults, one gradient step per env step.
  updates_per_iteration: int = 2000
  batch_size: int = 256
  replay_capacity: int = 200_000
  hidden: tuple[int, ...] = (256, 256)
  learning_rate: float = 3e-4
  gamma: float = 0.99
  target_rate: float = 0.005
  # SAC's target entropy per action dimension (-1: the usual -|A|).
  target_entropy_per_dim: float = -1.0
  normalize_obs: bool = True
  # Clip SAC's critic targets at 1 / (1 - gamma), the largest return the
  # 0/1 reward allows. Unclipped, seed 1's Q passed that bound at
  # iteration 18 and success fell from 1.0 to 0; clipped, seeds 0 and 1
  # held 1.0 from iteration 6 to 30 (CPU, 2026-12-20).
  clip_targets: bool = True
  # S_u(g): where contacts with the box near the hole may happen.
  region_radius: float = 0.03
  region_height: float = 0.04
  threshold: float = 0.1  # eps of hat S_u.
  num_hypotheses: int = 64
  close_loop: bool = True
  approach_height: float = 0.03  # pi_MB's target above the estimate.
  # MB-Rand (Table 4.1): Gaussian noise added to the scripted actions, in
  # units of the 1 cm step (the thesis's is "defined by the perception
  # uncertainty"; 3 cm would saturate every step).
  model_based_noise: float = 0.0
  eval_every: int = 1
  eval_episodes: int = 1  # greedy trials per robot, 16 per evaluation

  def validate(self) -> None:
    if self.task not in envs.ALL_ENVS:
      raise ValueError(f'unknown task {self.task!r}; choose from '
                       f'{", ".join(envs.ALL_ENVS)}')
    c_physics.check(self.physics)
    if self.iterations <= 0:
      raise ValueError(f'iterations must be positive, got {self.iterations}')
    if self.horizon < 0 or self.perception_std < 0:
      raise ValueError('horizon and perception_std must be >= 0')
    if not self.hidden or any(w <= 0 for w in self.hidden):
      raise ValueError(f'hidden must be positive widths, got {self.hidden}')
    if not 0.0 <= self.gamma < 1.0:
      raise ValueError(f'gamma must be in [0, 1), got {self.gamma}')
    if not 0.0 < self.target_rate <= 1.0:
      raise ValueError(f'target_rate must be in (0, 1], got '
                       f'{self.target_rate}')
    if not self.learning_rate > 0.0:
      raise ValueError(f'learning_rate must be > 0, got '
                       f'{self.learning_rate}')
    guapo.validate(self.guapo_config(
        self.horizon or envs.get_config(self.task).episode_length))

  def guapo_config(self, horizon: int) -> guapo.GUAPOConfig:
    return guapo.GUAPOConfig(
        method=self.method, num_envs=self.num_envs,
        episodes_per_iteration=self.episodes_per_iteration, horizon=horizon,
        updates_per_iteration=self.updates_per_iteration,
        batch_size=self.batch_size, replay_capacity=self.replay_capacity,
        region=guapo.Region(self.region_radius, self.region_height),
        threshold=self.threshold, num_hypotheses=self.num_hypotheses,
        close_loop=self.close_loop, model_based_noise=self.model_based_noise,
        eval_every=self.eval_every, eval_episodes=self.eval_episodes,
        normalize_observations=self.normalize_obs)


def presets(derive) -> dict[str, type]:
  """The presets, each `derive(base, name, spec, ref, what)`
  (`train.registry.derive_preset`)."""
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
  return {name: derive(PegInsertionTask, name, spec, ref, what)
          for name, (spec, ref, what) in rows.items()}


def guapo_task(env, config: PegInsertionTask) -> guapo.GUAPOTask:
  """The peg env's parts as GUAPO sees them."""
  part = env.obs_part
  std = config.perception_std
  return guapo.GUAPOTask(
      point=lambda obs: part(obs, 'tip'),
      estimate=lambda obs: part(obs, 'estimate'),
      local_obs=lambda obs: jp.concatenate(
          [part(obs, 'velocity'), part(obs, 'depth')], -1),
      approach=lambda point, goal: env.approach_action(
          point, goal, config.approach_height),
      script=env.insertion_action, locate=env.locate_goal,
      std=jp.asarray([std, std, 0.0]))


def plot_fig_4_9(path, history) -> None:
  """Fig. 4.9: insertion success and steps to insert against iteration
  (greedy trials solid, training episodes dashed; steps only where some
  trial inserted), one line a seed."""
  fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
  for prefix, style in (('', '-'), ('train_', '--')):
    for seed, records in sorted(learning_curve.measured_series(
        history, prefix + 'success').items()):
      its = np.array([r['iteration'] for r in records])
      success = np.array([r[prefix + 'success'] for r in records])
      steps = np.array([r[prefix + 'steps'] for r in records], float)
      label = f'{"trials" if not prefix else "training"} seed {seed}'
      axes[0].plot(its, success, style, label=label)
      axes[1].plot(its, np.where(success > 0, steps, np.nan), style,
                   label=label)
  axes[0].set_ylim(-0.05, 1.05)
  for ax, title in zip(axes, ('task success', 'steps to insert')):
    ax.set_xlabel('iteration')
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
  axes[0].legend(fontsize=7)
  fig.tight_layout()
  learning_curve.save_figure(fig, path)
  plt.close(fig)


def build_experiment(config: PegInsertionTask, name: str = '') -> Experiment:
  config.validate()
  env = envs.make(config.task, perception_std=config.perception_std,
                  physics=config.physics)
  horizon = config.horizon or env.config.episode_length
  training = config.guapo_config(horizon)
  task = guapo_task(env, config)
  in_size = guapo.rl_input_size(task, env.observation_size, training)
  nets = sac.SACNets(
      sac.tanh_gaussian_policy(in_size, env.action_size, config.hidden),
      networks.q_network(in_size, env.action_size, config.hidden))
  trainer = guapo.make_guapo_trainer(
      env, task, nets, sac.SACConfig(
          learning_rate=config.learning_rate, gamma=config.gamma,
          target_rate=config.target_rate,
          target_entropy=config.target_entropy_per_dim * env.action_size,
          clip_return=(1.0 / (1.0 - config.gamma) if config.clip_targets
                       else math.inf)),
      training)
  return Experiment(
      name=name or config.__class__.__name__, config=config, trainer=trainer,
      num_iterations=config.iterations,
      plot=lambda out, history, arrays: plot_fig_4_9(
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


FAMILY = registry.Family(base=PegInsertionTask, build=build_experiment,
                         presets=presets(registry.derive_preset))
