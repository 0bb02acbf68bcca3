"""SNN skills: a latent code fixed per episode and the mutual-information bonus (SNN4HRL, ch. 2.4).

The latent z lives in the policy's carry, drawn when an episode starts and
kept to its end (Algorithm 1), so the rollout engine is the one every other
policy uses. The networks see it as part of the observation, one-hot after
the robot's own inputs, which keeps pi(a | s, z) a Gaussian that TRPO
handles unchanged. The bonus of Eq. 2.1 is alpha_H log p(z | c), with the
posterior estimated from the batch's visitation counts per cell of the CoM
plane (Eq. 2.2).
"""

from __future__ import annotations

import jax
import jax.numpy as jp

from mjx_scales import agent, networks, rollout


def with_latent(obs: jax.Array, latent: jax.Array,
                num_skills: int) -> jax.Array:
  """[..., O + K]: the observation followed by the one-hot latent."""
  one_hot = jax.nn.one_hot(latent, num_skills, dtype=obs.dtype)
  return jp.concatenate([obs, one_hot], -1)


def latent_policy(nets: networks.ActorCritic, num_skills: int,
                  deterministic: bool = False,
                  assign: str = 'uniform') -> rollout.Policy:
  """The skill policy with z in its carry; params are `AgentParams`.

  assign: 'uniform' draws z ~ Cat(1/K) per episode (Algorithm 1); 'cycle'
  gives env b the latent b mod K (every skill equally often, for plots).
  extras carry 'log_prob' and 'latent' [B].
  """
  if assign not in ('uniform', 'cycle'):
    raise ValueError(f"assign must be 'uniform' or 'cycle', got {assign!r}")

  def init_carry(key, batch):
    if assign == 'cycle':
      return jp.arange(batch, dtype=jp.int32) % num_skills
    return jax.random.randint(key, (batch,), 0, num_skills)

  def step(params, latent, obs, key):
    dist = agent.dist_params(nets, params, with_latent(obs, latent,
                                                       num_skills))
    action = (nets.dist.mode(dist) if deterministic
              else nets.dist.sample(dist, key))
    return action, latent, {'log_prob': nets.dist.log_prob(dist, action),
                            'latent': latent}

  return rollout.Policy(init_carry, step)


def grid_cells(xy: jax.Array, mesh_density: float,
               half_extent: float) -> tuple[jax.Array, int]:
  """Cell ids [...] of points xy [..., 2] on a square grid, and the count.

  Cells are 1 / mesh_density wide and aligned at the integers, as in the
  original grid of +-ceil(max |xy|); its extent is fixed here (static
  shapes) and points beyond it fall into the border cells.
  """
  per_side = int(round(2 * half_extent * mesh_density))
  index = jp.floor((xy + half_extent) * mesh_density).astype(jp.int32)
  index = jp.clip(index, 0, per_side - 1)
  return index[..., 0] * per_side + index[..., 1], per_side * per_side


def visit_counts(cells: jax.Array, latent: jax.Array, valid: jax.Array,
                 num_cells: int, num_skills: int) -> jax.Array:
  """m_c(z) [num_cells, K]: valid visits of each cell under each latent."""
  flat = (cells * num_skills + latent).reshape(-1)
  counts = jax.ops.segment_sum(valid.reshape(-1).astype(jp.float32), flat,
                               num_cells * num_skills)
  return counts.reshape(num_cells, num_skills)


def latent_log_posterior(xy: jax.Array, latent: jax.Array, valid: jax.Array,
                         num_skills: int, mesh_density: float,
                         half_extent: float) -> jax.Array:
  """log p(Z = z_n | c_t^n) (Eq. 2.2) for every step [T, B] of the batch.

  Args:
    xy: [T, B, 2] CoM positions.
    latent: [T, B] the latent each step ran with.
    valid: [T, B] steps that count (the others get 0).
  """
  cells, num_cells = grid_cells(xy, mesh_density, half_extent)
  counts = visit_counts(cells, latent, valid, num_cells, num_skills)
  own = counts[cells, latent]
  total = jp.sum(counts[cells], -1)
  # A valid step counts itself, so own >= 1 there.
  log_post = jp.log(jp.maximum(own, 1.0)) - jp.log(jp.maximum(total, 1.0))
  return jp.where(valid > 0, log_post, 0.0)


def mutual_information(xy: jax.Array, latent: jax.Array, valid: jax.Array,
                       num_skills: int, mesh_density: float,
                       half_extent: float) -> jax.Array:
  """I(Z; C) = H(Z) - H(Z | C) in nats, from the batch's counts.

  log K when every cell is visited by one skill only, 0 when the skills
  visit the same cells equally.
  """
  log_post = latent_log_posterior(xy, latent, valid, num_skills,
                                  mesh_density, half_extent)
  n = jp.maximum(jp.sum(valid), 1.0)
  p_z = jax.ops.segment_sum(valid.reshape(-1), latent.reshape(-1),
                            num_skills) / n
  entropy_z = -jp.sum(jp.where(p_z > 0, p_z * jp.log(
      jp.maximum(p_z, 1e-12)), 0.0))
  return entropy_z + jp.sum(log_post) / n
