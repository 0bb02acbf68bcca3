"""Tests of mjx_scales.curricula: properties, hand-computed values, learning."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_scales import curricula
from mjx_scales.curricula import goal_gan
from mjx_scales.curricula import goal_replay
from mjx_scales.curricula import labels as labels_lib
from mjx_scales.curricula import lsgan
from mjx_scales.curricula import sagg_riac

LOW, HIGH = (-5.0, -5.0), (5.0, 5.0)


def _keys(seed=0, num=2):
  return jax.random.split(jax.random.PRNGKey(seed), num)


def _in_bounds(goals, low=LOW, high=HIGH):
  goals = np.asarray(goals)
  return bool(np.all(goals >= np.asarray(low) - 1e-6) and
              np.all(goals <= np.asarray(high) + 1e-6))


def _rows_in(rows, table, atol=1e-6):
  dist = np.abs(np.asarray(rows)[:, None] - np.asarray(table)[None]).max(-1)
  return bool(np.all(dist.min(-1) <= atol))


# ---------------------------------------------------------------- goal replay


def _zero_gan(config):
  """A GanState of zeros, without compiling the network init."""
  shapes = jax.eval_shape(lambda key: lsgan.init_gan(key, config),
                          jax.random.PRNGKey(0))
  return jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), shapes)


def _min_pairwise(goals):
  goals = np.asarray(goals)
  if len(goals) < 2:
    return np.inf
  d = np.linalg.norm(goals[:, None] - goals[None], axis=-1)
  return d[~np.eye(len(goals), dtype=bool)].min()


def test_replay_properties_under_jit_and_vmap():
  capacity, eps = 24, 0.3
  init = jax.jit(goal_replay.init, static_argnums=(0, 1))
  insert = jax.jit(jax.vmap(goal_replay.insert, in_axes=(0, 0, 0, None)))
  sample = jax.jit(jax.vmap(goal_replay.sample, in_axes=(0, 0, None)),
                   static_argnums=2)
  one = init(capacity, 2)
  buf = jax.tree.map(lambda x: jnp.stack([x, x]), one)

  goals0, valid0 = sample(buf, _keys(1), 5)
  assert goals0.shape == (2, 5, 2) and not np.any(valid0)

  total = np.zeros(2, int)
  for step in range(6):
    k_goal, k_mask = jax.random.split(jax.random.PRNGKey(10 + step))
    goals = jax.random.uniform(k_goal, (2, 20, 2), minval=-2.0, maxval=2.0)
    goals = goals.at[:, 1].set(goals[:, 0])  # an in-batch duplicate
    mask = jax.random.bernoulli(k_mask, 0.8, (2, 20))
    buf, accepted = insert(buf, goals, mask, eps)
    assert not np.any(np.asarray(accepted) & ~np.asarray(mask))
    assert not np.any(np.asarray(accepted)[:, 0] & np.asarray(accepted)[:, 1])
    total += np.asarray(accepted).sum(-1)
    np.testing.assert_array_equal(buf.num_accepted, total)
    for s in range(2):
      size = int(buf.size[s])
      assert size <= capacity
      stored = np.asarray(buf.goals[s])[np.asarray(buf.valid[s])]
      assert len(stored) == size
      assert _min_pairwise(stored) > eps

  drawn, valid = sample(buf, _keys(2), 50)
  assert np.all(valid)
  for s in range(2):
    stored = np.asarray(buf.goals[s])[np.asarray(buf.valid[s])]
    assert _rows_in(drawn[s], stored)
  assert np.any(total > capacity), 'test should exercise the FIFO wrap'


# ---------------------------------------------------------------------- LSGAN


def test_lsgan_losses_hand_computed():
  d_data = jnp.array([0.5, -0.5, 2.0])
  labels = jnp.array([1.0, 0.0, 0.0])
  d_fake = jnp.array([0.0, 1.0])
  # Data: (0.5-1)^2, (-0.5+1)^2, (2+1)^2 -> mean 9.5/3; fakes: 1, 4 -> 2.5.
  v_d = lsgan.discriminator_loss_from_scores(d_data, labels, d_fake)
  np.testing.assert_allclose(v_d, 9.5 / 3 + 2.5, rtol=1e-6)
  # V(G) with c = 0: (0^2 + 1^2) / 2.
  np.testing.assert_allclose(lsgan.generator_loss_from_scores(d_fake), 0.5)
  np.testing.assert_allclose(
      lsgan.generator_loss_from_scores(d_fake, c=1.0), 0.5)


def test_lsgan_network_losses_with_zero_discriminator():
  # With D == 0 everywhere, V(D) = E[y 1 + (1-y) 1] + E[(0+1)^2] = 2 and
  # V(G) = (0-0)^2 = 0 whatever the labels: checks a, b, c reach the nets.
  config = lsgan.GanConfig(goal_low=LOW, goal_high=HIGH)
  state = _zero_gan(config)
  zero_d = state.discriminator
  goals = jax.random.uniform(jax.random.PRNGKey(1), (10, 2), minval=-5,
                             maxval=5)
  labels = (jnp.arange(10) % 2).astype(jnp.float32)
  z = jax.random.normal(jax.random.PRNGKey(2), (7, config.noise_dim))
  @jax.jit
  def losses(gen, disc):
    return (lsgan._disc_loss(disc, config, gen, config.normalise(goals),
                             labels, z),
            lsgan._gen_loss(gen, config, disc, z))

  d_loss, g_loss = losses(state.generator, zero_d)
  np.testing.assert_allclose([d_loss, g_loss], [2.0, 0.0], atol=1e-6)
  np.testing.assert_allclose(config.denormalise(config.normalise(goals)),
                             goals, atol=1e-5)


def test_generator_and_discriminator_sizes_follow_thesis():
  config = lsgan.GanConfig(goal_low=LOW, goal_high=HIGH)
  state = _zero_gan(config)
  gen = [leaf.shape for leaf in jax.tree.leaves(state.generator)
         if leaf.ndim == 2]
  disc = [leaf.shape for leaf in jax.tree.leaves(state.discriminator)
          if leaf.ndim == 2]
  assert gen == [(4, 128), (128, 128), (128, 2)]
  assert disc == [(2, 256), (256, 256), (256, 1)]


@functools.partial(jax.jit, static_argnums=(3,))
def _fit(key, points, labels, iterations):
  """Trains a fresh GAN; samples 2000 noise-free goals from it."""
  config = lsgan.GanConfig(goal_low=LOW, goal_high=HIGH)
  k_init, k_fit, k_sample = jax.random.split(key, 3)
  state = lsgan.init_gan(k_init, config)
  state, losses = lsgan.train_gan(state, k_fit, points, labels, iterations)
  return lsgan.sample_goals(state, k_sample, 2000, 0.0), losses


def test_pretrain_matches_a_box():
  # Shares _fit's compilation with the next test (same shapes).
  lo, hi = jnp.array([1.0, -2.0]), jnp.array([3.0, 0.0])
  points = jax.random.uniform(jax.random.PRNGKey(1), (1000, 2), minval=lo,
                              maxval=hi)
  samples, losses = jax.vmap(_fit, in_axes=(0, None, None, None))(
      _keys(0), points, jnp.ones(1000), 500)
  assert losses['d_loss'].shape == (2, 500)
  for s in np.asarray(samples):
    assert _in_bounds(s)
    # Target: mean (2, -1), std 0.58 per axis, in [-5, 5]^2.
    np.testing.assert_allclose(s.mean(0), [2.0, -1.0], atol=1.0)
    assert np.all(s.std(0) > 0.2) and np.all(s.std(0) < 1.0)
    inside = np.all((s > np.asarray(lo) - 0.5) & (s < np.asarray(hi) + 0.5),
                    -1)
    assert inside.mean() > 0.75


def test_labels_teach_generator_to_avoid_negatives():
  goals = jax.random.uniform(jax.random.PRNGKey(4), (1000, 2), minval=-5,
                             maxval=5)
  labels = (goals[:, 0] > 0).astype(jnp.float32)
  samples, _ = jax.vmap(_fit, in_axes=(0, None, None, None))(
      _keys(1), goals, labels, 500)
  for s in np.asarray(samples):
    assert (s[:, 0] > 0).mean() > 0.8


def test_sample_goals_noise_and_clip():
  # Zero nets: G(z) = tanh(0) is the centre (0, 0) of the goal space.
  config = lsgan.GanConfig(goal_low=(-5.0, 0.0), goal_high=(5.0, 4.0))
  state = _zero_gan(config)
  sample = jax.jit(lsgan.sample_goals, static_argnums=2)
  key = jax.random.PRNGKey(1)
  clean = np.asarray(sample(state, key, 2000, 0.0))
  np.testing.assert_allclose(clean, np.tile([0.0, 2.0], (2000, 1)))
  noisy = np.asarray(sample(state, key, 2000, 1.0))
  np.testing.assert_allclose(noisy.std(0), [1.0, 1.0], atol=0.06)
  wide = np.asarray(sample(state, key, 2000, 100.0))
  assert _in_bounds(wide, config.goal_low, config.goal_high)
  assert np.mean(np.abs(wide[:, 0]) >= 5 - 1e-6) > 0.5  # clipped


# ------------------------------------------------------------------- Goal GAN


def _small_goal_gan(**overrides):
  kwargs = dict(num_new=20, num_replay=10, gan_iterations=5,
                pretrain_iterations=5, replay_capacity=64, replay_eps=0.5,
                goal_noise=0.5)
  kwargs.update(overrides)
  return curricula.make_goal_gan(LOW, HIGH, **kwargs)


def _synthetic_returns(goals, radius=2.0):
  """Success falls off with distance from the origin: a GOID ring."""
  dist = jnp.linalg.norm(goals, axis=-1)
  return jnp.clip(1.5 - dist / radius, 0.0, 1.0)


def test_goal_gan_jit_vmap_and_replay():
  cur = _small_goal_gan()
  bootstrap = jax.random.normal(jax.random.PRNGKey(0), (50, 2))

  @jax.jit
  @jax.vmap
  def run(key):
    # One program (one compilation): init, propose, update, propose.
    k_init, k_p1, k_up, k_p2 = jax.random.split(key, 4)
    state = cur.init(k_init, bootstrap)
    goals, state = cur.propose(state, k_p1)
    empty_size = state.replay.size
    returns = _synthetic_returns(goals)
    state, metrics = cur.update(state, k_up, goals, curricula.Feedback(returns))
    goals2, _ = cur.propose(state, k_p2)
    return goals, returns, empty_size, state, metrics, goals2

  goals, returns, empty_size, state, metrics, goals2 = run(_keys(0))
  assert goals.shape == (2, 30, 2) and _in_bounds(goals) and _in_bounds(goals2)
  np.testing.assert_array_equal(empty_size, [0, 0])
  for key in ('frac_goid', 'frac_high', 'frac_low', 'new/frac_goid',
              'replay_size', 'd_loss', 'g_loss'):
    assert metrics[key].shape == (2,), key
  assert not np.allclose(goals[0], goals[1])  # seeds differ
  for s in range(2):
    r = np.asarray(returns[s])
    np.testing.assert_allclose(metrics['frac_goid'][s],
                               np.mean((r >= 0.1) & (r <= 0.9)), rtol=1e-6)
    np.testing.assert_allclose(metrics['frac_low'][s], np.mean(r < 0.1))
    stored = np.asarray(state.replay.goals[s])[np.asarray(
        state.replay.valid[s])]
    assert len(stored) == int(metrics['replay_size'][s]) > 0
    # Default replay_filter='not_low': only goals with R >= r_min go in.
    assert np.all(np.asarray(_synthetic_returns(jnp.asarray(stored))) >= 0.1)
    # The last third now comes from the replay.
    assert _rows_in(goals2[s, 20:], stored)


def test_goal_gan_logs_the_feasible_share_of_its_goals():
  """Given the task's feasible set, the update logs which share of the
  generated goals ('new/') and of all proposals lie in it."""
  cur = _small_goal_gan(is_feasible=lambda g: g[:, 0] > 0)
  state = cur.init(jax.random.PRNGKey(0), jnp.ones((8, 2)))
  goals = jnp.zeros((30, 2)).at[:5, 0].set(1.0).at[20:26, 0].set(1.0)
  _, metrics = jax.jit(cur.update)(state, jax.random.PRNGKey(1), goals,
                                   curricula.Feedback(jnp.zeros(30)))
  np.testing.assert_allclose(metrics['new/frac_feasible'], 5 / 20)
  np.testing.assert_allclose(metrics['frac_feasible'], 11 / 30)
  _, metrics = _small_goal_gan().update(
      state, jax.random.PRNGKey(1), goals, curricula.Feedback(jnp.zeros(30)))
  assert 'frac_feasible' not in metrics


def test_goal_gan_label_modes():
  returns = jnp.array([0.0, 0.05, 0.5, 0.95, 1.0])
  before = jnp.array([0.0, 0.5, 0.5, 0.5, 1.0])
  label = functools.partial(goal_gan._labels, r_min=0.1, r_max=0.9,
                            lp_threshold=0.2)
  np.testing.assert_array_equal(label('goid', returns, None),
                                [0, 0, 1, 0, 0])
  np.testing.assert_array_equal(label('fit_all', returns, None), [1] * 5)
  np.testing.assert_array_equal(label('learning_progress', returns, before),
                                [0, 1, 0, 1, 0])
  lp = _small_goal_gan(label_mode='learning_progress')
  state = jax.eval_shape(lp.init, jax.random.PRNGKey(0), jnp.zeros((8, 2)))
  with pytest.raises(ValueError, match='needs returns_before'):
    jax.eval_shape(lp.update, state, jax.random.PRNGKey(1), jnp.zeros((30, 2)),
                   curricula.Feedback(jnp.zeros(30)))
  with pytest.raises(ValueError):
    curricula.make_goal_gan(LOW, HIGH, label_mode='nope')
  np.testing.assert_array_equal(
      goal_gan._replay_mask('not_low', returns, 0.1, 0.9),
      [False, False, True, True, True])


def test_label_helpers():
  r = jnp.array([0.0, 0.1, 0.5, 0.9, 1.0])
  np.testing.assert_array_equal(labels_lib.goid_labels(r), [0, 1, 1, 1, 0])
  m = labels_lib.difficulty_metrics(r)
  np.testing.assert_allclose([m['frac_goid'], m['frac_high'], m['frac_low']],
                             [0.6, 0.4, 0.2], rtol=1e-6)
  np.testing.assert_array_equal(
      labels_lib.learning_progress_labels(r, r[::-1], 0.5), [1, 1, 0, 1, 1])


# -------------------------------------------------------- uniform / rejection


def test_uniform_jit_vmap():
  cur = curricula.make_uniform(curricula.box_sampler(LOW, HIGH), 40)
  state = jax.vmap(cur.init, in_axes=(0, None))(_keys(0), jnp.zeros((3, 2)))
  goals, state = jax.jit(jax.vmap(cur.propose))(state, _keys(1))
  assert goals.shape == (2, 40, 2) and _in_bounds(goals)
  assert not np.allclose(goals[0], goals[1])
  state, m = jax.jit(jax.vmap(cur.update))(
      state, _keys(2), goals, curricula.Feedback(jnp.full((2, 40), 0.5)))
  np.testing.assert_array_equal(m['frac_goid'], [1.0, 1.0])
  np.testing.assert_array_equal(state.step, [1, 1])


def test_rejection_oracle_with_estimator():
  cur = curricula.make_rejection_oracle(curricula.box_sampler(LOW, HIGH), 20,
                                        num_candidates=400)
  estimator = lambda goals, key: _synthetic_returns(goals)
  state = jax.vmap(cur.init, in_axes=(0, None))(_keys(0), jnp.zeros((3, 2)))
  propose = jax.jit(jax.vmap(
      functools.partial(cur.propose, policy=curricula.PolicyView(
          estimate_returns=estimator))))
  goals, state = propose(state, _keys(1))
  assert goals.shape == (2, 20, 2)
  for s in np.asarray(goals):
    r = np.asarray(_synthetic_returns(jnp.asarray(s)))
    assert np.all((r >= 0.1) & (r <= 0.9))
    assert len(np.unique(s, axis=0)) == 20  # distinct while enough in GOID


def test_rejection_oracle_nearest_neighbour_fallback():
  cur = curricula.make_rejection_oracle(curricula.box_sampler(LOW, HIGH), 20,
                                        num_candidates=2000, nn_radius=1.0)
  state = jax.vmap(cur.init, in_axes=(0, None))(_keys(0), jnp.zeros((3, 2)))
  propose = jax.jit(jax.vmap(cur.propose))
  first, _ = propose(state, _keys(1))  # no history: uniform candidates
  assert _in_bounds(first)
  trained = jax.random.uniform(jax.random.PRNGKey(5), (2, 20, 2), minval=-5,
                               maxval=5)
  returns = jnp.tile(jnp.where(jnp.arange(20) < 10, 0.5, 0.0), (2, 1))
  state, _ = jax.jit(jax.vmap(cur.update))(state, _keys(2), trained,
                                           curricula.Feedback(returns))
  goals, _ = propose(state, _keys(3))
  for s in range(2):
    d = np.linalg.norm(np.asarray(goals[s])[:, None] -
                       np.asarray(trained[s])[None], axis=-1)
    nearest = d.argmin(-1)
    assert np.all(d.min(-1) <= 1.0 + 1e-5) and np.all(nearest < 10)


# ----------------------------------------------------------------- SAGG-RIAC


def test_interest_and_competence_hand_computed():
  comps = jnp.array([-1.0, -1.0, 0.0, 0.0, 7.0])
  sel = jnp.array([True, True, True, True, False])
  # Older half sums to -2, newer to 0, over 4 entries: 0.5.
  np.testing.assert_allclose(sagg_riac.interest(comps, sel, 100), 0.5)
  # A window of 2 keeps only the two newest selected (both 0).
  np.testing.assert_allclose(sagg_riac.interest(comps, sel, 2), 0.0)
  np.testing.assert_allclose(
      sagg_riac.interest(comps, jnp.array([1, 0, 0, 0, 0], bool), 100), 0.0)

  goals = jnp.array([[4.0, 0.0], [4.0, 0.0], [4.0, 0.0], [0.1, 0.0]])
  achieved = jnp.array([[2.0, 0.0], [3.8, 0.0], [-40.0, 0.0], [0.0, 0.0]])
  c = sagg_riac.competence(goals, achieved, jnp.zeros(2), threshold=0.1,
                           reach_eps=None)
  # -2/4; 0.2/4 = 0.05 < eps_C -> reached; floored at -1; 0.1/0.1 = 1 miss.
  np.testing.assert_allclose(c, [-0.5, 0.0, -1.0, -1.0], rtol=1e-6)
  c = sagg_riac.competence(goals, achieved, jnp.zeros(2), reach_eps=0.5)
  np.testing.assert_allclose(c[3], 0.0)


def _sagg_rollouts(goals, key, radius):
  """Synthetic policy: reaches goals within `radius`, stops short otherwise."""
  dist = jnp.linalg.norm(goals, axis=-1, keepdims=True)
  reach = dist < radius
  achieved = jnp.where(reach, goals + 0.05 * jax.random.normal(key,
                                                               goals.shape),
                       goals * radius / jnp.maximum(dist, 1e-6) * 0.9)
  return achieved, reach[:, 0].astype(jnp.float32)


def _check_partition(state, max_regions, max_goals, probe_key):
  n = int(state.num_regions)
  assert 1 <= n <= max_regions
  low = np.asarray(state.low[:n])
  high = np.asarray(state.high[:n])
  assert np.all(high > low)
  np.testing.assert_allclose(np.prod(high - low, -1).sum(), 100.0, rtol=1e-4)
  probes = np.asarray(jax.random.uniform(probe_key, (2000, 2), minval=-5,
                                         maxval=5))
  probes = np.concatenate([probes, [[5.0, 5.0], [-5.0, -5.0], [5.0, -5.0]]])
  top = np.asarray(HIGH)
  below = (probes[:, None] < high) | ((high >= top) & (probes[:, None] <= high))
  inside = np.all((probes[:, None] >= low) & below, -1)
  np.testing.assert_array_equal(inside.sum(-1), 1)  # tiles, no overlap
  w = state.points.shape[1]
  counts = np.asarray(state.num_points[:n])
  if n < max_regions:
    assert np.all(counts <= max_goals + 1)
  for r in range(n):
    pts = np.asarray(state.points[r, :min(counts[r], w)])
    assert np.all(pts >= low[r] - 1e-6) and np.all(pts <= high[r] + 1e-6)


def test_sagg_riac_partition_under_jit_vmap():
  max_regions, max_goals = 16, 10
  cur = curricula.make_sagg_riac(LOW, HIGH, num_goals=40,
                                 max_regions=max_regions, window=10,
                                 max_goals=max_goals, reach_eps=0.5,
                                 num_split_candidates=16)
  state = jax.vmap(cur.init, in_axes=(0, None))(_keys(0), jnp.zeros((3, 2)))

  @jax.jit
  def step(state, key, radius):
    def one(s, k):
      k_prop, k_roll, k_up = jax.random.split(k, 3)
      goals, s = cur.propose(s, k_prop)
      achieved, returns = _sagg_rollouts(goals, k_roll, radius)
      s, metrics = cur.update(s, k_up, goals,
                                curricula.Feedback(returns,
                                                   achieved=achieved))
      return s, metrics, goals
    return jax.vmap(one)(state, key)

  below_cap_seen = False
  for it in range(4):
    state, metrics, goals = step(state, _keys(10 + it), 1.0 + it)
    assert goals.shape == (2, 40, 2) and _in_bounds(goals)
    np.testing.assert_array_equal(metrics['num_regions'], state.num_regions)
    for s in range(2):
      one = jax.tree.map(lambda x: x[s], state)
      _check_partition(one, max_regions, max_goals, jax.random.PRNGKey(it))
      below_cap_seen |= int(one.num_regions) < max_regions
  assert below_cap_seen
  np.testing.assert_array_equal(state.num_regions, [max_regions] * 2)
  with pytest.raises(ValueError, match='SAGG-RIAC needs achieved'):
    cur.update(one, jax.random.PRNGKey(0), goals[0],
               curricula.Feedback(jnp.zeros(40)))


def test_sagg_riac_modes_follow_interest():
  # One high-interest leaf: modes 1 and 3 must draw from it (or near it).
  cur = curricula.make_sagg_riac(LOW, HIGH, num_goals=400, max_regions=4,
                                 window=10, max_goals=10)
  spec = sagg_riac._Spec(LOW, HIGH, 4, 10, 10, 8)
  state = sagg_riac.init_regions(spec)
  state = state.replace(
      low=state.low.at[1].set(jnp.array([0.0, -5.0])),
      high=state.high.at[0].set(jnp.array([0.0, 5.0])).at[1].set(
          jnp.array([5.0, 5.0])),
      num_regions=jnp.array(2, jnp.int32),
      points=state.points.at[1, :4].set(jnp.array([[2.0, 2.0]] * 4)),
      competences=state.competences.at[1, :4].set(
          jnp.array([-1.0, -1.0, 0.0, 0.0])),
      num_points=state.num_points.at[1].set(4))
  goals, _ = jax.jit(cur.propose)(state, jax.random.PRNGKey(0))
  right = np.mean(np.asarray(goals)[:, 0] >= 0)
  # p1 + p3 = 0.8 of the goals from the right leaf, p2 = 0.2 uniform.
  assert 0.8 < right < 0.98


# ----------------------------------------------------------------- self-play


def test_self_play_rewards():
  t_a, t_b = jnp.array([10, 30, 5]), jnp.array([25, 20, 5])
  np.testing.assert_array_equal(curricula.alice_reward(t_a, t_b), [15, 0, 0])
  np.testing.assert_allclose(curricula.alice_reward(t_a, t_b, 0.1),
                             [1.5, 0, 0], rtol=1e-6)
  np.testing.assert_array_equal(curricula.bob_reward(t_b, 0.5),
                                [-12.5, -10, -2.5])
  t = curricula.bob_time(jnp.array([True, False, True]), jnp.array([3, 7, 99]),
                         50)
  np.testing.assert_array_equal(t, [4, 50, 50])



def test_learning_progress_labels_come_from_before_and_after():
  """The labels compare each goal's success before and after the policy
  updates (the feedback's two fields), not the overall success rate."""
  lp = _small_goal_gan(label_mode='learning_progress', lp_threshold=0.5)
  goals = jax.random.uniform(jax.random.PRNGKey(3), (30, 2), minval=-1,
                             maxval=1)
  zeros, ones = jnp.zeros(30), jnp.ones(30)

  @jax.jit
  def frac_labelled(before, after):
    state = lp.init(jax.random.PRNGKey(0), goals[:8])
    feedback = curricula.Feedback(zeros, returns_before=before,
                                  returns_after=after)
    _, metrics = lp.update(state, jax.random.PRNGKey(1), goals, feedback)
    return metrics['frac_labelled']

  assert float(frac_labelled(zeros, ones)) == 1.0
  assert float(frac_labelled(ones, ones)) == 0.0
