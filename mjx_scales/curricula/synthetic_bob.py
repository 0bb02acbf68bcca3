"""The synthetic Bob of thesis A.4 (Fig. A.18), as pure functions.

Bob "can reach the goal from any state within a radius r_B from the goal",
in a time proportional to the distance, t_B = |s - s_g| / v_B; from farther
away he does not know how, and t_B "takes the maximum possible value". It
stands in for Bob's rollouts, so Alice's learning can be studied alone: grow
r_B and see whether Alice follows.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def distance(points: jax.Array, goal: jax.Array) -> jax.Array:
  """[B] |s - s_g| of points [B, d] from the goal [d]."""
  return jnp.sqrt(jnp.sum(jnp.square(points - goal), axis=-1))


def bob_time(points: jax.Array, goal: jax.Array, radius: jax.Array | float,
             speed: float, max_time: float) -> jax.Array:
  """[B] float t_B: |s - s_g| / v_B inside `radius`, `max_time` outside.

  Args:
    points: [B, d] where Bob starts (Alice's proposals).
    goal: [d] s_g.
    radius: r_B (may be traced, so it can grow inside one compiled loop).
    speed: v_B, distance per step.
    max_time: Bob's time limit, t_B where he fails.
  """
  dist = distance(points, goal)
  inside = dist < radius
  return jnp.where(inside, jnp.minimum(dist / speed, max_time), max_time)


def bob_success(points: jax.Array, goal: jax.Array,
                radius: jax.Array | float) -> jax.Array:
  """[B] Bob's success rate R on each point: 1 inside r_B, 0 outside."""
  return (distance(points, goal) < radius).astype(jnp.float32)
