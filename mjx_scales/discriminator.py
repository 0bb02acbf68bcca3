"""goalGAIL's goal-conditioned discriminator D(s, s', g) (thesis Eq. 4.3) as pure functions.

D tells expert transitions (label 1) from the agent's (label 0), each with
its goal. The state-only variant reads (s, s', g), the action variant
(s, a, g); the observation already carries g. Training is Eq. 4.3's
cross-entropy plus a gradient penalty on interpolates (goalGAIL's code:
lambda 10) and Gaussian input noise; the policy's reward is log D.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jp
import optax
from flax import struct

from mjx_scales import networks, replay


@dataclasses.dataclass(frozen=True)
class DiscriminatorConfig:
  # goalGAIL (docs/reference-facts.md): 2 x 256 tanh over (s, s', g),
  # penalty 10, input noise 0.15, Adam.
  hidden: tuple[int, ...] = (256, 256)
  activation: str = 'tanh'
  learning_rate: float = 1e-4
  gradient_penalty: float = 10.0
  input_noise: float = 0.15
  use_next_state: bool = True  # False: (s, a, g)
  # log D is floored here, so one confident D cannot send a reward to -inf.
  min_log_d: float = -10.0


@struct.dataclass
class DiscriminatorState:
  params: Any
  opt_state: Any


def features(batch: replay.Transitions, use_next_state: bool,
             normalize=lambda obs: obs) -> jax.Array:
  """[N, F] what D reads of a transition: (s, g) with s' or with a, the
  observations through `normalize` (the learner's statistics)."""
  second = normalize(batch.next_obs) if use_next_state else batch.action
  return jp.concatenate([normalize(batch.obs), second], -1)


def feature_size(obs_size: int, action_size: int,
                 use_next_state: bool) -> int:
  return obs_size + (obs_size if use_next_state else action_size)


def make_discriminator(feature_size: int, config: DiscriminatorConfig):
  """Returns (init, update, log_d).

  init(key) -> DiscriminatorState;
  update(state, agent [N, F], expert [M, F], key) -> (state, metrics);
  log_d(params, x [N, F]) -> [N] log D(x), floored at min_log_d.
  """
  net = networks.value_net(feature_size, config.hidden, config.activation)
  tx = optax.adam(config.learning_rate)

  def init(key: jax.Array) -> DiscriminatorState:
    params = net.init(key)
    return DiscriminatorState(params, tx.init(params))

  def log_d(params, x: jax.Array) -> jax.Array:
    return jp.maximum(jax.nn.log_sigmoid(net.apply(params, x)),
                      config.min_log_d)

  def loss(params, agent, expert, key):
    noise_agent, noise_expert, mix_key = jax.random.split(key, 3)
    agent = agent + config.input_noise * jax.random.normal(noise_agent,
                                                           agent.shape)
    expert = expert + config.input_noise * jax.random.normal(noise_expert,
                                                             expert.shape)
    logit_agent = net.apply(params, agent)
    logit_expert = net.apply(params, expert)
    # Eq. 4.3 as cross-entropy: expert -> 1, agent -> 0.
    cross_entropy = (jp.mean(jax.nn.softplus(logit_agent))
                     + jp.mean(jax.nn.softplus(-logit_expert)))
    # The penalty pulls |grad D| to 1 on points between the two batches.
    size = min(agent.shape[0], expert.shape[0])
    mix = jax.random.uniform(mix_key, (size, 1))
    between = mix * expert[:size] + (1.0 - mix) * agent[:size]
    grads = jax.vmap(jax.grad(lambda x: jax.nn.sigmoid(
        net.apply(params, x[None])[0])))(between)
    penalty = jp.mean(jp.square(jp.linalg.norm(grads, axis=-1) - 1.0))
    total = cross_entropy + config.gradient_penalty * penalty
    return total, {'d_loss': cross_entropy, 'd_penalty': penalty,
                   'd_agent': jp.mean(jax.nn.sigmoid(logit_agent)),
                   'd_expert': jp.mean(jax.nn.sigmoid(logit_expert))}

  def update(state: DiscriminatorState, agent, expert, key):
    grads, metrics = jax.grad(loss, has_aux=True)(state.params, agent,
                                                  expert, key)
    updates, opt_state = tx.update(grads, state.opt_state, state.params)
    return DiscriminatorState(optax.apply_updates(state.params, updates),
                              opt_state), metrics

  return init, update, log_d
