"""A toy preset registry for the launcher tests (train.presets's API).

`toy` fits a linear model to fresh random data with Adam: its state holds
params, an optax Adam state, an RNG key and an iteration counter, and each
step draws new data from the key, so restoring the wrong key (or none)
changes every later metric.
"""

from __future__ import annotations

if __name__ == '__main__':
  # As `python -m train` does, before the heavy imports: a signal from
  # here on is recorded, never lost (train/stop_signals.py).
  from train import stop_signals  # pylint: disable=g-import-not-at-top
  stop_signals.install()

import dataclasses  # pylint: disable=g-import-not-at-top,wrong-import-position
import os
import pathlib
import time

import jax
import jax.numpy as jnp
import optax

from mjx_scales.trainer import Trainer
from train.experiment import Experiment

_DIM = 4
SLEEP_ENV = 'LAUNCHER_TOY_SLEEP_S'


@dataclasses.dataclass(frozen=True)
class QuickConfig:
  """The toy without a task field, so the CLI need not import envs."""

  thesis_ref = 'test, Fig. 0.1'
  description = 'the toy, without a task to validate'

  seed: int = 0
  learning_rate: float = 0.05
  batch_size: int = 32
  noise: float = 0.1
  hidden: tuple[int, ...] = (4,)
  use_bias: bool = True
  iterations: int = 12
  # Poisons the parameters with NaN at this iteration (0: never), for the
  # launcher's non-finite guard.
  nan_at: int = 0

  def validate(self) -> None:
    if not self.learning_rate > 0:
      raise ValueError(f'learning_rate must be > 0, got {self.learning_rate}')
    if self.batch_size < 1:
      raise ValueError(f'batch_size must be >= 1, got {self.batch_size}')


@dataclasses.dataclass(frozen=True)
class ToyConfig(QuickConfig):
  """A toy regression 'task' that reports a coverage-like metric."""

  thesis_ref = 'test, Fig. 0.0'
  description = 'toy linear regression with Adam (launcher tests)'

  task: str = 'point_2d'


PRESETS = {'toy': ToyConfig, 'quick': QuickConfig}


def build_experiment(config: QuickConfig) -> Experiment:
  # Slows each step down with a host sleep, for the SIGKILL test to kill a
  # run midway. Not a config field: the resumed run compares equal to an
  # unslowed one, whose compiled programs the persistent cache holds (a
  # program with a host callback is never cached).
  sleep_s = float(os.environ.get(SLEEP_ENV, '0'))
  opt = optax.adam(config.learning_rate)
  true_w = jnp.linspace(-1.0, 1.0, _DIM)

  def init(key):
    key, sub = jax.random.split(key)
    params = {'w': 0.1 * jax.random.normal(sub, (_DIM,)),
              'b': jnp.zeros(())}
    return {'params': params, 'opt': opt.init(params), 'key': key,
            'iteration': jnp.zeros((), jnp.int32)}

  def loss_fn(params, x, y):
    pred = x @ params['w'] + (params['b'] if config.use_bias else 0.0)
    return jnp.mean((pred - y) ** 2), pred - y

  def step(state):
    key, kx, kn = jax.random.split(state['key'], 3)
    x = jax.random.normal(kx, (config.batch_size, _DIM))
    y = x @ true_w + config.noise * jax.random.normal(kn, (config.batch_size,))
    (loss, err), grads = jax.value_and_grad(loss_fn, has_aux=True)(
        state['params'], x, y)
    updates, opt_state = opt.update(grads, state['opt'])
    params = optax.apply_updates(state['params'], updates)
    if config.nan_at:  # static: the default program is unchanged
      poison = state['iteration'] + 1 == config.nan_at
      params = jax.tree.map(lambda p: jnp.where(poison, jnp.nan, p), params)
    if sleep_s:
      jax.debug.callback(lambda: time.sleep(sleep_s))
    new = {'params': params, 'opt': opt_state, 'key': key,
           'iteration': state['iteration'] + 1}
    metrics = {'loss': loss, 'coverage': jnp.exp(-loss),
               'counter': new['iteration'], 'errors': err}
    return new, metrics

  def plot(plots_dir, history, arrays):
    import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
    # What a single-run plot relies on, sweeps included (the launcher warns
    # on a failing plot; the tests check for warnings).
    assert arrays['errors'].shape == (config.batch_size,), arrays
    assert len({r['seed'] for r in history}) == 1
    fig, ax = plt.subplots()
    ax.plot([r['loss'] for r in history])
    fig.savefig(pathlib.Path(plots_dir) / 'toy_loss.png')
    plt.close(fig)

  return Experiment(name=type(config).__name__, config=config,
                    trainer=Trainer(init=init, step=step, evaluate=None,
                                    env_steps_per_iteration=config.batch_size,
                                    task_metric='coverage'),
                    num_iterations=config.iterations, plot=plot)


if __name__ == '__main__':
  # `python tests/launcher_toy.py ARGS`: the CLI with this registry, for the
  # subprocess tests.
  import sys  # pylint: disable=g-import-not-at-top
  from train import cli  # pylint: disable=g-import-not-at-top
  sys.exit(cli.main(sys.argv[1:], registry=sys.modules[__name__]))
