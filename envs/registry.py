"""Names every task: `make(name, **overrides)` builds it."""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Callable

from envs import ant, arm, base, block_pusher, blocks, ego_ant, fetch, gather
from envs import peg_insertion, point_maze
from envs import point_nd
from envs import swimmer
from envs import swimmer_maze

_ENVS: dict[str, Callable[..., base.MjxTaskEnv]] = {}


def register(name: str, factory: Callable[..., base.MjxTaskEnv]) -> None:
  if name in _ENVS:
    raise ValueError(f'task {name!r} is already registered')
  _ENVS[name] = factory


def make(name: str, **overrides: Any) -> base.MjxTaskEnv:
  """Builds the task `name`, with config fields overridden by keyword."""
  if name not in _ENVS:
    raise KeyError(f'unknown task {name!r}; known tasks: '
                   f'{", ".join(sorted(_ENVS))}')
  return _ENVS[name](**overrides)


def env_class(name: str) -> type[base.MjxTaskEnv]:
  """The class task `name` builds."""
  factory = _ENVS[name]
  return factory.func if isinstance(factory, functools.partial) else factory


def get_config(name: str) -> base.EnvConfig:
  """The default config of task `name` (an immutable dataclass)."""
  factory = _ENVS[name]
  cls = factory.func if isinstance(factory, functools.partial) else factory
  defaults = factory.keywords if isinstance(factory, functools.partial) else {}
  fields = {f.name for f in dataclasses.fields(cls.config_class)}
  return cls.config_class(**{k: v for k, v in defaults.items() if k in fields})


for _dim in range(2, 7):
  register(f'point_{_dim}d', functools.partial(point_nd.PointND, dim=_dim))

# Goal spaces per the original code: point maze (0, 0) +- 7, Ant U-maze
# (2, 2) +- 5 (the same box bounds the U-maze at s = 2 for the point).
register('point_u_maze', functools.partial(
    point_maze.PointMaze, layout='u_maze', goal_center=(2.0, 2.0),
    goal_half=5.0))
# Reverse curriculum (ch. 3.7): A.3's maze point, accelerations of up to
# 5 m/s^2 per axis and no velocity bound (the original point2.xml: +-2 N on
# 0.42 kg), 500 steps of 0.02 s. A planner-following controller reaches the
# goal from 92 % of rho_0 within them (docs/experiment_log.md).
register('point_g_maze', functools.partial(
    point_maze.PointMaze, layout='g_maze', goal_center=(0.0, 0.0),
    goal_half=7.0, control='acceleration', max_accel=5.0))
register('point_multi_path_maze', functools.partial(
    point_maze.PointMaze, layout='multi_path', goal_center=(0.0, 0.0),
    goal_half=7.0))
register('point_four_rooms', point_maze.PointFourRooms)
# goalGAIL's other tasks (ch. 4.5, Fig. 4.2b-d): the block pusher and the
# Fetch-like gripper's Pick & Place and Stack Two.
register('block_pusher', block_pusher.BlockPusher)
register('fetch_pick_place', fetch.FetchPickPlace)
register('fetch_stack_two', fetch.FetchStackTwo)
register('ant_free', ant.Ant)
register('ant_u_maze', functools.partial(
    ant.Ant, layout='u_maze', goal_center=(2.0, 2.0), goal_half=5.0))
# Reverse curriculum: eps 0.5 per thesis ch. 3.7 (the code used 1.0).
register('ant_maze_rc', functools.partial(
    ant.Ant, layout='u_maze', goal_center=(2.0, 2.0), goal_half=5.0,
    fixed_goal=(0.0, 4.0), episode_length=2000))
# Reverse curriculum, 7-DoF arm (ch. 3.7, A.4): fixed goals, eps 0.03.
register('arm_ring_peg', arm.RingOnPeg)
register('arm_key', arm.KeyInsertion)
# SNN4HRL's skill pretraining (ch. 2.4, A.1): CoM speed in a viscous plane.
register('swimmer', swimmer.Swimmer)
register('snake', functools.partial(swimmer.Swimmer, num_links=5))
# HiPPO's quadruped (ch. 2.7, A.2): rllab's low-gear Ant, egocentric.
register('low_gear_ant', ego_ant.EgoAnt)
# Gather (ch. 2.5, A.1; 2.7, A.2): R 6 and 5k low-level steps for the
# Swimmer; HiPPO's Snake Gather keeps R 6 with 8k steps (A.2,
# docs/reference-facts.md), SNN4HRL's grows to R 10 with the horizon in
# proportion (A.1).
register('swimmer_gather', gather.Gather)
register('snake_gather', functools.partial(gather.Gather, num_links=5,
                                           episode_length=8000))
register('snake_gather_10', functools.partial(
    gather.Gather, num_links=5, activity_range=10.0,
    episode_length=round(5000 * 10 / 6)))
# Fig. A.5b's larger Snake Gather: R 15 ("size 15", A.1's size being R:
# 6 for the Swimmer, 10 for the Snake), the horizon in proportion.
register('snake_gather_15', functools.partial(
    gather.Gather, num_links=5, activity_range=15.0,
    episode_length=round(5000 * 15 / 6)))
# HiPPO's Ant Gather (Fig. 2.8d, A.2): R 6, 5k steps.
register('ant_gather', gather.AntGather)
# HiPPO's Block tasks (Fig. 2.8a-b, A.2): walls of random heights, +1 per
# wall cleared, 1000 steps.
register('block_hopper', blocks.BlockHopper)
register('block_half_cheetah', blocks.BlockHalfCheetah)
# Their wall-less planes, where Fig. 2.12's DIAYN skills are pretrained.
register('block_hopper_no_walls', functools.partial(blocks.BlockHopper,
                                                    walls=False))
register('block_half_cheetah_no_walls', functools.partial(
    blocks.BlockHalfCheetah, walls=False))
# SNN4HRL's mazes (ch. 2.5, Fig. 2.4a-c, A.1): rllab's maze ids 0, 8, 9, 10
# (Mazes 0-3) for the Swimmer at s = 4 (envs/swimmer_maze.py says why), 10k
# low-level steps; the Snake's Maze 0 at s = 7, span 2 pi, with the horizon
# scaled by 7 / 2 as its run script did.
for _k, _layout in enumerate(('u_maze', 'u_maze_reflected', 'u_maze_mirrored',
                              'u_maze_mirrored_reflected')):
  register(f'swimmer_maze{_k}', functools.partial(swimmer_maze.SwimmerMaze,
                                                  layout=_layout))
register('snake_maze0', functools.partial(
    swimmer_maze.SwimmerMaze, num_links=5, layout='u_maze', maze_scaling=7.0,
    sensor_span=2 * math.pi, episode_length=round(10_000 * 7 / 2)))
# Fig. A.5d's larger Maze 0 for the Snake: "size 9" is the cell side s
# (A.1: the maze grows "from 2 to 7"), the horizon scaled by 9 / 2.
register('snake_maze0_9', functools.partial(
    swimmer_maze.SwimmerMaze, num_links=5, layout='u_maze', maze_scaling=9.0,
    sensor_span=2 * math.pi, episode_length=round(10_000 * 9 / 2)))
# GUAPO (ch. 4.6-4.7): peg insertion with a coarse estimate of the hole.
register('peg_insertion', peg_insertion.PegInsertion)


def __getattr__(name: str):
  if name == 'ALL_ENVS':
    return tuple(sorted(_ENVS))
  raise AttributeError(name)
