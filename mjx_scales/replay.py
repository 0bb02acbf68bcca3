"""A fixed-capacity episode replay on the device, sampled with hindsight relabelling.

Episodes are stored whole ([C, T, ...] with a length per slot) so that a
sampled transition can be relabelled with a goal its own episode achieved
later: HER's 'future' strategy (Andrychowicz et al. 2017), which goalGAIL
(thesis Algorithm 7) also applies to the expert's demonstrations. Slots are
overwritten oldest first; nothing grows. Learners with nothing to relabel
(GUAPO's SAC) use `TransitionReplay`, a ring of single transitions written
through a validity mask.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jp
from flax import struct

from mjx_scales import rollout


@struct.dataclass
class EpisodeReplay:
  """C episode slots of up to T steps.

  Attributes:
    obs: [C, T, O] observation each action was taken from.
    action: [C, T, A].
    next_obs: [C, T, O] the observation after it.
    achieved: [C, T, G] f(s_{t+1}), the goal the step achieved.
    goal: [C, G] the goal the episode was played for.
    length: [C] int32 valid steps of each slot (0: empty).
    cursor: () int32 the next slot to write.
  """

  obs: jax.Array
  action: jax.Array
  next_obs: jax.Array
  achieved: jax.Array
  goal: jax.Array
  length: jax.Array
  cursor: jax.Array

  @property
  def capacity(self) -> int:
    return self.length.shape[0]

  @property
  def num_episodes(self) -> jax.Array:
    return jp.sum(self.length > 0, axis=-1)  # per seed under a sweep


@struct.dataclass
class Transitions:
  """A batch of N one-step transitions, with the reward for their goal.

  Attributes:
    obs: [N, O] (with the, maybe relabelled, goal in it).
    action: [N, A].
    reward: [N] Eq. 3.1's indicator of the goal.
    next_obs: [N, O].
    terminal: [N] 1 where the step reached the goal: episodes end there, so
      the target does not bootstrap.
  """

  obs: jax.Array
  action: jax.Array
  reward: jax.Array
  next_obs: jax.Array
  terminal: jax.Array


def init(capacity: int, horizon: int, obs_size: int, action_size: int,
         goal_size: int) -> EpisodeReplay:
  if capacity <= 0 or horizon <= 0:
    raise ValueError(f'capacity and horizon must be positive, got '
                     f'{capacity}, {horizon}')
  zeros = lambda *shape: jp.zeros((capacity,) + shape)
  return EpisodeReplay(
      obs=zeros(horizon, obs_size), action=zeros(horizon, action_size),
      next_obs=zeros(horizon, obs_size), achieved=zeros(horizon, goal_size),
      goal=zeros(goal_size), length=jp.zeros((capacity,), jp.int32),
      cursor=jp.zeros((), jp.int32))


def add(buffer: EpisodeReplay, obs, action, next_obs, achieved, goal,
        length) -> EpisodeReplay:
  """Writes B episodes (arrays [B, T, ...], goal [B, G], length [B]) over the
  oldest slots. B must not exceed the capacity (static check)."""
  batch = length.shape[0]
  if batch > buffer.capacity:
    raise ValueError(f'adding {batch} episodes to a replay of '
                     f'{buffer.capacity}')
  slots = (buffer.cursor + jp.arange(batch)) % buffer.capacity
  put = lambda dst, src: dst.at[slots].set(src.astype(dst.dtype))
  return EpisodeReplay(
      obs=put(buffer.obs, obs), action=put(buffer.action, action),
      next_obs=put(buffer.next_obs, next_obs),
      achieved=put(buffer.achieved, achieved), goal=put(buffer.goal, goal),
      length=put(buffer.length, length),
      cursor=(buffer.cursor + batch) % buffer.capacity)


def _next_obs(traj: rollout.Trajectory, final_obs: jax.Array) -> jax.Array:
  """[T, B, O] the observation after each step of `traj`."""
  return jp.concatenate([traj.obs[1:], final_obs[None]], 0)


def add_trajectory(buffer: EpisodeReplay, traj: rollout.Trajectory,
                   final_obs: jax.Array, goal: jax.Array) -> EpisodeReplay:
  """Stores the B episodes of a `rollout.run_episodes` trajectory [T, B].

  final_obs [B, O] is the observation after the last step (the rollout's
  final state); goal [B, G] the goals the episodes were played for.
  """
  next_obs = _next_obs(traj, final_obs)
  batch_major = lambda x: jp.swapaxes(x, 0, 1)
  length = jp.sum(traj.valid, 0).astype(jp.int32)
  return add(buffer, batch_major(traj.obs), batch_major(traj.action),
             batch_major(next_obs),
             batch_major(traj.metrics['achieved_goal']), goal, length)


def sample(buffer: EpisodeReplay, key: jax.Array, batch_size: int,
           future_p: float, reward_fn: Callable, obs_with_goal: Callable,
           ) -> Transitions:
  """Draws transitions, each from a uniform stored episode and step.

  With probability `future_p` a transition's goal is replaced by f(s_{t'}),
  t' uniform over the steps from t + 1 to the episode's end ('future').

  Args:
    reward_fn: (achieved [N, G], goal [N, G]) -> [N] reward, which is also
      the terminal flag (a reached goal ends the episode).
    obs_with_goal: (obs [N, O], goal [N, G]) -> obs under that goal.
  """
  ep_key, step_key, future_key, coin_key = jax.random.split(key, 4)
  filled = buffer.length > 0
  episode = jax.random.choice(ep_key, buffer.capacity, (batch_size,),
                              p=filled / jp.maximum(jp.sum(filled), 1))
  length = jp.maximum(buffer.length[episode], 1)
  step = jp.floor(jax.random.uniform(step_key, (batch_size,))
                  * length).astype(jp.int32)
  # achieved[t] is f(s_{t+1}): steps t..L-1 cover s_{t+1}..s_L.
  future = step + jp.floor(jax.random.uniform(future_key, (batch_size,))
                           * (length - step)).astype(jp.int32)
  relabel = jax.random.uniform(coin_key, (batch_size,)) < future_p
  goal = jp.where(relabel[:, None], buffer.achieved[episode, future],
                  buffer.goal[episode])
  achieved = buffer.achieved[episode, step]
  reward = reward_fn(achieved, goal)
  return Transitions(
      obs=obs_with_goal(buffer.obs[episode, step], goal),
      action=buffer.action[episode, step], reward=reward,
      next_obs=obs_with_goal(buffer.next_obs[episode, step], goal),
      terminal=reward)


@struct.dataclass
class TransitionReplay:
  """A ring of C single transitions, for learners that need no relabelling.

  Attributes:
    data: `Transitions` with leading axis C.
    size: () int32 transitions stored (at most C).
    cursor: () int32 the next row to write.
  """

  data: Transitions
  size: jax.Array
  cursor: jax.Array

  @property
  def capacity(self) -> int:
    return self.data.reward.shape[-1]


def init_transitions(capacity: int, obs_size: int,
                     action_size: int) -> TransitionReplay:
  if capacity <= 0:
    raise ValueError(f'capacity must be positive, got {capacity}')
  zeros = lambda *shape: jp.zeros((capacity,) + shape)
  data = Transitions(obs=zeros(obs_size), action=zeros(action_size),
                     reward=zeros(), next_obs=zeros(obs_size),
                     terminal=zeros())
  return TransitionReplay(data, jp.zeros((), jp.int32),
                          jp.zeros((), jp.int32))


def add_transitions(buffer: TransitionReplay, batch: Transitions,
                    mask: jax.Array) -> TransitionReplay:
  """Writes the rows of `batch` [N] where mask [N] is set, in order, over
  the oldest ones; the rest are dropped. N must not exceed the capacity."""
  num = mask.shape[0]
  if num > buffer.capacity:
    raise ValueError(f'adding {num} transitions to a replay of '
                     f'{buffer.capacity}')
  keep = mask > 0
  offset = jp.cumsum(keep) - 1
  rows = jp.where(keep, (buffer.cursor + offset) % buffer.capacity,
                  buffer.capacity)  # out of range: dropped
  data = jax.tree.map(
      lambda dst, src: dst.at[rows].set(src.astype(dst.dtype), mode='drop'),
      buffer.data, batch)
  added = jp.sum(keep).astype(jp.int32)
  return TransitionReplay(data, jp.minimum(buffer.size + added,
                                           buffer.capacity),
                          (buffer.cursor + added) % buffer.capacity)


def sample_transitions(buffer: TransitionReplay, key: jax.Array,
                       batch_size: int) -> Transitions:
  """Draws rows uniformly from the stored ones (row 0 while empty)."""
  rows = jp.floor(jax.random.uniform(key, (batch_size,))
                  * jp.maximum(buffer.size, 1)).astype(jp.int32)
  return jax.tree.map(lambda x: x[rows], buffer.data)


def trajectory_transitions(traj: rollout.Trajectory, final_obs: jax.Array,
                           obs_fn: Callable = lambda obs: obs,
                           action: jax.Array | None = None,
                           ) -> tuple[Transitions, jax.Array]:
  """A `rollout.run_episodes` trajectory [T, B] as flat transitions [T * B]
  and their valid mask: the reward is the env's, a step that ended its
  episode (success or failure) is terminal, and obs_fn maps observations to
  what the learner sees. `action` [T, B, A] replaces the executed one (e.g.
  a residual policy's own part)."""
  next_obs = _next_obs(traj, final_obs)
  action = traj.action if action is None else action
  flat = lambda x: x.reshape((-1,) + x.shape[2:])
  batch = Transitions(obs=flat(obs_fn(traj.obs)), action=flat(action),
                      reward=flat(traj.reward),
                      next_obs=flat(obs_fn(next_obs)),
                      terminal=flat(traj.done))
  return batch, flat(traj.valid)
