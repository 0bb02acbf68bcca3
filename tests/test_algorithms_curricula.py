"""The curricula's defining computations against independent ones.

What the Goal GAN learns from labelled goals and the c of its generator's
loss (Eq. 3.5), GOID's bounds (Eq. 3.4), the replayed starts of the reverse
curriculum (Algorithm 5), and SAGG-RIAC's split criterion and
interest-weighted region choice, on tiny hand-made inputs. No env is
stepped.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

import tolerances
from mjx_scales import curricula
from mjx_scales.curricula import brownian, goal_gan, goal_replay, labels
from mjx_scales.curricula import lsgan, sagg_riac

LOW, HIGH = (-1.0, -1.0), (1.0, 1.0)


# ---------------------------------------------------------------- Goal GAN


def test_goid_labels_include_both_bounds():
  returns = jnp.array([0.0, 0.0999, 0.1, 0.5, 0.9, 0.9001, 1.0])
  np.testing.assert_array_equal(labels.goid_labels(returns, 0.1, 0.9),
                                [0, 0, 1, 1, 1, 0, 0])
  # Default bounds are the thesis's 0.1 and 0.9 (Sec. 3.4).
  np.testing.assert_array_equal(labels.goid_labels(returns),
                                [0, 0, 1, 1, 1, 0, 0])


def test_goal_gan_discriminator_learns_to_prefer_the_goid_region():
  cur = goal_gan.make_goal_gan(
      LOW, HIGH, num_new=8, num_replay=8, gan_iterations=300,
      pretrain_iterations=0, generator_hidden=(8,),
      discriminator_hidden=(32, 32), noise_dim=2)
  goals = jax.random.uniform(jax.random.PRNGKey(1), (256, 2), minval=-1,
                             maxval=1)
  right = goals[:, 0] > 0
  # GOID on the right half, never reached on the left.
  returns = jnp.where(right, 0.5, 0.0)

  @jax.jit
  def train(key):
    state = cur.init(key, goals[:8])
    state, _ = cur.update(state, key, goals, curricula.Feedback(returns))
    return lsgan.discriminate(state.gan, goals)

  scores = np.asarray(train(jax.random.PRNGKey(2)))
  right = np.asarray(right)
  # D pulls positives towards b = 1 and negatives towards a = -1 (the
  # generator's fakes, spread over the box, pull everything towards a).
  assert scores[right].mean() - scores[~right].mean() > 0.3
  assert np.mean(scores[right] > scores[~right].mean()) > 0.9


def test_lsgan_generator_loss_is_pulled_towards_c():
  # V(G) = E[(D(G(z)) - c)^2]: scores at 1 cost 1 for c = 0 and 0 for c = 1.
  ones = jnp.ones(4)
  np.testing.assert_allclose(lsgan.generator_loss_from_scores(ones, 0.0), 1.0)
  np.testing.assert_allclose(lsgan.generator_loss_from_scores(ones, 1.0), 0.0)
  np.testing.assert_allclose(
      lsgan.generator_loss_from_scores(jnp.array([0.0, 2.0]), 1.0), 1.0)
  # Through the networks: a discriminator that scores 0 everywhere costs
  # c^2, so the config's c must reach the generator's loss.
  z = jax.random.normal(jax.random.PRNGKey(0), (5, 4))
  for c in (0.0, 1.0, -0.5):
    config = lsgan.GanConfig(goal_low=LOW, goal_high=HIGH, c=c,
                             generator_hidden=(4,), discriminator_hidden=(4,))
    state = lsgan.init_gan(jax.random.PRNGKey(1), config)
    zero_d = jax.tree.map(jnp.zeros_like, state.discriminator)
    loss = lsgan._gen_loss(state.generator, config, zero_d, z)  # pylint: disable=protected-access
    np.testing.assert_allclose(loss, c * c, atol=1e-7)


# ---------------------------------------------------------------- Brownian


def _first_seeds(key, seeds, seed_valid, num_out):
  """A SampleNearby stand-in: the first valid seed, num_out times."""
  del key
  return (jnp.broadcast_to(seeds[jnp.argmax(seed_valid)], (num_out,)
                           + seeds.shape[1:]), jnp.ones((num_out,), bool))


def test_brownian_propose_appends_replayed_old_starts():
  num_new, num_old = 4, 6
  cur = brownian.make_brownian(_first_seeds, num_new=num_new,
                               num_old=num_old, replay_capacity=32)
  goal = jnp.array([9.0, 9.0])
  state = cur.init(jax.random.PRNGKey(0), goal[None])
  # Past good starts in the replay, none of them the seed.
  old = jnp.stack([jnp.arange(5.0), -jnp.arange(5.0)], -1)
  replay, _ = goal_replay.insert(state.replay, old, jnp.ones(5, bool), 0.0)
  state = state.replace(replay=replay)
  stored = {tuple(r) for r in np.asarray(replay.goals[:int(replay.size)])}
  seen = set()
  for i in range(8):
    starts, _ = cur.propose(state, jax.random.PRNGKey(i))
    starts = np.asarray(starts)
    assert starts.shape == (num_new + num_old, 2)
    # N_new from SampleNearby around the seeds ...
    np.testing.assert_array_equal(starts[:num_new],
                                  np.broadcast_to(goal, (num_new, 2)))
    # ... then N_old drawn from starts_old.
    rows = {tuple(r) for r in starts[num_new:]}
    assert rows <= stored
    seen |= rows
  # Over a few draws the replay's rows, old ones included, all come back.
  assert seen == stored


# ---------------------------------------------------------------- SAGG-RIAC


def test_sagg_riac_cuts_where_the_interest_differs_most():
  # 100 points uniform in [0, 1]^2, in time order. Those with x < 0.3 were
  # learnt (competence rising from -1 to 0: high interest), the rest never
  # change (interest 0). The most balanced cuts sit at 0.5; the one that
  # separates the interests is x = 0.3.
  n = 100
  spec = sagg_riac._Spec((0.0, 0.0), (1.0, 1.0), 4, n, n, 200)  # pylint: disable=protected-access
  points = jax.random.uniform(jax.random.PRNGKey(0), (n, 2))
  learnt = points[:, 0] < 0.3
  comps = jnp.where(learnt, -1.0 + jnp.arange(n) / n, -0.5)
  dim, value, left = sagg_riac._best_cut(  # pylint: disable=protected-access
      jax.random.PRNGKey(1), spec, spec.lo, spec.hi, points, comps,
      jnp.ones(n, bool))
  assert int(dim) == 0
  assert abs(float(value) - 0.3) < 0.05
  np.testing.assert_array_equal(left, points[:, 0] < value)


def test_sagg_riac_draws_regions_in_proportion_to_their_interest():
  # Three leaves side by side on x with interests 1 : 2 : 5: competence
  # jumps of 0.1, 0.2 and 0.5 between the older and the newer two of four
  # points, so |sum(older) - sum(newer)| / 4 = jump / 2.
  spec = sagg_riac._Spec((0.0, 0.0), (3.0, 1.0), 4, 4, 4, 8)  # pylint: disable=protected-access
  state = sagg_riac.init_regions(spec)
  jumps = jnp.array([0.1, 0.2, 0.5])
  state = state.replace(
      low=state.low.at[:3].set(jnp.array([[0.0, 0.0], [1.0, 0.0],
                                          [2.0, 0.0]])),
      high=state.high.at[:3].set(jnp.array([[1.0, 1.0], [2.0, 1.0],
                                            [3.0, 1.0]])),
      num_regions=jnp.array(3, jnp.int32),
      points=state.points.at[:3, :4].set(
          jnp.array([0.5, 1.5, 2.5])[:, None, None] * jnp.array([1.0, 0.0])
          + 0.5 * jnp.array([0.0, 1.0])),
      competences=state.competences.at[:3, :4].set(
          jnp.stack([-jumps, -jumps, 0 * jumps, 0 * jumps], -1)),
      num_points=state.num_points.at[:3].set(4))
  interests = np.asarray(sagg_riac.region_interests(state, spec.window))
  np.testing.assert_allclose(interests[:3], np.asarray(jumps) / 2,
                             rtol=tolerances.rtol(4))
  num = 4000
  goals = jax.jit(sagg_riac.self_generate, static_argnums=(2, 3, 4))(
      state, jax.random.PRNGKey(0), spec, num, (1.0, 0.0, 0.0), 0.1)
  counts = np.bincount(np.floor(np.asarray(goals[:, 0])).astype(int),
                       minlength=3)[:3]
  want = np.asarray(jumps) / float(jnp.sum(jumps))
  # Mode 1 only: a leaf with probability interest / sum (binomial std of a
  # fraction near 0.6 over 4000 draws: 0.008).
  np.testing.assert_allclose(counts / num, want, atol=0.03)
