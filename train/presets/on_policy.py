"""The on-policy optimiser's config-tree groups, their checks, and the TRPO
or PPO they build.

Every preset trained by an on-policy optimiser (the curricula of ch. 3, SNN
skill pretraining, the managers over frozen skills of ch. 2.4, HiPPO and its
flat baselines) holds an `OnPolicyOptimizer`: the library's own TRPO and
PPO configs, whose defaults a family changes by giving its own instances.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from mjx_scales import networks, ppo, trpo

ALGOS = ('ppo', 'trpo')
ACTIVATIONS = ('tanh', 'relu', 'swish')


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


# The flat presets' on-policy field names that a config tree with
# an OnPolicyOptimizer takes as short forms: each sets every leaf it fed.
OPTIMIZER_SHORT_FORMS = {
    'ppo_epochs': ('optimizer.ppo.epochs',),
    'ppo_minibatches': ('optimizer.ppo.num_minibatches',),
    'value_learning_rate': ('optimizer.trpo.value_learning_rate',
                            'optimizer.ppo.value_learning_rate'),
    'mean_bound_coef': ('optimizer.trpo.mean_bound_coef',
                        'optimizer.ppo.mean_bound_coef'),
}
