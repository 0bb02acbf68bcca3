"""SAGG-RIAC (Baranes & Oudeyer 2013) as adapted in thesis A.3, Algorithm 9.

The goal space is partitioned into axis-aligned regions. Each region keeps the
(goal, competence) pairs that fell in it; its interest is the absolute
derivative of competence over its last zeta pairs. New goals come from three
modes: p1 = 0.7 a region drawn in proportion to interest, goal uniform in it;
p2 = 0.2 uniform over the whole space; p3 = 0.1 a region drawn as in mode 1,
goal = its lowest-competence goal plus Gaussian noise of variance 0.1. A
region holding more than g_max points is split in two along the cut that
maximises card(R1) card(R2) |interest(R1) - interest(R2)|.

Per Algorithm 9, each rollout updates the regions twice: with its final
achieved goal y_f at the highest competence 0 ("accidental" reach), then with
its goal y_g at competence Gamma(y_g, y_f).

Device layout, all static shapes:
  * Only leaves are stored. SAGG-RIAC never consults internal nodes (points
    go to the leaf containing them, goals are drawn from leaves), so a split
    writes its lower child over the parent's slot and appends the upper one.
  * A leaf's points live in a circular buffer of W = max(zeta, g_max + 1)
    slots, so a leaf that must split still holds all its points when it does;
    once `max_regions` leaves exist, splits stop and the buffers wrap,
    keeping the newest W points (the thesis grows to 15,420 regions, Fig.
    A.15; the cap is the price of fixed shapes).
  * Candidate cuts: `num_split_candidates` random (dimension, value) pairs
    inside the region; ties (e.g. all interests 0) go to the most balanced
    cut.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_scales.curricula import labels as labels_lib
from mjx_scales.curricula.base import Curriculum, Feedback, NO_POLICY, require


@struct.dataclass
class SaggRiacState:
  """The leaves of the region tree and their point buffers.

  Attributes:
    low, high: [R, d] region boxes [low, high) (closed at the space's top).
    depth: [R] int32, splits from the root to the leaf.
    num_regions: [] int32, leaves in use (slots 0 .. num_regions - 1).
    points: [R, W, d] circular buffer of each leaf's points.
    competences: [R, W] their competences (0 best, negative worse).
    num_points: [R] int32, points added to each leaf since it was created;
      the next one goes to slot num_points % W.
  """

  low: jax.Array
  high: jax.Array
  depth: jax.Array
  num_regions: jax.Array
  points: jax.Array
  competences: jax.Array
  num_points: jax.Array

  @property
  def active(self) -> jax.Array:
    """[R] bool, slots holding a leaf."""
    return jnp.arange(self.low.shape[-2]) < self.num_regions[..., None]


@dataclasses.dataclass(frozen=True)
class _Spec:
  """Static settings shared by the pure functions below."""

  goal_low: tuple[float, ...]
  goal_high: tuple[float, ...]
  max_regions: int
  window: int
  max_goals: int
  num_split_candidates: int

  @property
  def buffer_size(self) -> int:
    return max(self.window, self.max_goals + 1)

  @property
  def dim(self) -> int:
    return len(self.goal_low)

  @property
  def lo(self) -> jax.Array:
    return jnp.asarray(self.goal_low, jnp.float32)

  @property
  def hi(self) -> jax.Array:
    return jnp.asarray(self.goal_high, jnp.float32)


def competence(goals: jax.Array, achieved: jax.Array, start: jax.Array, *,
               threshold: float = 0.1, reach_eps: float | None = None,
               floor: float | None = -1.0) -> jax.Array:
  """Gamma of Baranes & Oudeyer Sec. 2.4.1 with C of their Eq. 7.

  C(y_g, y_f, y_start) = -||y_g - y_f|| / ||y_start - y_g||; the competence is
  the highest, 0, when the goal counts as reached (C > -threshold, i.e. within
  `threshold` of the start distance, or within the env's success radius
  `reach_eps` when given: thesis A.3 "use highest competence if reached close
  enough to the goal"), and C otherwise, floored at `floor` so that goals
  next to the start cannot dominate a region's interest (our guard; the
  paper has none).

  Args:
    goals: [B, d] goals y_g.
    achieved: [B, d] final achieved goals y_f.
    start: [d] reset position in goal space.
    threshold: competence threshold eps_C (thesis A.3: 0.1).
    reach_eps: optional success radius.
    floor: lowest competence, or None.

  Returns:
    [B] competences <= 0.
  """
  miss = jnp.linalg.norm(goals - achieved, axis=-1)
  span = jnp.linalg.norm(goals - start, axis=-1)
  c = -miss / jnp.maximum(span, 1e-6)
  reached = c > -threshold
  if reach_eps is not None:
    reached = reached | (miss <= reach_eps)
  c = jnp.where(reached, 0.0, c)
  return c if floor is None else jnp.maximum(c, floor)


def init_regions(spec: _Spec) -> SaggRiacState:
  """One leaf covering the whole goal space (Algorithm 9, R0)."""
  r, w, d = spec.max_regions, spec.buffer_size, spec.dim
  return SaggRiacState(
      low=jnp.zeros((r, d)).at[0].set(spec.lo),
      high=jnp.zeros((r, d)).at[0].set(spec.hi),
      depth=jnp.zeros((r,), jnp.int32),
      num_regions=jnp.ones((), jnp.int32),
      points=jnp.zeros((r, w, d)),
      competences=jnp.zeros((r, w)),
      num_points=jnp.zeros((r,), jnp.int32))


def _chronological(points, comps, n):
  """A leaf's buffer oldest first: ([W, d], [W], valid [W])."""
  w = comps.shape[0]
  m = jnp.minimum(n, w)
  k = jnp.arange(w)
  slot = (n - m + k) % w
  return points[slot], comps[slot], k < m


def interest(comps: jax.Array, selected: jax.Array, window: int) -> jax.Array:
  """|derivative of competence| over the last `window` selected entries.

  Baranes & Oudeyer's interest is |sum(older half) - sum(newer half)| / zeta
  over the last zeta competences. With m < zeta entries we split the m
  newest into equal halves and divide by their total, which equals the
  paper's value when m = zeta and is 0 for m < 2.

  Args:
    comps: [W] competences, oldest first.
    selected: [W] bool, entries that belong to the region.
    window: zeta.

  Returns:
    [] interest >= 0.
  """
  sel = selected.astype(jnp.int32)
  newer = jnp.cumsum(sel[::-1])[::-1] - sel  # selected entries after this one
  m = jnp.minimum(jnp.sum(sel), window)
  half = m // 2
  new = selected & (newer < half)
  old = selected & (newer >= m - half) & (newer < m)
  diff = jnp.sum(jnp.where(old, comps, 0.0)) - jnp.sum(
      jnp.where(new, comps, 0.0))
  return jnp.abs(diff) / jnp.maximum(2 * half, 1)


def region_interests(state: SaggRiacState, window: int) -> jax.Array:
  """[R] interest of every leaf (0 for unused slots)."""
  def one(points, comps, n):
    _, comps, valid = _chronological(points, comps, n)
    return interest(comps, valid, window)

  values = jax.vmap(one)(state.points, state.competences, state.num_points)
  return jnp.where(state.active, values, 0.0)


def leaf_of(state: SaggRiacState, x: jax.Array, top: jax.Array) -> jax.Array:
  """Index of the leaf whose box holds x ([d], inside the goal space)."""
  below_top = (x < state.high) | ((state.high >= top) & (x <= state.high))
  inside = jnp.all((x >= state.low) & below_top, axis=-1) & state.active
  return jnp.argmax(inside)


def _best_cut(key, spec, low, high, points, comps, valid):
  """Random candidate cuts of one region; returns (dim, value, left mask)."""
  k_dim, k_val = jax.random.split(key)
  num = spec.num_split_candidates
  dims = jax.random.randint(k_dim, (num,), 0, spec.dim)
  frac = jax.random.uniform(k_val, (num,), minval=1e-3, maxval=1 - 1e-3)
  values = low[dims] + frac * (high[dims] - low[dims])
  left = (points[:, dims].T < values[:, None]) & valid  # [num, W]
  right = valid & ~left
  interest_of = jax.vmap(interest, in_axes=(None, 0, None))
  gap = jnp.abs(interest_of(comps, left, spec.window) -
                interest_of(comps, right, spec.window))
  balance = jnp.sum(left, -1) * jnp.sum(right, -1)
  best = jnp.argmax(balance * gap + 1e-6 * balance)
  return dims[best], values[best], left[best]


def _compact(points, comps, mask):
  """The masked entries moved to the front, order kept: ([W, d], [W], n)."""
  w = comps.shape[0]
  target = jnp.where(mask, jnp.cumsum(mask) - 1, w)
  new_points = jnp.zeros_like(points).at[target].set(points, mode='drop')
  new_comps = jnp.zeros_like(comps).at[target].set(comps, mode='drop')
  return new_points, new_comps, jnp.sum(mask.astype(jnp.int32))


def _set_row(array, row, value, do):
  return array.at[row].set(jnp.where(do, value, array[row]))


def _split(state, key, spec, p):
  """Splits leaf p if it holds more than g_max points and a slot is free."""
  do = ((state.num_points[p] > spec.max_goals) &
        (state.num_regions < spec.max_regions))
  q = jnp.minimum(state.num_regions, spec.max_regions - 1)
  points, comps, valid = _chronological(state.points[p], state.competences[p],
                                        state.num_points[p])
  dim, value, left = _best_cut(key, spec, state.low[p], state.high[p], points,
                               comps, valid)
  lp, lc, ln = _compact(points, comps, left)
  rp, rc, rn = _compact(points, comps, valid & ~left)
  low, high = state.low[p], state.high[p]
  new = state.replace(
      low=_set_row(state.low, p, low, do),
      high=_set_row(state.high, p, high.at[dim].set(value), do),
      depth=_set_row(state.depth, p, state.depth[p] + 1, do),
      points=_set_row(state.points, p, lp, do),
      competences=_set_row(state.competences, p, lc, do),
      num_points=_set_row(state.num_points, p, ln, do))
  return new.replace(
      low=_set_row(new.low, q, low.at[dim].set(value), do),
      high=_set_row(new.high, q, high, do),
      depth=_set_row(new.depth, q, state.depth[p] + 1, do),
      points=_set_row(new.points, q, rp, do),
      competences=_set_row(new.competences, q, rc, do),
      num_points=_set_row(new.num_points, q, rn, do),
      num_regions=state.num_regions + do.astype(jnp.int32))


def add_point(state: SaggRiacState, key: jax.Array, spec: _Spec,
              x: jax.Array, comp: jax.Array) -> SaggRiacState:
  """UpdateRegions for one (point, competence): store it, split if too full."""
  x = jnp.clip(x, spec.lo, spec.hi)
  p = leaf_of(state, x, spec.hi)
  slot = state.num_points[p] % spec.buffer_size
  state = state.replace(
      points=state.points.at[p, slot].set(x),
      competences=state.competences.at[p, slot].set(comp),
      num_points=state.num_points.at[p].add(1))
  return _split(state, key, spec, p)


def add_points(state: SaggRiacState, key: jax.Array, spec: _Spec,
               points: jax.Array, comps: jax.Array) -> SaggRiacState:
  """add_point over [N, d] points and [N] competences, in order."""
  def body(s, args):
    return add_point(s, args[0], spec, args[1], args[2]), None

  keys = jax.random.split(key, points.shape[0])
  return jax.lax.scan(body, state, (keys, points, comps))[0]


def self_generate(state: SaggRiacState, key: jax.Array, spec: _Spec,
                  num: int, mode_probs: tuple[float, float, float],
                  mode3_std: float) -> jax.Array:
  """Active goal self-generation (Baranes & Oudeyer Alg. 1), `num` times.

  Each goal picks its mode independently with `mode_probs`. While every
  interest is 0 (e.g. at the start), modes 1 and 3 fall back to uniform over
  the whole space.

  Returns:
    [num, d] goals inside the goal bounds.
  """
  k_mode, k_region, k_u1, k_u2, k_noise = jax.random.split(key, 5)
  lo, hi = spec.lo, spec.hi
  interests = region_interests(state, spec.window)
  has_interest = jnp.sum(interests) > 0
  logits = jnp.where(interests > 0, jnp.log(jnp.maximum(interests, 1e-30)),
                     -jnp.inf)
  region = jax.random.categorical(k_region, logits, shape=(num,))
  whole = lo + jax.random.uniform(k_u1, (num, spec.dim)) * (hi - lo)
  u = jax.random.uniform(k_u2, (num, spec.dim))
  in_region = state.low[region] + u * (state.high[region] - state.low[region])

  # Mode 3: the region's worst goal so far, jittered.
  w = spec.buffer_size
  stored = jnp.arange(w) < jnp.minimum(state.num_points, w)[:, None]
  worst = jnp.argmin(jnp.where(stored, state.competences, jnp.inf), axis=-1)
  near_worst = state.points[region, worst[region]] + mode3_std * (
      jax.random.normal(k_noise, (num, spec.dim)))
  near_worst = jnp.where((state.num_points[region] > 0)[:, None], near_worst,
                         in_region)

  mode = jax.random.categorical(k_mode, jnp.log(jnp.asarray(mode_probs)),
                                shape=(num,))[:, None]
  goals = jnp.where(mode == 0, in_region, jnp.where(mode == 1, whole,
                                                    near_worst))
  goals = jnp.where(has_interest, goals, whole)
  return jnp.clip(goals, lo, hi)


def make_sagg_riac(goal_low, goal_high, *, num_goals: int = 300,
                   start=None, max_regions: int = 512, window: int = 100,
                   max_goals: int = 100,
                   mode_probs: tuple[float, float, float] = (0.7, 0.2, 0.1),
                   mode3_variance: float = 0.1,
                   competence_threshold: float = 0.1,
                   reach_eps: float | None = None,
                   competence_floor: float | None = -1.0,
                   num_split_candidates: int = 50,
                   r_min: float = labels_lib.R_MIN,
                   r_max: float = labels_lib.R_MAX) -> Curriculum:
  """Builds the SAGG-RIAC curriculum.

  Args:
    goal_low, goal_high: [d] goal bounds B_Y (static).
    num_goals: N_new, goals per iteration.
    start: [d] reset position in goal space, for the competence's
      normalisation (default: the centre of the bounds).
    max_regions: static leaf capacity.
    window: zeta (thesis A.3: 100).
    max_goals: g_max (thesis A.3: 100).
    mode_probs: (p1, p2, p3) (thesis A.3: 0.7, 0.2, 0.1).
    mode3_variance: variance of mode-3 noise (thesis A.3: 0.1).
    competence_threshold: eps_C (thesis A.3: 0.1).
    reach_eps: the env's success radius; a goal reached within it gets the
      highest competence.
    competence_floor: lowest competence (our guard, see `competence`).
    num_split_candidates: random cuts tried per split.
    r_min, r_max: only for the logged difficulty fractions.

  Returns:
    A Curriculum whose update requires `achieved=` [B, d], the final achieved
    goal y_f of the rollout of each goal (e.g. of its last episode).
  """
  low = np.asarray(goal_low, np.float64).reshape(-1)
  high = np.asarray(goal_high, np.float64).reshape(-1)
  spec = _Spec(tuple(low), tuple(high), max_regions, window, max_goals,
               num_split_candidates)
  start = jnp.asarray((low + high) / 2 if start is None else start,
                      jnp.float32)
  mode3_std = float(np.sqrt(mode3_variance))

  def init(key, bootstrap):
    # Algorithm 9 starts from the single region R0 with no points.
    del key, bootstrap
    return init_regions(spec)

  def propose(state, key, policy=NO_POLICY):
    del policy
    return self_generate(state, key, spec, num_goals, mode_probs,
                         mode3_std), state

  def update(state, key, goals, feedback: Feedback):
    returns = feedback.returns
    achieved = require(feedback.achieved, 'achieved', 'SAGG-RIAC')
    comp = competence(goals, achieved, start, threshold=competence_threshold,
                      reach_eps=reach_eps, floor=competence_floor)
    # Per rollout: UpdateRegions(y_f, 0) then UpdateRegions(y_g, Gamma).
    points = jnp.stack([achieved, goals], axis=1).reshape(-1, spec.dim)
    comps = jnp.stack([jnp.zeros_like(comp), comp], axis=1).reshape(-1)
    state = add_points(state, key, spec, points, comps)
    interests = region_interests(state, window)
    metrics = labels_lib.difficulty_metrics(returns, r_min, r_max)
    metrics.update({
        'num_regions': state.num_regions,
        'mean_interest': jnp.sum(interests) / state.num_regions,
        'max_interest': jnp.max(interests),
        'mean_competence': jnp.mean(comp),
        'frac_reached': jnp.mean(comp == 0.0),
    })
    return state, metrics

  return Curriculum(init=init, propose=propose, update=update)
