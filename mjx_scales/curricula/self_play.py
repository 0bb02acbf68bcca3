"""Asymmetric self-play (Sukhbaatar et al. 2018) as a goal proposer, A.3.

Alice, a separate policy, starts from the reset state, acts for t_A <= T_A
steps (until her STOP action) and proposes her final state, mapped to goal
space, as a goal; Bob, the goal-reaching policy, must reach it from the same
reset state ("repeat" self-play). Rewards, Sukhbaatar et al. Eqs. 1-2:

  R_B = -gamma * t_B,    R_A = gamma * max(0, t_B - t_A),

with gamma a scale and t_B the steps Bob took (his time limit if he failed).
Alice is paid for proposals that are easy for her and hard for Bob.

Scope: this module holds only the rewards and Bob's time. The curriculum,
with Alice's rollouts and her policy updates, is `curricula.alice`. In the
thesis's adaptation Bob is trained with the env's indicator reward (Eq. 3.1)
on Alice's goals; `bob_reward` is the paper's self-play reward, for trainers
that want it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def alice_reward(t_alice: jax.Array, t_bob: jax.Array,
                 scale: float = 1.0) -> jax.Array:
  """R_A = scale * max(0, t_B - t_A) (Sukhbaatar et al. 2018, Eq. 2)."""
  return scale * jnp.maximum(0, t_bob - t_alice).astype(jnp.float32)


def bob_reward(t_bob: jax.Array, scale: float = 1.0) -> jax.Array:
  """R_B = -scale * t_B (Sukhbaatar et al. 2018, Eq. 1)."""
  return -scale * t_bob.astype(jnp.float32)


def bob_time(reached: jax.Array, first_success_step: jax.Array,
             time_limit: int | jax.Array) -> jax.Array:
  """t_B: steps to Bob's first success, or his time limit if he never did.

  Args:
    reached: [B] bool, Bob reached the goal.
    first_success_step: [B] int, index of the first successful step (0-based;
      any value where not reached).
    time_limit: Bob's step budget (Sukhbaatar et al.: t_max - t_A).

  Returns:
    [B] int32 t_B in [1, time_limit].
  """
  steps = jnp.where(reached, first_success_step + 1, time_limit)
  return jnp.minimum(steps, time_limit).astype(jnp.int32)
