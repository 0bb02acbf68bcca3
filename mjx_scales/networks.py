"""Policy and value networks: flax MLPs behind pure init/apply functions."""

from __future__ import annotations

from typing import Any, Callable, NamedTuple, Sequence

import flax.linen as nn
import jax
import jax.numpy as jp

from mjx_scales import distributions

_ACTIVATIONS = {'tanh': nn.tanh, 'relu': nn.relu, 'swish': nn.swish,
                'leaky_relu': nn.leaky_relu}


def activation(name: str) -> Callable:
  if name not in _ACTIVATIONS:
    raise ValueError(f'unknown activation {name!r}; use one of '
                     f'{sorted(_ACTIVATIONS)}')
  return _ACTIVATIONS[name]


class MLP(nn.Module):
  """Hidden layers with an activation, then a linear output layer."""

  hidden: Sequence[int]
  out: int
  act: str = 'tanh'
  out_scale: float = 1.0  # <1 starts the outputs near zero (rllab output_gain).

  @nn.compact
  def __call__(self, x):
    for width in self.hidden:
      x = activation(self.act)(nn.Dense(width)(x))
    init = nn.initializers.variance_scaling(self.out_scale ** 2, 'fan_avg',
                                            'uniform')
    return nn.Dense(self.out, kernel_init=init)(x)


class GaussianPolicyNet(nn.Module):
  """State-independent log-std, as in rllab's GaussianMLPPolicy."""

  hidden: Sequence[int]
  action_size: int
  act: str = 'tanh'
  init_std: float = 1.0
  learn_std: bool = True
  out_scale: float = 1.0

  @nn.compact
  def __call__(self, obs):
    mean = MLP(self.hidden, self.action_size, self.act, self.out_scale)(obs)
    log_std = self.param('log_std', nn.initializers.constant(
        jp.log(self.init_std)), (self.action_size,))
    if not self.learn_std:
      log_std = jax.lax.stop_gradient(log_std)
    return {'mean': mean, 'log_std': jp.broadcast_to(log_std, mean.shape)}


class SNNPolicyNet(nn.Module):
  """A Gaussian policy conditioned on a one-hot latent z, the last
  `num_skills` inputs (SNN4HRL, Fig. 2.2).

  'concat' feeds [o, z] to the MLP, which only shifts the first layer's
  bias with z; 'bilinear' feeds [o, z, o (x) z], which gives every latent
  its own first-layer weights.
  """

  hidden: Sequence[int]
  action_size: int
  num_skills: int
  integration: str = 'bilinear'
  act: str = 'tanh'
  init_std: float = 1.0
  learn_std: bool = True
  out_scale: float = 1.0

  @nn.compact
  def __call__(self, x):
    if self.integration == 'bilinear':
      obs, latent = x[..., :-self.num_skills], x[..., -self.num_skills:]
      outer = obs[..., :, None] * latent[..., None, :]
      x = jp.concatenate([x, outer.reshape(obs.shape[:-1] + (-1,))], -1)
    return GaussianPolicyNet(self.hidden, self.action_size, self.act,
                             self.init_std, self.learn_std,
                             self.out_scale)(x)


INTEGRATIONS = ('concat', 'bilinear')


class Network(NamedTuple):
  """A pure network: init(key) -> params, apply(params, *inputs) -> output."""

  init: Callable[[jax.Array], Any]
  apply: Callable[..., Any]


def _pure(module: nn.Module, input_size: int) -> Network:
  def init(key):
    return module.init(key, jp.zeros((1, input_size)))

  return Network(init, module.apply)


def mlp(input_size: int, out: int, hidden: Sequence[int] = (64, 64),
        act: str = 'tanh', out_scale: float = 1.0) -> Network:
  """A plain MLP: [..., input_size] -> [..., out]."""
  return _pure(MLP(tuple(hidden), out, act, out_scale), input_size)


def gaussian_policy(obs_size: int, action_size: int,
                    hidden: Sequence[int] = (64, 64), act: str = 'tanh',
                    init_std: float = 1.0, learn_std: bool = True,
                    out_scale: float = 1.0) -> Network:
  return _pure(GaussianPolicyNet(tuple(hidden), action_size, act, init_std,
                                 learn_std, out_scale), obs_size)


def snn_policy(obs_size: int, action_size: int, num_skills: int,
               integration: str = 'bilinear',
               hidden: Sequence[int] = (64, 64), act: str = 'tanh',
               init_std: float = 1.0, learn_std: bool = True) -> Network:
  """A skill policy over [obs (obs_size), one-hot latent (num_skills)]."""
  if integration not in INTEGRATIONS:
    raise ValueError(f'unknown latent integration {integration!r}; use one '
                     f'of {INTEGRATIONS}')
  return _pure(SNNPolicyNet(tuple(hidden), action_size, num_skills,
                            integration, act, init_std, learn_std),
               obs_size + num_skills)


def categorical_policy(obs_size: int, num_actions: int,
                       hidden: Sequence[int] = (32, 32),
                       act: str = 'tanh') -> Network:
  module = MLP(tuple(hidden), num_actions, act, 0.01)
  net = _pure(module, obs_size)
  return Network(net.init, lambda p, x: {'logits': module.apply(p, x)})


def value_net(obs_size: int, hidden: Sequence[int] = (64, 64),
              act: str = 'tanh') -> Network:
  module = MLP(tuple(hidden), 1, act)
  net = _pure(module, obs_size)
  return Network(net.init, lambda p, x: module.apply(p, x)[..., 0])


class DeterministicPolicyNet(nn.Module):
  """An MLP squashed by tanh into the [-1, 1] action box (DDPG's actor)."""

  hidden: Sequence[int]
  action_size: int
  act: str = 'relu'

  @nn.compact
  def __call__(self, obs):
    return nn.tanh(MLP(self.hidden, self.action_size, self.act)(obs))


class QNet(nn.Module):
  """Q(s, a): an MLP over the concatenated observation and action."""

  hidden: Sequence[int]
  act: str = 'relu'

  @nn.compact
  def __call__(self, obs, action):
    x = jp.concatenate([obs, action], -1)
    return MLP(self.hidden, 1, self.act)(x)[..., 0]


def deterministic_policy(obs_size: int, action_size: int,
                         hidden: Sequence[int] = (256, 256),
                         act: str = 'relu') -> Network:
  return _pure(DeterministicPolicyNet(tuple(hidden), action_size, act),
               obs_size)


def q_network(obs_size: int, action_size: int,
              hidden: Sequence[int] = (256, 256),
              act: str = 'relu') -> Network:
  """apply(params, obs [..., O], action [..., A]) -> [...] Q-values."""
  module = QNet(tuple(hidden), act)

  def init(key):
    return module.init(key, jp.zeros((1, obs_size)),
                       jp.zeros((1, action_size)))

  return Network(init, module.apply)


class ActorCritic(NamedTuple):
  """What a policy optimiser needs to know about the agent's networks."""

  policy: Network  # obs -> distribution params
  value: Network  # obs -> [...] values
  dist: Any = distributions.DiagGaussian()
