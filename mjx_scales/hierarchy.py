"""Managers over frozen skills: the task as seen every T low-level steps (SNN4HRL, ch. 2.4, Fig. 2.3).

`SkillEnv` wraps a task env: its action is a skill index z, and one of its
steps runs the frozen skill with latent z for `switch_time` low-level steps,
summing their rewards. A manager is then an ordinary categorical policy on
that env, so every trainer (and curriculum) drives it unchanged. A skill is
a pure function (agent observation [O_a], z, key) -> action: the SNN with
z as its latent, or the Multi-policy baseline's z-th independent policy.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jp

from mjx_scales import agent, networks, rollout, skills

# skill(agent_obs [O_a], latent [] int32, key) -> action [A].
Skill = Callable[[jax.Array, jax.Array, jax.Array], jax.Array]


def snn_skill(nets: networks.ActorCritic, params: agent.AgentParams,
              num_skills: int, deterministic: bool = False) -> Skill:
  """The pretrained SNN with the manager's z in place of its latent."""

  def act(obs, latent, key):
    dist = agent.dist_params(nets, params, skills.with_latent(obs, latent,
                                                              num_skills))
    return nets.dist.mode(dist) if deterministic else nets.dist.sample(
        dist, key)

  return act


def multi_policy_skill(nets: networks.ActorCritic, stacked: agent.AgentParams,
                       deterministic: bool = False) -> Skill:
  """The Multi-policy baseline: z picks one of K independently trained
  single-skill policies, whose params are stacked on a leading axis K."""

  def act(obs, latent, key):
    params = jax.tree.map(lambda p: p[latent], stacked)
    dist = agent.dist_params(nets, params, skills.with_latent(
        obs, jp.zeros((), jp.int32), 1))
    return nets.dist.mode(dist) if deterministic else nets.dist.sample(
        dist, key)

  return act


class SkillEnv:
  """The task with the skill index as action and `switch_time` low-level
  steps per step.

  Everything else (goals, tasks, eval points) is the wrapped env's. A
  low-level episode that ends inside a manager step freezes there: the rest
  of the T steps add nothing.
  """

  def __init__(self, env, skill: Skill, num_skills: int, switch_time: int,
               agent_obs_size: int | None = None):
    if switch_time < 1:
      raise ValueError(f'switch_time must be >= 1, got {switch_time}')
    self.env = env
    self.skill = skill
    self.num_skills = num_skills
    self.switch_time = switch_time
    self.agent_obs_size = agent_obs_size or env.agent_obs_size

  def __getattr__(self, name: str) -> Any:
    return getattr(self.env, name)

  @property
  def action_size(self) -> int:
    return self.num_skills  # the manager's logits

  @property
  def observation_size(self) -> int:
    return self.env.observation_size

  @property
  def dt(self) -> float:
    return self.env.dt * self.switch_time

  def reset(self, rng: jax.Array, task=None):
    return self.env.reset(rng, task)

  def step(self, state, action: jax.Array):
    latent = jp.asarray(action, jp.int32).reshape(())
    rng, run_key = jax.random.split(state.info['rng'])

    def low_level(carry, key):
      s, ended, total = carry
      act = self.skill(s.obs[:self.agent_obs_size], latent, key)
      nxt = self.env.step(s, act)
      nxt = jax.tree.map(lambda new, old: jp.where(ended > 0, old, new), nxt,
                         s)
      total = total + jp.where(ended > 0, 0.0, nxt.reward)
      return (nxt, jp.maximum(ended, nxt.done), total), None

    start = state.replace(done=jp.zeros_like(state.done))
    (final, ended, total), _ = jax.lax.scan(
        low_level, (start, jp.zeros(()), jp.zeros(())),
        jax.random.split(run_key, self.switch_time))
    info = dict(final.info, rng=rng)
    return final.replace(reward=total, done=ended, info=info)


def flat_manager_policy(manager: rollout.Policy, skill: Skill,
                        switch_time: int,
                        agent_obs_size: int) -> rollout.Policy:
  """A manager over skills as one policy of the low-level env.

  What `SkillEnv` plays, one low-level step at a time (so that each can be
  watched): every `switch_time` steps the manager (a stateless policy whose
  params are this policy's) picks z from the task's observation, and the
  skill acts with it. extras: 'latent' [B] and 'decision' [B] (1 where the
  manager chose).
  """

  def init_carry(key, batch):
    del key
    zeros = jp.zeros((batch,), jp.int32)
    return zeros, zeros  # (latent, steps left): 0 left, decide at once

  def step(params, carry, obs, key):
    latent, left = carry
    manager_key, skill_key = jax.random.split(key)
    decide = left <= 0
    chosen, _, _ = manager.step(params, (), obs, manager_key)
    latent = jp.where(decide, jp.asarray(chosen, jp.int32), latent)
    action = jax.vmap(skill)(obs[:, :agent_obs_size], latent,
                             jax.random.split(skill_key, obs.shape[0]))
    left = jp.where(decide, switch_time, left) - 1
    return action, (latent, left), {'latent': latent,
                                    'decision': decide.astype(obs.dtype)}

  return rollout.Policy(init_carry, step)
