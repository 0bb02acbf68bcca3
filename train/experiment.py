"""The unit the launcher runs: a jittable outer iteration plus what to log and plot."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Mapping

import jax

# A train state is any pytree of arrays (params, optimiser state, normaliser,
# curriculum buffers, RNG key, iteration counter). It must be everything a
# resumed run needs: the launcher checkpoints it whole.
TrainState = Any
# Scalars (shape []) are logged to metrics.jsonl and TensorBoard; any other
# array (e.g. per-goal success [K], the goals of this iteration [B, 2]) is kept
# for plots only.
Metrics = Mapping[str, jax.Array]


@dataclasses.dataclass(frozen=True)
class Experiment:
  """What a preset builds.

  Attributes:
    name: preset name.
    config: the preset's frozen config dataclass (written to config.json).
    init: key -> train state. Pure and jittable.
    step: train state -> (train state, metrics): one outer iteration, pure and
      jittable, no host round-trips. Its RNG key lives in the train state.
    num_iterations: outer iterations of a full run.
    env_steps_per_iteration: env steps one outer iteration simulates.
    task_metric: the headline metric's key in `metrics` (e.g. 'coverage').
    plot: optional (plots_dir, history, arrays) -> None, writing one run's
      PNGs into the existing folder `plots_dir`; `history` is that run's
      scalar-metric dicts so far and `arrays` its latest non-scalar metrics
      (a sweep calls it once per seed, with plots/seed_K).
    evaluate: optional (train state, key, episodes, deterministic) -> [K]
      the task metric's per-point values measured afresh on its test points,
      `episodes` episodes each (`python -m train evaluate`); episodes and
      deterministic are static under jit. The task metric is their mean.
  """

  name: str
  config: Any
  init: Callable[[jax.Array], TrainState]
  step: Callable[[TrainState], tuple[TrainState, Metrics]]
  num_iterations: int
  env_steps_per_iteration: int
  task_metric: str = 'coverage'
  plot: Callable[..., None] | None = None
  evaluate: Callable[..., jax.Array] | None = None
