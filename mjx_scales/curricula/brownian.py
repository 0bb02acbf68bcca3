"""Reverse curriculum (thesis 3.6, Algorithm 5, Procedure 6, A.4).

Start states grow outwards from the goal state s_g. Each outer iteration:

  starts <- SampleNearby(good starts, N_new) + sample(replay, N_old)
  train the policy on episodes from those starts (the trainer's job)
  good   <- starts with R_min < R(pi, s0) < R_max   (select; identity for the
            "Brownian from all starts" ablation)
  replay <- replay + good

SampleNearby (Procedure 6) resets vmapped envs to seeds drawn uniformly from
a growing pool, applies Brownian actions eps_t ~ N(0, Sigma) for T_B steps,
adds every visited state to the pool until it holds M states, then subsamples
N_new of them. Everything lives in fixed-capacity arrays with masks; the
pool grows in `rounds` parallel waves, so later rollouts may start from
states earlier waves visited, as in the sequential procedure.

Starts are joint positions with zero velocity (A.4: quasi-static tasks).

Algorithm 5 leaves open what to expand when no start is good. Ours: if most
starts are mastered, the policy has outgrown the Brownian step, so the
mastered starts are expanded with the next, longer expansion of
`escape_nearby` (e.g. 10 T_B, then 100 T_B while it stays so), back to
T_B once a good start turns up; if most are out of reach, old good starts
from the replay seed the next expansion.
"""

from __future__ import annotations

from typing import Callable, Sequence

import jax
import jax.numpy as jnp
from flax import struct

from envs import base as env_base
from mjx_scales import sweep
from mjx_scales.curricula import goal_replay
from mjx_scales.curricula import labels as labels_lib
from mjx_scales.curricula.base import Curriculum, Feedback, NO_POLICY

# sample_nearby(key, seeds [S, nq], seed_valid [S], num_out)
#   -> (starts [num_out, nq], valid [num_out])
SampleNearby = Callable[..., tuple[jax.Array, jax.Array]]


def _brownian_ok(env, data) -> jax.Array:
  """Whether a visited state may become a start: inside rho_0's region."""
  if hasattr(env, 'brownian_ok'):
    return env.brownian_ok(data)
  return ~env._failure(data)  # pylint: disable=protected-access


def _uniform_pick(key, valid: jax.Array, num: int) -> jax.Array:
  """[num] indices of valid rows, drawn uniformly with replacement."""
  logits = jnp.where(valid, 0.0, -jnp.inf)
  return jax.random.categorical(key, logits, shape=(num,))


def _subsample(key, valid: jax.Array, num: int) -> jax.Array:
  """[num] distinct valid rows, uniformly; cycled if fewer than `num`."""
  priority = valid + jax.random.uniform(key, valid.shape)
  order = jnp.argsort(-priority)
  count = jnp.maximum(jnp.sum(valid.astype(jnp.int32)), 1)
  return order[jnp.arange(num) % count]


def make_brownian_rollout(env, horizon: int, action_std: float = 1.0):
  """(key, qpos [nq]) -> (visited qpos [horizon, nq], ok [horizon]).

  One Brownian motion rollout of Procedure 6 from a zero-velocity start. A
  rollout is cut (every later state masked) once it leaves the start region
  or fails (e.g. the Ant flips), so only feasible states are kept.
  """
  goal = jnp.asarray(env.default_goal())
  nv = env.mj_model.nv

  def run(key, qpos):
    reset_key, act_key = jax.random.split(key)
    task = env_base.Task(goal=goal, qpos=qpos, qvel=jnp.zeros(nv, qpos.dtype))
    state = env.reset(reset_key, task)

    def body(carry, k):
      state, alive = carry
      noise = action_std * jax.random.normal(k, (env.action_size,))
      state = env.step(state, jnp.clip(noise, -1.0, 1.0))
      alive = alive & _brownian_ok(env, state.data)
      return (state, alive), (state.data.qpos, alive)

    _, (visited, ok) = jax.lax.scan(body, (state, jnp.ones((), bool)),
                                    jax.random.split(act_key, horizon))
    return visited, ok

  return run


def make_sample_nearby(env, *, horizon: int = 50, num_rollouts: int = 200,
                       rounds: int = 4, action_std: float = 1.0,
                       record_every: int = 1) -> SampleNearby:
  """Procedure 6 as one jittable function.

  Args:
    env: an `envs.base.MjxTaskEnv` that resets to any qpos.
    horizon: T_B, steps per Brownian rollout (A.4: 50).
    num_rollouts: rollouts per call; the pool then holds about
      num_rollouts * horizon / record_every new states (A.4's M = 10000 is
      200 rollouts of 50 steps).
    rounds: parallel waves; each wave seeds from the pool grown so far.
    action_std: Sigma = action_std^2 I (A.4: I); actions are clipped to the
      env's action box.
    record_every: keep every k-th visited state (thins long rollouts).

  Returns:
    sample_nearby(key, seeds [S, nq], seed_valid [S], num_out) ->
      (starts [num_out, nq], valid [num_out] bool). `valid` is False only if
      no seed was valid.
  """
  if num_rollouts % rounds:
    raise ValueError(f'num_rollouts ({num_rollouts}) must be a multiple of '
                     f'rounds ({rounds})')
  if horizon % record_every:
    raise ValueError(f'horizon ({horizon}) must be a multiple of '
                     f'record_every ({record_every})')
  per_round = num_rollouts // rounds
  kept = horizon // record_every
  brownian = jax.vmap(make_brownian_rollout(env, horizon, action_std))

  def sample_nearby(key, seeds, seed_valid, num_out: int):
    num_seeds, nq = seeds.shape
    capacity = num_seeds + num_rollouts * kept
    pool = jnp.zeros((capacity, nq), seeds.dtype).at[:num_seeds].set(seeds)
    valid = jnp.zeros((capacity,), bool).at[:num_seeds].set(seed_valid)

    def wave(carry, inputs):
      pool, valid = carry
      index, wave_key = inputs
      pick_key, run_key = jax.random.split(wave_key)
      starts = pool[_uniform_pick(pick_key, valid, per_round)]
      visited, ok = brownian(jax.random.split(run_key, per_round), starts)
      visited = visited[:, record_every - 1::record_every].reshape(-1, nq)
      ok = ok[:, record_every - 1::record_every].reshape(-1)
      # A wave with no valid seed records nothing.
      ok = ok & jnp.any(valid)
      offset = num_seeds + index * per_round * kept
      pool = jax.lax.dynamic_update_slice(pool, visited, (offset, 0))
      valid = jax.lax.dynamic_update_slice(valid, ok, (offset,))
      return (pool, valid), None

    wave_key, out_key = jax.random.split(key)
    (pool, valid), _ = jax.lax.scan(
        wave, (pool, valid),
        (jnp.arange(rounds), jax.random.split(wave_key, rounds)))
    rows = _subsample(out_key, valid, num_out)
    return pool[rows], valid[rows]

  return sample_nearby


@struct.dataclass
class BrownianState:
  """Algorithm 5's lists, in fixed-capacity arrays.

  Attributes:
    seeds: [S, nq] the starts SampleNearby expands next (last good starts).
    seed_valid: [S] bool.
    replay: the buffer starts_old of past good starts.
    escape_level: [] int32, which expansion runs next: 0 SampleNearby,
      k > 0 escape_nearby[k - 1] (k iterations in a row all mastered).
  """

  seeds: jax.Array
  seed_valid: jax.Array
  replay: goal_replay.GoalReplayState
  escape_level: jax.Array


def make_brownian(sample_nearby: SampleNearby, *,
                  escape_nearby: Sequence[SampleNearby] = (),
                  num_new: int = 200,
                  num_old: int = 100, replay_capacity: int = 10000,
                  replay_eps: float = 0.0, select: str = 'good',
                  r_min: float = labels_lib.R_MIN,
                  r_max: float = labels_lib.R_MAX) -> Curriculum:
  """Algorithm 5 as a Curriculum over start states.

  Args:
    sample_nearby: from `make_sample_nearby`.
    escape_nearby: ever longer expansions for iterations after which most
      starts were mastered and none was good (empty: always sample_nearby).
    num_new: N_new starts from SampleNearby per iteration (A.4: 200).
    num_old: N_old starts replayed from past good starts (A.4: 100).
    replay_capacity: rows of the replay buffer (FIFO once full).
    replay_eps: a good start closer than this to a stored one is not stored
      again (0 drops only exact duplicates).
    select: 'good' (R_min < R < R_max) or 'all' (the "Brownian from all
      starts" ablation of Sec. 3.7: select is the identity).
    r_min, r_max: the good-start bounds (A.4: 0.1, 0.9).

  Returns:
    A Curriculum; `init`'s bootstrap rows are copies of s_g.
  """
  if select not in ('good', 'all'):
    raise ValueError(f"select must be 'good' or 'all', got {select!r}")
  batch = num_new + num_old

  def init(key, bootstrap):
    del key
    goal_state = bootstrap[0]
    nq = goal_state.shape[0]
    seeds = jnp.zeros((batch, nq), jnp.float32).at[0].set(goal_state)
    seed_valid = jnp.zeros((batch,), bool).at[0].set(True)
    replay, _ = goal_replay.insert(goal_replay.init(replay_capacity, nq),
                                   goal_state[None], jnp.ones((1,), bool), 0.0)
    return BrownianState(seeds, seed_valid, replay,
                         jnp.zeros((), jnp.int32))

  expansions = (sample_nearby, *escape_nearby)

  def propose(state, key, policy=NO_POLICY):
    del policy
    new_key, old_key = jax.random.split(key)
    # sweep.switch: in a seed sweep, an escape expansion runs only when a
    # seed needs it (lax.switch would run them all for every seed).
    new, _ = sweep.switch(
        state.escape_level,
        [lambda f=f: f(new_key, state.seeds, state.seed_valid, num_new)
         for f in expansions],
        like=(state.seeds[:num_new], state.seed_valid[:num_new]))
    old, _ = goal_replay.sample(state.replay, old_key, num_old)
    return jnp.concatenate([new, old]), state

  def update(state, key, starts, feedback: Feedback):
    returns = feedback.returns
    is_good = (returns > r_min) & (returns < r_max)
    keep = is_good if select == 'good' else jnp.ones(returns.shape, bool)
    mastered = returns >= r_max
    any_kept = jnp.any(keep)
    escape = ~any_kept & (jnp.sum(mastered) >= jnp.sum(returns <= r_min))
    # Algorithm 5: starts_old.append(select(starts)).
    replay, accepted = goal_replay.insert(state.replay, starts, keep,
                                          replay_eps)
    old, old_valid = goal_replay.sample(replay, key, starts.shape[0])
    seeds = jnp.where(any_kept | escape, starts, old)
    seed_valid = jnp.where(any_kept, keep,
                           jnp.where(escape, mastered, old_valid))
    metrics = labels_lib.difficulty_metrics(returns, r_min, r_max)
    metrics.update(
        # Fig. 3.10: how many of SampleNearby's starts were good.
        frac_good_new=jnp.mean(is_good[:num_new]),
        frac_good_old=jnp.mean(is_good[num_new:]),
        replay_size=replay.size.astype(jnp.float32),
        replay_inserted=jnp.sum(accepted).astype(jnp.float32),
        escape=escape.astype(jnp.float32))
    level = jnp.where(escape, jnp.minimum(state.escape_level + 1,
                                          len(expansions) - 1), 0)
    metrics['escape_level'] = level.astype(jnp.float32)
    return BrownianState(seeds, seed_valid, replay, level), metrics

  return Curriculum(init=init, propose=propose, update=update)
