"""The unit the launcher runs: a jittable outer iteration plus what to log and plot."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp

from mjx_scales import trainer as trainer_lib
from mjx_scales.trainer import Trainer

# The train state and metrics of the library's trainer contract
# (mjx_scales/trainer.py): the launcher checkpoints the state whole and logs
# the scalar metrics.
TrainState = trainer_lib.TrainState
Metrics = trainer_lib.Metrics


@dataclasses.dataclass(frozen=True)
class Experiment:
  """What a preset builds: the library's `Trainer` plus what only the
  launcher needs.

  Attributes:
    name: preset name.
    config: the preset's frozen config dataclass (written to config.json).
    trainer: the method's `mjx_scales.trainer.Trainer` (init, step,
      evaluate, env_steps_per_iteration, task_metric), built by the
      library's factory; the Experiment exposes its fields as its own.
    num_iterations: outer iterations of a full run.
    plot: optional (plots_dir, history, arrays) -> None, writing one run's
      PNGs into the existing folder `plots_dir`; `history` is that run's
      scalar-metric dicts so far and `arrays` its latest non-scalar metrics
      (a sweep calls it once per seed, with plots/seed_K).
    acting: optional `Acting`: how the trained policy plays its task
      (`python -m train video`, `--video-every`, `python -m train pictures`).
    thesis_ref, description: the preset's (train/registry.py `Preset`);
      None: the config class's own attributes, if any.
  """

  name: str
  config: Any
  trainer: Trainer
  num_iterations: int
  plot: Callable[..., None] | None = None
  acting: Acting | None = None
  thesis_ref: str | None = None
  description: str | None = None

  @property
  def init(self) -> Callable[[jax.Array], TrainState]:
    """key -> train state (`Trainer.init`)."""
    return self.trainer.init

  @property
  def step(self) -> Callable[[TrainState], tuple[TrainState, Metrics]]:
    """train state -> (train state, metrics) (`Trainer.step`)."""
    return self.trainer.step

  @property
  def evaluate(self) -> Callable[..., jax.Array] | None:
    """(train state, key, episodes, deterministic) -> [K] (`Trainer.evaluate`,
    for `python -m train evaluate`); None without one."""
    return self.trainer.evaluate

  @property
  def env_steps_per_iteration(self) -> int:
    return self.trainer.env_steps_per_iteration

  @property
  def env_batch(self) -> int:
    return self.trainer.env_batch

  @property
  def task_metric(self) -> str:
    return self.trainer.task_metric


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
