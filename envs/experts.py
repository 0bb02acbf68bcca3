"""The scripted or planned expert of each goalGAIL task (thesis ch. 4.5).

`expert_for(env)` returns an object whose `act_on_obs(obs [..., O])` is a
pure, jittable map from observations (which end with the goal) to actions
in [-1, 1]^A: what `mjx_scales.demos.expert_policy` turns into the
demonstrator of ch. 4.4 (noise and epsilon-greedy for Fig. 4.5 included).
"""

from __future__ import annotations

from envs import block_pusher, fetch, planner


def expert_for(env):
  """The expert of `env`: the maze planner (four rooms), the block
  pusher's or the Fetch tasks' scripted controller."""
  if isinstance(env, block_pusher.BlockPusher):
    return block_pusher.BlockPusherExpert(env.config.max_step)
  if isinstance(env, fetch.FetchTask):
    return fetch.FetchExpert(env.config.num_blocks, env.config.max_step)
  return planner.planner_for(env)
