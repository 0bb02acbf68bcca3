"""Gather, SNN4HRL's and HiPPO's downstream task (thesis ch. 2.5, A.1, A.2).

A Swimmer or Snake (envs/swimmer.py), or HiPPO's low-gear Ant
(envs/ego_ant.py), in a square arena collects apples and avoids bombs,
after rllab's `GatherEnv` as SNN4HRL and HiPPO ran it. `GatherTask` holds
the task for any robot of envs/locomotion.py; `Gather` and `AntGather` put
it on the two robots.

Objects. 8 apples and 8 bombs (the first 8 of the 16 objects are apples),
drawn at reset without replacement from the even-integer points of
[-R, R)^2, R = `activity_range` (6: x, y in -6, -4, ..., 4), leaving out the
points closer than `robot_object_spacing` (2) to the robot's start, the
origin (the original's strict `x^2 + y^2 < 2^2`, so (+-2, 0) and (0, +-2)
stay in). The robot's centre of mass (CoM, the robot's `com`; rllab's torso
`get_body_com`) collects an object when it comes strictly closer than
`catch_radius` (1): +1 for an apple, -1 for a bomb, summed over the step's
catches; the object then vanishes. The reward has no other term unless
`com_reward` adds the pretraining task's (SNN4HRL's flat baseline), or
`com_penalty` charges the CoM's speed (HiPPO's adaptation task). The
episode ends when no object is left, or at `episode_length` (5000 low-level
steps, A.1's maximum path length; the rollout engine applies it). A robot
that fails (the Ant's torso leaving its height range) ends the episode with
`death_reward` (-10, rllab's) in place of the step's reward.

Sensors. For apples and bombs alike, `n_bins` (10) bins split a span of
`sensor_span` (2 pi) around the robot's heading (the Swimmer's root hinge,
the Ant torso's yaw). Each object left within `sensor_range` (6) of the CoM
falls in the bin of its bearing relative to the heading, wrapped into [-pi,
pi); a bin reads the largest 1 - distance / range over its objects (the
original sorts the objects so that the closest one is written last), 0 if
none. The observation is the robot's egocentric one (qpos[2:] + qvel, the
first `agent_obs_size` entries, what a pretrained skill reads), then the 10
apple readings, then the 10 bomb readings.

Walls. Four planes at x, y = +-(R + 1) bound the arena; the Swimmer's links
collide with them (and with nothing else), as do the Ant's torso, knee and
foot spheres (its maze walls' contacts, envs/ant.py). The walls are
frictionless (condim 1, priority 1 so that it overrides the links' condim
3): MuJoCo C and MJX orient a capsule-on-plane contact's friction pyramid
differently when the capsule points into the plane (envs/ant.py), which a
swimmer hitting a wall head-on does; the contact normal, all that condim 1
uses, agrees. rllab's walls were condim-3 boxes; in the viscous fluid the
wall friction matters little. Cost: every step runs the 8 contacts per link
(2 per link and wall) through the constraint solver, about 2-3x the
wall-less robot's step time on CPU; the tuned model (`Gather.mjx_tuning`)
keeps the contact rows of the 2 walls the robot can reach at once.

Objects are not part of the `Task` (the task carries only the start qpos
and qvel, and the goal space is empty): `reset` draws them from its key and
keeps them in `info['objects']` [16, 2] and `info['object_alive']` [16].
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jp
import numpy as np
from mujoco import mjx

from envs import base, ego_ant, locomotion, swimmer, tuning


@dataclasses.dataclass(frozen=True)
class GatherFields:
  """The task's settings, added to a robot's config.

  Attributes:
    activity_range: R; objects lie on the even integers of [-R, R)^2 and the
      walls stand at +-(R + 1).
    n_apples, n_bombs: objects of each kind (apples first in `info`).
    robot_object_spacing: no object closer than this to the origin.
    catch_radius: an object closer than this to the CoM is collected.
    n_bins: bins per sensor (one sensor for apples, one for bombs).
    sensor_range: objects farther than this from the CoM are not sensed.
    sensor_span: angle the bins cover, centred on the heading.
    death_reward: the reward of a step on which the robot fails.
  """

  episode_length: int = 5000
  reward: str = 'gather'  # +1 per apple, -1 per bomb collected.
  activity_range: float = 6.0
  n_apples: int = 8
  n_bombs: int = 8
  robot_object_spacing: float = 2.0
  catch_radius: float = 1.0
  n_bins: int = 10
  sensor_range: float = 6.0
  sensor_span: float = 2 * math.pi
  death_reward: float = -10.0
  # Weight of the pretraining task's CoM-speed reward added to the sparse
  # one: SNN4HRL's flat baseline (ch. 2.5, Fig. 2.7). 0: sparse only.
  com_reward: float = 0.0
  # Weight of a penalty on the CoM's speed, charged per metre the CoM moves
  # (|v| times the control step): Fig. 2.12's "extra penalty on the
  # velocity of the Center of Mass", a preference for cautious skills. 0:
  # none.
  com_penalty: float = 0.0


@dataclasses.dataclass(frozen=True)
class GatherConfig(GatherFields, swimmer.SwimmerConfig):
  """The Swimmer's (or Snake's) Gather."""


@dataclasses.dataclass(frozen=True)
class AntGatherConfig(GatherFields, ego_ant.EgoAntConfig):
  """The low-gear Ant's Gather."""


class GatherTask(locomotion.CoMSpeedTask):
  """Apples and bombs around a pretraining robot (a mixin: list it before
  the robot's class)."""

  def _check_reward(self) -> None:
    if self.config.reward != 'gather':
      raise ValueError(f"Gather's reward is 'gather', got "
                       f'{self.config.reward!r}')

  def mjcf(self) -> str:
    d = self.config.activity_range + 1
    # (name, a point on the plane, its normal, which points into the arena).
    planes = (('wall_px', (d, 0), (-1, 0)), ('wall_nx', (-d, 0), (1, 0)),
              ('wall_py', (0, d), (0, -1)), ('wall_ny', (0, -d), (0, 1)))
    arena = ''.join(
        f'\n    <geom name="{name}" type="plane" pos="{x:g} {y:g} 0" '
        f'zaxis="{nx} {ny} 0" size="{d:g} {d:g} 0.1" contype="0" '
        f'conaffinity="{self.wall_affinity}" condim="1" priority="1" '
        f'rgba=".8 .9 .8 1"/>' for name, (x, y), (nx, ny) in planes)
    return self._arena_mjcf(arena)

  def _post_init(self) -> None:
    super()._post_init()
    cfg = self.config
    if min(cfg.n_apples, cfg.n_bombs) < 0 or cfg.n_bins < 1:
      raise ValueError('n_apples and n_bombs must be >= 0, n_bins >= 1')
    grid = np.arange(2 * math.ceil(-cfg.activity_range / 2),
                     cfg.activity_range, 2.0)
    points = np.stack(np.meshgrid(grid, grid, indexing='ij'), -1).reshape(-1, 2)
    keep = np.sum(points ** 2, -1) >= cfg.robot_object_spacing ** 2
    self._candidates = points[keep].astype(np.float32)
    if len(self._candidates) < self.num_objects:
      raise ValueError(f'{len(self._candidates)} free points cannot hold '
                       f'{self.num_objects} objects')
    self._is_apple = np.arange(self.num_objects) < cfg.n_apples

  @property
  def num_objects(self) -> int:
    return self.config.n_apples + self.config.n_bombs

  @property
  def candidate_points(self) -> np.ndarray:
    """[C, 2] the points objects are drawn from."""
    return self._candidates

  # -- objects and sensors --------------------------------------------------

  def sample_objects(self, key: jax.Array) -> jax.Array:
    """[num_objects, 2] distinct candidate points, uniformly at random."""
    # A permutation's prefix: sampling without replacement, static shapes.
    order = jax.random.permutation(key, len(self._candidates))
    return jp.asarray(self._candidates)[order[:self.num_objects]]

  def sensor_readings(self, com: jax.Array, heading: jax.Array,
                      objects: jax.Array, alive: jax.Array) -> jax.Array:
    """[2 * n_bins] apple readings, then bomb readings.

    Args:
      com: [2] the robot's CoM.
      heading: [] its heading angle (rad).
      objects: [num_objects, 2] positions.
      alive: [num_objects] bool, objects not yet collected.
    """
    cfg = self.config
    # [objects, bins]: each object's intensity in its own bin; the max over
    # objects is the closest one's, as the original's occlusion order gives.
    hits = swimmer.bearing_readings(com, heading, objects, cfg.n_bins,
                                    cfg.sensor_span, cfg.sensor_range)
    hits = jp.where(alive[:, None], hits, 0.0)
    is_apple = jp.asarray(self._is_apple)[:, None]
    apples = jp.max(jp.where(is_apple, hits, 0.0), axis=0)
    bombs = jp.max(jp.where(is_apple, 0.0, hits), axis=0)
    return jp.concatenate([apples, bombs])

  # -- the env contract -------------------------------------------------------

  def _reset(self, rng: jax.Array, task: base.Task | None) -> base.State:
    rng, objects_key = jax.random.split(rng)
    state = super()._reset(rng, task)
    info = dict(state.info, objects=self.sample_objects(objects_key),
                object_alive=jp.ones((self.num_objects,), bool))
    zero = jp.zeros((), jp.float32)
    metrics = dict(state.metrics, apples=zero, bombs=zero)
    return state.replace(obs=self._get_obs(state.data, info), info=info,
                         metrics=metrics)

  def with_objects(self, state: base.State, objects: jax.Array,
                   alive: jax.Array) -> base.State:
    """`state` with the given objects [num_objects, 2] and alive mask (e.g. a
    fixed layout for evaluation), its observation rebuilt."""
    info = dict(state.info, objects=jp.asarray(objects, jp.float32),
                object_alive=jp.asarray(alive, bool))
    return state.replace(obs=self._get_obs(state.data, info), info=info)

  def _step(self, state: base.State, action: jax.Array) -> base.State:
    # Physics, the CoM metrics and the proxy reward (CoM speed - control).
    state = super()._step(state, action)
    proxy = state.reward
    com = self.com(state.data)
    objects, alive = state.info['objects'], state.info['object_alive']
    near = jp.sum(jp.square(objects - com), -1) < self.config.catch_radius ** 2
    caught = alive & near
    is_apple = jp.asarray(self._is_apple)
    apples = jp.sum(caught & is_apple).astype(jp.float32)
    bombs = jp.sum(caught & ~is_apple).astype(jp.float32)
    alive = alive & ~caught
    success = (~jp.any(alive & is_apple)).astype(jp.float32)
    info = dict(state.info, object_alive=alive, success=success)
    metrics = dict(state.metrics, apples=apples, bombs=bombs)
    reward = (apples - bombs + self.config.com_reward * proxy
              - self.config.com_penalty * self.config.ctrl_dt
              * state.metrics['com_speed'])
    failed = self._failure(state.data)
    reward = jp.where(failed, self.config.death_reward, reward)
    done = (~jp.any(alive)) | failed
    return state.replace(obs=self._get_obs(state.data, info), reward=reward,
                         done=done.astype(jp.float32), metrics=metrics,
                         info=info)

  def _get_obs(self, data: mjx.Data, info: dict) -> jax.Array:
    agent = super()._get_obs(data, info)
    if 'objects' not in info:
      # base.reset builds an observation before `reset` above has drawn the
      # objects; that one is replaced.
      return jp.concatenate([agent, jp.zeros(2 * self.config.n_bins,
                                             agent.dtype)])
    readings = self.sensor_readings(self.com(data), self.heading(data),
                                    info['objects'], info['object_alive'])
    return jp.concatenate([agent, readings.astype(agent.dtype)])


class Gather(GatherTask, swimmer.Swimmer):
  """The Swimmer (or, with `num_links=5`, the Snake) collecting apples."""

  config_class = GatherConfig

  def mjx_tuning(self) -> tuning.MjxTuning:
    # The robot (at most 5 m long) cannot span the 14 m arena, so at most 2
    # walls touch it, each with 2 contacts per link capsule.
    return dataclasses.replace(super().mjx_tuning(),
                               max_contact_points=4 * self.config.num_links)


class AntGather(GatherTask, ego_ant.EgoAnt):
  """HiPPO's low-gear Ant collecting apples (Fig. 2.8d)."""

  config_class = AntGatherConfig
