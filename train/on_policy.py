"""The on-policy optimiser's preset fields, their checks, and the TRPO or PPO
they build.

Every preset trained by an on-policy optimiser (the curricula of ch. 3, SNN
skill pretraining, the managers over frozen skills of ch. 2.4, HiPPO and its
flat baselines) carries these fields; each family keeps its own defaults by
redefining a field.
"""

from __future__ import annotations

import dataclasses

from mjx_scales import ppo, trpo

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
