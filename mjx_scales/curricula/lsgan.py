"""The Goal GAN: an LSGAN whose discriminator also learns from negatives.

Thesis Sec. 3.4, Eq. 3.5, with LSGAN's a = -1, b = 1, c = 0:

  V(D) = E_data[y (D(g) - b)^2 + (1 - y)(D(g) - a)^2] + E_z[(D(G(z)) - a)^2]
  V(G) = E_z[(D(G(z)) - c)^2]

Goals labelled y = 1 (in GOID) are pulled towards b like real data, goals
labelled y = 0 are pushed to a like fakes, so the generator learns to avoid
them. Sizes follow thesis A.3 ("Goal GAN design and training"): generator
two hidden layers of 128 ReLU, discriminator two of 256 ReLU, 4-D standard
normal noise; one GAN iteration is one discriminator step then one generator
step. RMSProp lr 1e-3 and minibatch 64 are the original code's settings
(docs/reference-facts.md, Goal GAN; the thesis is silent).

Both networks work in normalised goal space [-1, 1]^d (centre / half-extent
of the goal bounds): the generator's tanh output is scaled to the bounds and
the discriminator sees normalised goals, so one learning rate fits any goal
scale.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

Params = Any


def _as_tuple(x) -> tuple[float, ...]:
  return tuple(float(v) for v in np.asarray(x, np.float64).reshape(-1))


@dataclasses.dataclass(frozen=True)
class GanConfig:
  """Static Goal GAN settings (hashable: it rides in the state's treedef).

  Attributes:
    goal_low, goal_high: [d] goal-space bounds (tuples of floats).
    noise_dim: size of z ~ N(0, I) (thesis A.3: 4).
    generator_hidden: hidden widths of G (thesis A.3: 128, 128).
    discriminator_hidden: hidden widths of D (thesis A.3: 256, 256).
    learning_rate: RMSProp step for both nets (code: 1e-3).
    batch_size: minibatch of data goals and of noise per step (code: 64).
    a, b, c: LSGAN targets of Eq. 3.5 (thesis: -1, 1, 0).
  """

  goal_low: tuple[float, ...]
  goal_high: tuple[float, ...]
  noise_dim: int = 4
  generator_hidden: tuple[int, ...] = (128, 128)
  discriminator_hidden: tuple[int, ...] = (256, 256)
  learning_rate: float = 1e-3
  batch_size: int = 64
  a: float = -1.0
  b: float = 1.0
  c: float = 0.0

  def __post_init__(self):
    low, high = _as_tuple(self.goal_low), _as_tuple(self.goal_high)
    if len(low) != len(high) or not all(h > l for l, h in zip(low, high)):
      raise ValueError(f'bad goal bounds {low}, {high}')
    object.__setattr__(self, 'goal_low', low)
    object.__setattr__(self, 'goal_high', high)
    object.__setattr__(self, 'generator_hidden', tuple(self.generator_hidden))
    object.__setattr__(self, 'discriminator_hidden',
                       tuple(self.discriminator_hidden))

  @property
  def goal_dim(self) -> int:
    return len(self.goal_low)

  @property
  def centre(self) -> jax.Array:
    return (jnp.asarray(self.goal_high) + jnp.asarray(self.goal_low)) / 2

  @property
  def half_extent(self) -> jax.Array:
    return (jnp.asarray(self.goal_high) - jnp.asarray(self.goal_low)) / 2

  def normalise(self, goals: jax.Array) -> jax.Array:
    return (goals - self.centre) / self.half_extent

  def denormalise(self, goals: jax.Array) -> jax.Array:
    return self.centre + self.half_extent * goals


class _MLP(nn.Module):
  hidden: Sequence[int]
  out: int

  @nn.compact
  def __call__(self, x):
    for width in self.hidden:
      x = nn.relu(nn.Dense(width)(x))
    return nn.Dense(self.out)(x)


@struct.dataclass
class GanState:
  """Parameters and RMSProp states of both nets; config is static."""

  generator: Params
  discriminator: Params
  generator_opt: optax.OptState
  discriminator_opt: optax.OptState
  config: GanConfig = struct.field(pytree_node=False)


def _nets(config: GanConfig) -> tuple[_MLP, _MLP]:
  return (_MLP(config.generator_hidden, config.goal_dim),
          _MLP(config.discriminator_hidden, 1))


def _optimiser(config: GanConfig) -> optax.GradientTransformation:
  return optax.rmsprop(config.learning_rate)


def init_gan(key: jax.Array, config: GanConfig) -> GanState:
  """Fresh networks and optimiser states."""
  gen, disc = _nets(config)
  k_gen, k_disc = jax.random.split(key)
  gen_params = gen.init(k_gen, jnp.zeros((1, config.noise_dim)))
  disc_params = disc.init(k_disc, jnp.zeros((1, config.goal_dim)))
  opt = _optimiser(config)
  return GanState(gen_params, disc_params, opt.init(gen_params),
                  opt.init(disc_params), config)


def _generate_normalised(config: GanConfig, gen_params: Params,
                         z: jax.Array) -> jax.Array:
  return jnp.tanh(_nets(config)[0].apply(gen_params, z))


def _discriminate_normalised(config: GanConfig, disc_params: Params,
                             goals_norm: jax.Array) -> jax.Array:
  return _nets(config)[1].apply(disc_params, goals_norm)[..., 0]


def generate(state: GanState, z: jax.Array) -> jax.Array:
  """G(z): [N, noise_dim] noise -> [N, d] goals within the bounds."""
  return state.config.denormalise(
      _generate_normalised(state.config, state.generator, z))


def discriminate(state: GanState, goals: jax.Array) -> jax.Array:
  """D(g): [N, d] goals -> [N] scores (about b on wanted goals, a else)."""
  return _discriminate_normalised(state.config, state.discriminator,
                                  state.config.normalise(goals))


def discriminator_loss_from_scores(d_data: jax.Array, labels: jax.Array,
                                   d_fake: jax.Array, a: float = -1.0,
                                   b: float = 1.0) -> jax.Array:
  """V(D) of Eq. 3.5 from scores.

  Args:
    d_data: [N] D on data goals.
    labels: [N] y in {0, 1} (floats in between interpolate the two targets).
    d_fake: [M] D on generated goals.
    a, b: targets of fakes / negatives and of positives.

  Returns:
    [] loss.
  """
  data_term = labels * (d_data - b) ** 2 + (1 - labels) * (d_data - a) ** 2
  return jnp.mean(data_term) + jnp.mean((d_fake - a) ** 2)


def generator_loss_from_scores(d_fake: jax.Array, c: float = 0.0) -> jax.Array:
  """V(G) of Eq. 3.5: mean (D(G(z)) - c)^2 over [M] fake scores."""
  return jnp.mean((d_fake - c) ** 2)


def _disc_loss(disc_params, config, gen_params, goals_norm, labels, z):
  fake = jax.lax.stop_gradient(
      _generate_normalised(config, gen_params, z))
  d_data = _discriminate_normalised(config, disc_params, goals_norm)
  d_fake = _discriminate_normalised(config, disc_params, fake)
  return discriminator_loss_from_scores(d_data, labels, d_fake, config.a,
                                        config.b)


def _gen_loss(gen_params, config, disc_params, z):
  fake = _generate_normalised(config, gen_params, z)
  d_fake = _discriminate_normalised(config, disc_params, fake)
  return generator_loss_from_scores(d_fake, config.c)


def gan_iteration(state: GanState, key: jax.Array, goals_norm: jax.Array,
                  labels: jax.Array) -> tuple[GanState, dict[str, jax.Array]]:
  """One discriminator step then one generator step (thesis A.3).

  Args:
    state: GAN state.
    key: PRNG key.
    goals_norm: [B, d] labelled goals, already normalised.
    labels: [B] float labels.

  Returns:
    (state, {'d_loss': [], 'g_loss': []}), losses before each step.
  """
  config = state.config
  opt = _optimiser(config)
  k_idx, k_zd, k_zg = jax.random.split(key, 3)
  idx = jax.random.randint(k_idx, (config.batch_size,), 0, goals_norm.shape[0])
  noise_shape = (config.batch_size, config.noise_dim)
  z_d = jax.random.normal(k_zd, noise_shape)
  z_g = jax.random.normal(k_zg, noise_shape)

  d_loss, d_grads = jax.value_and_grad(_disc_loss)(
      state.discriminator, config, state.generator, goals_norm[idx],
      labels[idx], z_d)
  d_updates, d_opt = opt.update(d_grads, state.discriminator_opt)
  disc_params = optax.apply_updates(state.discriminator, d_updates)

  g_loss, g_grads = jax.value_and_grad(_gen_loss)(
      state.generator, config, disc_params, z_g)
  g_updates, g_opt = opt.update(g_grads, state.generator_opt)
  gen_params = optax.apply_updates(state.generator, g_updates)

  state = state.replace(generator=gen_params, discriminator=disc_params,
                        generator_opt=g_opt, discriminator_opt=d_opt)
  return state, {'d_loss': d_loss, 'g_loss': g_loss}


def train_gan(state: GanState, key: jax.Array, goals: jax.Array,
              labels: jax.Array,
              num_iterations: int) -> tuple[GanState, dict[str, jax.Array]]:
  """`num_iterations` GAN iterations on minibatches of the labelled goals.

  Args:
    state: GAN state.
    key: PRNG key.
    goals: [B, d] goals in goal space (the goals trained on; thesis Sec. 3.4:
      "the generated goals from the previous iteration are used to compute the
      Monte Carlo estimate of the expectations with respect to p_data").
    labels: [B] labels y_g in {0, 1}.
    num_iterations: static count (thesis A.3: 200).

  Returns:
    (state, {'d_loss': [num_iterations], 'g_loss': [num_iterations]}).
  """
  goals_norm = state.config.normalise(goals)
  labels = labels.astype(jnp.float32)

  def body(s, k):
    return gan_iteration(s, k, goals_norm, labels)

  return jax.lax.scan(body, state, jax.random.split(key, num_iterations))


def pretrain(state: GanState, key: jax.Array, points: jax.Array,
             num_iterations: int) -> tuple[GanState, dict[str, jax.Array]]:
  """Plain LSGAN fit of G to `points` [M, d] (all labels 1).

  Thesis A.3, "Goal GAN Initialization": G is trained to match the uniform
  distribution over the goals of the states visited by the initial policy.
  """
  return train_gan(state, key, points, jnp.ones(points.shape[:1]),
                   num_iterations)


def sample_goals(state: GanState, key: jax.Array, num: int,
                 noise_std: float | jax.Array) -> jax.Array:
  """G(z) plus Gaussian goal noise, clipped to the goal bounds.

  Thesis A.3 adds zero-mean unit-variance noise to each goal dimension; the
  original code used a per-experiment level (0.3 Free Ant, 0.5 Maze Ant), so
  the std is a parameter. The noise is in goal-space units, and the clip keeps
  goals inside the goal space the env and the test grid are defined on.

  Args:
    state: GAN state.
    key: PRNG key.
    num: static number of goals.
    noise_std: std of the per-dimension goal noise.

  Returns:
    [num, d] goals.
  """
  config = state.config
  k_z, k_noise = jax.random.split(key)
  z = jax.random.normal(k_z, (num, config.noise_dim))
  goals = generate(state, z)
  goals = goals + noise_std * jax.random.normal(k_noise, goals.shape)
  return jnp.clip(goals, jnp.asarray(config.goal_low),
                  jnp.asarray(config.goal_high))
