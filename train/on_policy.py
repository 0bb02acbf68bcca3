"""The on-policy optimiser's preset fields, their checks, and the TRPO or PPO
they build.

Every preset trained by an on-policy optimiser (the curricula of ch. 3, SNN
skill pretraining, the managers over frozen skills of ch. 2.4, HiPPO and its
flat baselines) carries these fields; each family keeps its own defaults by
redefining a field.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from mjx_scales import networks, ppo, trpo

ALGOS = ('ppo', 'trpo')
ACTIVATIONS = ('tanh', 'relu', 'swish')


@dataclasses.dataclass(frozen=True)
class OnPolicyFields:
  """TRPO (the thesis's optimiser throughout) or PPO; the defaults are
  rllab's: raw observations, its discount, GAE lambda 1."""

  algo: str = 'trpo'
  activation: str = 'tanh'
  # Running mean/std normalisation of the observations the networks see.
  normalize_obs: bool = False
  gamma: float = 0.99
  gae_lambda: float = 1.0
  # TRPO.
  max_kl: float = 0.01
  cg_iterations: int = 10
  value_learning_rate: float = 1e-3
  value_epochs: int = 5
  # Both: penalty on Gaussian means beyond the [-1, 1] action box
  # (mjx_scales.agent.mean_excess); 0, as in rllab and the thesis.
  mean_bound_coef: float = 0.0
  # PPO (--algo ppo).
  learning_rate: float = 3e-4
  clip_eps: float = 0.2
  ppo_epochs: int = 4
  ppo_minibatches: int = 4
  entropy_coef: float = 0.0

  def validate_optimizer(self) -> None:
    """Raises ValueError, one line, on an optimiser field out of range."""
    for name, choices in (('algo', ALGOS), ('activation', ACTIVATIONS)):
      if getattr(self, name) not in choices:
        raise ValueError(f'unknown {name} {getattr(self, name)!r}; choose '
                         f'from {", ".join(choices)}')
    for name in ('cg_iterations', 'value_epochs', 'ppo_epochs',
                 'ppo_minibatches'):
      if getattr(self, name) <= 0:
        raise ValueError(f'{name} must be a positive integer, got '
                         f'{getattr(self, name)}')
    for name in ('gamma', 'gae_lambda'):
      if not 0.0 < getattr(self, name) <= 1.0:
        raise ValueError(f'{name} must be in (0, 1], got '
                         f'{getattr(self, name)}')
    for name in ('max_kl', 'value_learning_rate', 'learning_rate',
                 'clip_eps'):
      if not getattr(self, name) > 0.0:
        raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
    for name in ('mean_bound_coef', 'entropy_coef'):
      if not getattr(self, name) >= 0.0:
        raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')


def make_optimizer(config: OnPolicyFields, nets):
  """The PolicyOptimizer that `config.algo` names, for actor-critic `nets`."""
  if config.algo == 'ppo':
    return ppo.make_ppo(nets, ppo.PPOConfig(
        learning_rate=config.learning_rate,
        value_learning_rate=config.value_learning_rate,
        clip_eps=config.clip_eps, entropy_coef=config.entropy_coef,
        epochs=config.ppo_epochs, num_minibatches=config.ppo_minibatches,
        mean_bound_coef=config.mean_bound_coef))
  return trpo.make_trpo(nets, trpo.TRPOConfig(
      max_kl=config.max_kl, cg_iterations=config.cg_iterations,
      value_learning_rate=config.value_learning_rate,
      value_epochs=config.value_epochs,
      mean_bound_coef=config.mean_bound_coef))


def _check_positive(owner: Any, names: tuple[str, ...]) -> None:
  for name in names:
    if getattr(owner, name) <= 0:
      raise ValueError(f'{name} must be a positive integer, got '
                       f'{getattr(owner, name)}')


@dataclasses.dataclass(frozen=True)
class OnPolicyOptimizer:
  """The optimiser group of a config tree: `algo` picks which of the
  library's own configs trains the policy (TRPO, the thesis's, or PPO)."""

  algo: str = 'trpo'
  trpo: trpo.TRPOConfig = dataclasses.field(default_factory=trpo.TRPOConfig)
  ppo: ppo.PPOConfig = dataclasses.field(default_factory=ppo.PPOConfig)

  def validate(self) -> None:
    """Raises ValueError, one line, on a setting out of range."""
    if self.algo not in ALGOS:
      raise ValueError(f'unknown algo {self.algo!r}; choose from '
                       f'{", ".join(ALGOS)}')
    _check_positive(self.trpo, ('cg_iterations', 'value_epochs'))
    # Named as the flags users type (--ppo_epochs, --ppo_minibatches).
    for name, flag in (('epochs', 'ppo_epochs'),
                       ('num_minibatches', 'ppo_minibatches')):
      if getattr(self.ppo, name) <= 0:
        raise ValueError(f'{flag} must be a positive integer, got '
                         f'{getattr(self.ppo, name)}')
    for owner, names in ((self.trpo, ('max_kl', 'value_learning_rate')),
                         (self.ppo, ('value_learning_rate', 'learning_rate',
                                     'clip_eps'))):
      for name in names:
        if not getattr(owner, name) > 0.0:
          raise ValueError(f'{name} must be > 0, got {getattr(owner, name)}')
    for owner, name in ((self.trpo, 'mean_bound_coef'),
                        (self.ppo, 'mean_bound_coef'),
                        (self.ppo, 'entropy_coef')):
      if not getattr(owner, name) >= 0.0:
        raise ValueError(f'{name} must be >= 0, got {getattr(owner, name)}')

  def make(self, nets):
    """The PolicyOptimizer `algo` names, for actor-critic `nets`."""
    if self.algo == 'ppo':
      return ppo.make_ppo(nets, self.ppo)
    return trpo.make_trpo(nets, self.trpo)


@dataclasses.dataclass(frozen=True)
class ActorCriticNets:
  """The networks group of a config tree: a Gaussian MLP policy and an MLP
  value function (A.3: policy 32x32 tanh)."""

  hidden: tuple[int, ...] = (32, 32)
  value_hidden: tuple[int, ...] = (64, 64)
  activation: str = 'tanh'
  init_std: float = 0.5
  learn_std: bool = True

  def validate(self) -> None:
    if self.activation not in ACTIVATIONS:
      raise ValueError(f'unknown activation {self.activation!r}; choose '
                       f'from {", ".join(ACTIVATIONS)}')
    if not self.hidden or any(w <= 0 for w in self.hidden):
      raise ValueError(f'hidden must be positive widths, got {self.hidden}')
    if not self.init_std > 0.0:
      raise ValueError(f'init_std must be > 0, got {self.init_std}')

  def build(self, env) -> networks.ActorCritic:
    return networks.ActorCritic(
        networks.gaussian_policy(env.observation_size, env.action_size,
                                 self.hidden, self.activation,
                                 self.init_std, self.learn_std),
        networks.value_net(env.observation_size, self.value_hidden,
                           self.activation))


# The flat on-policy fields' names (OnPolicyFields) that a config tree with
# an OnPolicyOptimizer takes as short forms: each sets every leaf it fed.
OPTIMIZER_SHORT_FORMS = {
    'ppo_epochs': ('optimizer.ppo.epochs',),
    'ppo_minibatches': ('optimizer.ppo.num_minibatches',),
    'value_learning_rate': ('optimizer.trpo.value_learning_rate',
                            'optimizer.ppo.value_learning_rate'),
    'mean_bound_coef': ('optimizer.trpo.mean_bound_coef',
                        'optimizer.ppo.mean_bound_coef'),
}
