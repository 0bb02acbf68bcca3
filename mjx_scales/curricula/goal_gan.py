"""Goal GAN (thesis Algorithm 4) as a `Curriculum`.

One outer iteration: propose 2/3 of the goals from the generator (plus goal
noise) and 1/3 from the replay buffer (A.3, Replay buffer); the trainer runs
the policy on them; `update` labels each goal, trains the GAN on the labelled
goals and inserts goals into the replay.

Label modes:
  'goid': y = 1{r_min <= R_g <= r_max} (Eq. 3.4; the method).
  'fit_all': y = 1 for every goal attempted ("GAN fit all" ablation, Sec. 3.5).
  'learning_progress': y = 1{|R_after - R_before| >= lp_threshold} (A.3,
    "Study of GoalGAN goals"); `update` then needs `returns_before=` (success
    before the policy update; `returns` is the success after it).

Which goals enter the replay: Algorithm 4 writes `update_replay(goals)`, but A.3
says the replay exists "so that our policy does not forget how to achieve goals
that it has previously learned", and Sec. 3.5 attributes the "trailing spread
of High Reward goals" to replay samples; a buffer of every attempted goal
would be mostly unreachable ones. So by default only goals the policy already
reaches at least sometimes, R_g >= r_min (GOID or mastered), are inserted
(`replay_filter='not_low'`); the original code does the same ("Not the low
reward ones!!", docs/reference-facts.md, Goal GAN). 'goid' and 'all' are
the other readings.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from mjx_scales.curricula import goal_replay
from mjx_scales.curricula import labels as labels_lib
from mjx_scales.curricula import lsgan
from mjx_scales.curricula.base import Curriculum, Feedback, NO_POLICY, require

LABEL_MODES = ('goid', 'fit_all', 'learning_progress')
REPLAY_FILTERS = ('not_low', 'goid', 'all')


@struct.dataclass
class GoalGanState:
  """The GAN and the replay buffer."""

  gan: lsgan.GanState
  replay: goal_replay.GoalReplayState


def _labels(label_mode, returns, returns_before, r_min, r_max, lp_threshold):
  if label_mode == 'goid':
    return labels_lib.goid_labels(returns, r_min, r_max)
  if label_mode == 'fit_all':
    return jnp.ones_like(returns, jnp.float32)
  if returns_before is None:
    raise ValueError("label_mode='learning_progress' needs returns_before=")
  return labels_lib.learning_progress_labels(returns_before, returns,
                                             lp_threshold)


def _replay_mask(replay_filter, returns, r_min, r_max):
  if replay_filter == 'not_low':
    return returns >= r_min
  if replay_filter == 'goid':
    return labels_lib.goid_labels(returns, r_min, r_max) > 0
  return jnp.ones(returns.shape, bool)


def make_goal_gan(goal_low, goal_high, *, num_new: int = 200,
                  num_replay: int = 100, r_min: float = labels_lib.R_MIN,
                  r_max: float = labels_lib.R_MAX, goal_noise: float = 1.0,
                  gan_iterations: int = 200, pretrain_iterations: int = 500,
                  replay_capacity: int = 4096, replay_eps: float = 0.5,
                  label_mode: str = 'goid', replay_filter: str = 'not_low',
                  lp_threshold: float = 0.1, noise_dim: int = 4,
                  generator_hidden=(128, 128),
                  discriminator_hidden=(256, 256),
                  learning_rate: float = 1e-3,
                  batch_size: int = 64,
                  generator_target: float = 0.0,
                  is_feasible=None) -> Curriculum:
  """Builds the Goal GAN curriculum.

  Args:
    goal_low, goal_high: [d] goal-space bounds (static).
    num_new: goals from the GAN per iteration (Fig. 3.3: 200).
    num_replay: goals from the replay per iteration (Fig. 3.3: 100); GAN
      samples stand in while the replay is empty.
    r_min, r_max: GOID bounds (Sec. 3.4: 0.1, 0.9).
    goal_noise: std of the noise added to generated goals (A.3: unit variance;
      original code 0.3 Free Ant, 0.5 Maze Ant).
    gan_iterations: GAN iterations per update (A.3: 200).
    pretrain_iterations: iterations fitting G to the bootstrap points at init
      (A.3 gives none; 500 fit a point cloud reliably in our tests).
    replay_capacity: replay rows; keep above the eps-packing number of the
      feasible goal set so the FIFO never overwrites (then it is A.3's list).
    replay_eps: minimum distance between replay goals (A.3: the env's success
      radius eps of Sec. 3.3, e.g. 0.5 for Free Ant).
    label_mode: 'goid', 'fit_all' or 'learning_progress' (module docstring).
    replay_filter: which trained goals may enter the replay: 'not_low'
      (R >= r_min, default), 'goid' or 'all' (module docstring).
    lp_threshold: label threshold of 'learning_progress' (no thesis value).
    noise_dim, generator_hidden, discriminator_hidden, learning_rate,
      batch_size: GAN settings (lsgan.GanConfig).
    generator_target: c of Eq. 3.5, the score G is trained towards (thesis
      0; the original code's generator loss used 1, docs/reference-facts.md).
    is_feasible: optional [n, d] goals -> [n] bool, the task's feasible set.
      Given, the update logs the feasible share of the generated goals
      ('new/frac_feasible') and of all proposals ('frac_feasible'): where
      the generator's goals go relative to what the agent can reach.

  Returns:
    A Curriculum proposing [num_new + num_replay, d] goals. In
    'learning_progress' mode its update reads the feedback's
    `returns_before` and `returns_after`.
  """
  if label_mode not in LABEL_MODES:
    raise ValueError(f'label_mode {label_mode!r} not in {LABEL_MODES}')
  if replay_filter not in REPLAY_FILTERS:
    raise ValueError(f'replay_filter {replay_filter!r} not in {REPLAY_FILTERS}')
  config = lsgan.GanConfig(
      goal_low=goal_low, goal_high=goal_high, noise_dim=noise_dim,
      generator_hidden=generator_hidden,
      discriminator_hidden=discriminator_hidden, learning_rate=learning_rate,
      batch_size=batch_size, c=generator_target)
  num_goals = num_new + num_replay

  def init(key, bootstrap):
    k_init, k_fit = jax.random.split(key)
    gan = lsgan.init_gan(k_init, config)
    gan, _ = lsgan.pretrain(gan, k_fit, bootstrap, pretrain_iterations)
    return GoalGanState(gan=gan,
                        replay=goal_replay.init(replay_capacity,
                                                config.goal_dim))

  def propose(state, key, policy=NO_POLICY):
    del policy
    k_gan, k_replay = jax.random.split(key)
    fresh = lsgan.sample_goals(state.gan, k_gan, num_goals, goal_noise)
    old, valid = goal_replay.sample(state.replay, k_replay, num_replay)
    old = jnp.where(valid[:, None], old, fresh[num_new:])
    return jnp.concatenate([fresh[:num_new], old], axis=0), state

  def update(state, key, goals, feedback: Feedback):
    returns, returns_before = feedback.returns, None
    if label_mode == 'learning_progress':
      who = 'Goal GAN with learning-progress labels'
      returns_before = require(feedback.returns_before, 'returns_before', who)
      returns = require(feedback.returns_after, 'returns_after', who)
    y = _labels(label_mode, returns, returns_before, r_min, r_max,
                lp_threshold)
    gan, losses = lsgan.train_gan(state.gan, key, goals, y, gan_iterations)
    replay, accepted = goal_replay.insert(
        state.replay, goals, _replay_mask(replay_filter, returns, r_min, r_max),
        replay_eps)
    metrics = labels_lib.difficulty_metrics(returns, r_min, r_max)
    if goals.shape[0] == num_goals:
      # Proposals are [GAN | replay]; Sec. 3.5's ~20 % GOID counts both, so
      # 'new/' isolates the generator's share.
      metrics.update(labels_lib.difficulty_metrics(
          returns[:num_new], r_min, r_max, prefix='new/'))
      if is_feasible is not None:
        metrics['new/frac_feasible'] = jnp.mean(is_feasible(goals[:num_new]))
    if is_feasible is not None:
      metrics['frac_feasible'] = jnp.mean(is_feasible(goals))
    metrics.update({
        'frac_labelled': jnp.mean(y),
        'replay_size': replay.size,
        'replay_inserted': jnp.sum(accepted),
        'd_loss': jnp.mean(losses['d_loss']),
        'g_loss': jnp.mean(losses['g_loss']),
    })
    return GoalGanState(gan=gan, replay=replay), metrics

  return Curriculum(init=init, propose=propose, update=update)

