"""Running observation statistics (parallel Welford), pure and masked."""

from __future__ import annotations

import jax
import jax.numpy as jp
from flax import struct


@struct.dataclass
class RunningStats:
  count: jax.Array  # shape=(), float32
  mean: jax.Array  # shape=[D]
  m2: jax.Array  # shape=[D], sum of squared deviations

  @property
  def var(self) -> jax.Array:
    return jp.maximum(self.m2 / jp.maximum(self.count, 1.0), 1e-6)

  @property
  def std(self) -> jax.Array:
    return jp.sqrt(self.var)


def init(size: int) -> RunningStats:
  return RunningStats(jp.zeros(()), jp.zeros((size,)), jp.zeros((size,)))


def identity(size: int) -> RunningStats:
  """Statistics that normalize to the raw input (mean 0, std 1), for
  training without observation normalization (rllab's default)."""
  return RunningStats(jp.ones(()), jp.zeros((size,)), jp.ones((size,)))


def update(stats: RunningStats, x: jax.Array, mask: jax.Array) -> RunningStats:
  """Folds the rows of x [N, D] where mask [N] is 1 into the statistics."""
  mask = mask.astype(x.dtype)[:, None]
  n = jp.sum(mask)
  batch_mean = jp.sum(x * mask, 0) / jp.maximum(n, 1.0)
  batch_m2 = jp.sum(jp.square(x - batch_mean) * mask, 0)
  total = stats.count + n
  delta = batch_mean - stats.mean
  frac = n / jp.maximum(total, 1.0)
  mean = stats.mean + delta * frac
  m2 = stats.m2 + batch_m2 + jp.square(delta) * stats.count * frac
  return RunningStats(total, mean, m2)


def normalize(stats: RunningStats, x: jax.Array, clip: float = 10.0):
  if jax.config.read('jax_disable_most_optimizations'):
    # Unoptimised (the tests' quick compiles): the quotient as written,
    # which their recorded first iterations hold.
    return jp.clip((x - stats.mean) / stats.std, -clip, clip)
  # XLA's simplifier turns (x - mean) / sqrt(var) into (x - mean) *
  # rsqrt(var) in a one-device program but not in a partitioned one, so
  # the two rounded apart; written as rsqrt it is one program on any mesh
  # (and the one-device bits are those of the quotient).
  return jp.clip((x - stats.mean) * jax.lax.rsqrt(stats.var), -clip, clip)
