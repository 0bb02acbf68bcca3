"""Action distributions as pure functions of their parameters."""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jp

# A Python float: a jnp constant here would start a JAX backend at import,
# before a launcher can set its XLA flags.
_LOG_2PI = math.log(2.0 * math.pi)


class DiagGaussian(NamedTuple):
  """Diagonal Gaussian; parameters are a dict {'mean', 'log_std'} of [..., A]."""

  @staticmethod
  def sample(params, key: jax.Array) -> jax.Array:
    noise = jax.random.normal(key, params['mean'].shape, params['mean'].dtype)
    return params['mean'] + jp.exp(params['log_std']) * noise

  @staticmethod
  def mode(params) -> jax.Array:
    return params['mean']

  @staticmethod
  def log_prob(params, x: jax.Array) -> jax.Array:
    z = (x - params['mean']) * jp.exp(-params['log_std'])
    return -0.5 * jp.sum(z * z + 2.0 * params['log_std'] + _LOG_2PI, -1)

  @staticmethod
  def entropy(params) -> jax.Array:
    return jp.sum(params['log_std'] + 0.5 * (1.0 + _LOG_2PI), -1)

  @staticmethod
  def kl(old, new) -> jax.Array:
    """KL(old || new), summed over action dimensions."""
    var_old = jp.exp(2.0 * old['log_std'])
    var_new = jp.exp(2.0 * new['log_std'])
    return jp.sum(new['log_std'] - old['log_std']
                  + (var_old + jp.square(old['mean'] - new['mean']))
                  / (2.0 * var_new) - 0.5, -1)


class Categorical(NamedTuple):
  """Categorical over the last axis; parameters are {'logits': [..., K]}."""

  @staticmethod
  def sample(params, key: jax.Array) -> jax.Array:
    return jax.random.categorical(key, params['logits'])

  @staticmethod
  def mode(params) -> jax.Array:
    return jp.argmax(params['logits'], -1)

  @staticmethod
  def log_prob(params, x: jax.Array) -> jax.Array:
    logp = jax.nn.log_softmax(params['logits'])
    return jp.take_along_axis(logp, x[..., None].astype(jp.int32), -1)[..., 0]

  @staticmethod
  def entropy(params) -> jax.Array:
    logp = jax.nn.log_softmax(params['logits'])
    return -jp.sum(jp.exp(logp) * logp, -1)

  @staticmethod
  def kl(old, new) -> jax.Array:
    logp_old = jax.nn.log_softmax(old['logits'])
    logp_new = jax.nn.log_softmax(new['logits'])
    return jp.sum(jp.exp(logp_old) * (logp_old - logp_new), -1)
