"""The unit the launcher runs: a jittable outer iteration plus what to log and plot."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Mapping

import jax
import jax.numpy as jnp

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
    acting: optional `Acting`: how the trained policy plays its task
      (`python -m train video`, `--video-every`, `python -m train pictures`).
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
  acting: Acting | None = None


@dataclasses.dataclass(frozen=True)
class Acting:
  """The trained policy in its env, for watching it act.

  Attributes:
    env: the `envs.MjxTaskEnv` whose every step is a control step of the
      robot (a manager over skills is given as a flat policy on the task env,
      so that every low-level step can be drawn).
    policy: deterministic -> the `rollout.Policy` acting on `env`.
    params: (train state of one seed, num) -> the policy's params for a
      batch of num episodes.
    test_tasks: (key, num) -> `envs.Task` batch: the preset's test points
      (goals of the coverage metric, starts from rho_0, or the env's own
      tasks), cycled if num exceeds them.
    horizon: steps of an episode.
  """

  env: Any
  policy: Callable[[bool], Any]
  params: Callable[[TrainState, int], Any]
  test_tasks: Callable[[jax.Array, int], Any]
  horizon: int


def cycled(points: jax.Array, num: int) -> jax.Array:
  """[num, d]: points [K, d] repeated in order until there are num."""
  return points[jnp.arange(num) % points.shape[0]]


def own_tasks(env) -> Callable[[jax.Array, int], Any]:
  """(key, num) -> num tasks from the env's own distribution."""
  return lambda key, num: jax.vmap(env.sample_task)(jax.random.split(key,
                                                                     num))
