"""TRPO as the thesis uses it (rllab): natural gradient by conjugate gradient on
Fisher-vector products, a KL trust region and a backtracking line search."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jp
import optax
from flax import struct
from jax.flatten_util import ravel_pytree

from mjx_scales import agent, networks, normalizer
from mjx_scales.optimizers import PolicyOptimizer


@dataclasses.dataclass(frozen=True)
class TRPOConfig:
  max_kl: float = 0.01  # the thesis's step size.
  cg_iterations: int = 10
  cg_damping: float = 1e-5  # rllab's reg_coeff.
  backtrack_ratio: float = 0.8
  backtrack_steps: int = 15
  value_learning_rate: float = 1e-3
  value_epochs: int = 5
  value_minibatches: int = 4
  # Penalty on Gaussian means beyond the action box (agent.mean_excess),
  # subtracted from the surrogate; 0: rllab's TRPO.
  mean_bound_coef: float = 0.0


@struct.dataclass
class TRPOState:
  value_opt: Any


def conjugate_gradient(matvec: Callable[[jax.Array], jax.Array], b: jax.Array,
                       iterations: int, tol: float = 1e-10) -> jax.Array:
  """Solves A x = b for symmetric positive-definite A given x -> A x."""

  def body(carry, _):
    x, r, p, rr = carry
    ap = matvec(p)
    alpha = rr / jp.maximum(jp.dot(p, ap), 1e-12)
    # Once converged, freeze so later iterations cannot divide by ~0.
    live = rr > tol
    x = jp.where(live, x + alpha * p, x)
    r_new = jp.where(live, r - alpha * ap, r)
    rr_new = jp.dot(r_new, r_new)
    p = jp.where(live, r_new + rr_new / jp.maximum(rr, 1e-12) * p, p)
    return (x, r_new, p, jp.where(live, rr_new, rr)), None

  zero = jp.zeros_like(b)
  (x, *_), _ = jax.lax.scan(body, (zero, b, b, jp.dot(b, b)), None,
                            length=iterations)
  return x


def make_trpo(nets: networks.ActorCritic, config: TRPOConfig) -> PolicyOptimizer:
  value_tx = optax.adam(config.value_learning_rate)

  def init(params: agent.AgentParams) -> TRPOState:
    return TRPOState(value_tx.init(params.value))

  def update(params: agent.AgentParams, state: TRPOState, batch: agent.Batch,
             key: jax.Array):
    batch = batch.replace(
        advantage=agent.normalize_advantages(batch.advantage, batch.valid))
    obs = normalizer.normalize(params.obs_stats, batch.obs)
    flat_old, unravel = ravel_pytree(params.policy)
    old_dist = jax.lax.stop_gradient(nets.policy.apply(params.policy, obs))

    def gain_of(dist):
      ratio = jp.exp(nets.dist.log_prob(dist, batch.action) - batch.log_prob)
      gain = agent.masked_mean(ratio * batch.advantage, batch.valid)
      if config.mean_bound_coef:
        gain -= config.mean_bound_coef * agent.mean_excess(dist, batch.valid)
      return gain

    def kl_of(dist):
      return agent.masked_mean(nets.dist.kl(old_dist, dist), batch.valid)

    def surrogate(flat):
      return gain_of(nets.policy.apply(unravel(flat), obs))

    def mean_kl(flat):
      return kl_of(nets.policy.apply(unravel(flat), obs))

    grad = jax.grad(surrogate)(flat_old)
    kl_grad = jax.grad(mean_kl)

    def fisher_vector(v):
      return jax.jvp(kl_grad, (flat_old,), (v,))[1] + config.cg_damping * v

    direction = conjugate_gradient(fisher_vector, grad, config.cg_iterations)
    shs = jp.dot(direction, fisher_vector(direction))
    step = jp.sqrt(2.0 * config.max_kl / jp.maximum(shs, 1e-12)) * direction
    surr_old = surrogate(flat_old)

    def try_step(carry, fraction):
      accepted, best = carry
      candidate = flat_old + fraction * step
      ok = ((mean_kl(candidate) <= config.max_kl)
            & (surrogate(candidate) > surr_old) & ~accepted
            & jp.all(jp.isfinite(candidate)))
      return (accepted | ok, jp.where(ok, candidate, best)), None

    fractions = config.backtrack_ratio ** jp.arange(config.backtrack_steps)
    (accepted, flat_new), _ = jax.lax.scan(try_step, (False, flat_old),
                                           fractions)
    params = params.replace(policy=unravel(flat_new))
    params, value_opt, v_loss = agent.fit_value(
        nets, value_tx, params, state.value_opt, batch, key,
        config.value_epochs, config.value_minibatches)
    new_dist = nets.policy.apply(unravel(flat_new), obs)  # one pass, 3 metrics
    metrics = {'surrogate_gain': gain_of(new_dist) - surr_old,
               'kl': kl_of(new_dist),
               'mean_excess': agent.mean_excess(new_dist, batch.valid),
               'line_search_accepted': accepted.astype(jp.float32),
               'value_loss': v_loss}
    return params, TRPOState(value_opt), metrics

  return PolicyOptimizer(init, update)
