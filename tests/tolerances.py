"""Float tolerances from the dtype's precision and the computation's size.

Two float computations of the same value along different paths (a scanned
step against stepping by hand, a jitted program against eager ops, a
network against numpy) differ by rounding. One operation on values of
magnitude `scale` rounds by at most u = eps / 2 of them; a chain of `ops`
dependent operations carries at most about ops * u * scale (Higham,
"Accuracy and Stability of Numerical Algorithms", 2nd ed., Lemma 3.1:
|theta_n| <= gamma_n = n u / (1 - n u)). Each of the two paths has that
error, so

  atol = 2 * ops * u * scale = ops * eps * scale,

and, where the value itself is the scale (no cancellation),
rtol = ops * eps. A SAFETY factor of 4 covers what the count leaves out:
a transcendental function costs a few ulps, not one.

Pass as `scale` the largest magnitude the rounding acts on, not the result:
a difference quotient such as |x_t - x_(t-1)| / dt rounds at |x| / dt, a
dot product at sum |w_i x_i|. Pass as `ops` the length of the dependent
chain: a sum of n terms is n, a dot product of length n is n, T steps of a
recursion that each take k operations are T * k.
"""

from __future__ import annotations

import numpy as np

SAFETY = 4.0


def eps(dtype=np.float32) -> float:
  """Machine epsilon: float32 2^-23 ~ 1.19e-7, float64 2^-52 ~ 2.2e-16."""
  return float(np.finfo(dtype).eps)


def atol(scale: float, ops: int, dtype=np.float32) -> float:
  """Absolute tolerance: SAFETY * ops * eps * scale (module docstring)."""
  if ops < 1 or scale < 0:
    raise ValueError(f'need ops >= 1 and scale >= 0, got {ops}, {scale}')
  return SAFETY * ops * eps(dtype) * float(scale)


def rtol(ops: int, dtype=np.float32) -> float:
  """Relative tolerance: SAFETY * ops * eps, for results free of
  cancellation (their own magnitude is the scale)."""
  return atol(1.0, ops, dtype)


def mlp_ops(input_size: int, hidden) -> int:
  """Chain length of an MLP's forward pass: one dot product per layer, each
  as long as its fan-in, plus one activation per layer."""
  fan_ins = (input_size, *hidden)
  return sum(fan_ins) + len(fan_ins)
