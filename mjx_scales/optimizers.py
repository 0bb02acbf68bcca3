"""The optimiser contract every learner meets: a NamedTuple of two pure
functions, as optax's `GradientTransformation(init, update)`.

PPO, TRPO, DDPG, SAC and HiPPO's PPO build one; the trainers
(curriculum_training, task_training, skill_training, her_training, guapo) take
any of them.
"""

from __future__ import annotations

from typing import Any, NamedTuple


class PolicyOptimizer(NamedTuple):
  """init(params) -> opt_state; update(params, opt_state, batch, key) ->
  (params, opt_state, metrics)."""

  init: Any
  update: Any
