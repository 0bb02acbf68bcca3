"""End-to-end learning: the quick-start presets reach the issue's coverage bar.

PPO runs in the default suite (60 iterations, about 1.5-4 minutes on 2 CPU
cores); TRPO is marked slow (`pytest -m slow`), its recorded run is in the
README.
"""

import jax
import pytest

from train import presets


def _final_coverage(name: str) -> float:
  exp = presets.build_experiment(presets.PRESETS[name](), name)
  state = jax.jit(exp.init)(jax.random.PRNGKey(0))
  step = jax.jit(exp.step)
  for _ in range(exp.num_iterations):
    state, metrics = step(state)
  assert int(state.iteration) == exp.num_iterations
  return float(metrics['coverage'])


@pytest.mark.optimized
def test_ppo_point_mass_reaches_coverage_0_9():
  assert _final_coverage('point_ppo') >= 0.9


@pytest.mark.slow
@pytest.mark.optimized
def test_trpo_point_mass_reaches_coverage_0_9():
  assert _final_coverage('point_trpo') >= 0.9
