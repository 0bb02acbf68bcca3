"""The hierarchical and goal-conditioned methods' defining computations.

SNN4HRL's mutual-information bonus in the reward the policy trains on
(Eq. 2.1-2.2), HiPPO's random time commitment (Algorithm 2), HER's 'future'
relabelling distribution, goalGAIL's shaped reward (Algorithm 7) and
GUAPO's switch between the model-based and the RL policy (Eqs. 4.4-4.5),
each against a hand computation on hand-made inputs. No env is stepped.
"""

from __future__ import annotations

import collections
import math

import jax
import jax.numpy as jnp
import numpy as np

import tolerances
from mjx_scales import guapo, her_training, hippo, replay, rollout, sac
from mjx_scales import networks, normalizer, skill_training


# ---------------------------------------------------------------- SNN4HRL


def test_the_skill_reward_adds_alpha_log_posterior_from_cell_counts():
  # K = 2 skills, T = 3 steps, B = 4 envs (latents 0, 0, 1, 1) on a grid of
  # 1 m cells over [-2, 2]^2. Skill 0 stays in cell A; skill 1 visits A
  # once and cell B twice per env.
  config = skill_training.SkillTrainingConfig(num_skills=2, mi_bonus=0.3,
                                              mesh_density=1.0,
                                              grid_half=2.0)
  t_len, b, obs_size = 3, 4, 2
  latent = np.broadcast_to(np.array([0, 0, 1, 1]), (t_len, b))
  a, b_cell = (0.5, 0.5), (1.5, -0.5)
  xy = np.where((latent == 1)[..., None] & (np.arange(t_len) > 0)[:, None,
                                                                   None],
                b_cell, a)
  valid = np.ones((t_len, b))
  valid[2, 1] = 0.0  # env 1's episode ended after two steps
  rng = np.random.default_rng(0)
  reward = rng.normal(size=(t_len, b)) * valid
  traj = rollout.Trajectory(
      obs=jnp.asarray(rng.normal(size=(t_len, b, obs_size)), jnp.float32),
      action=jnp.zeros((t_len, b, 1)), reward=jnp.asarray(reward, jnp.float32),
      done=jnp.zeros((t_len, b)), valid=jnp.asarray(valid, jnp.float32),
      extras={'latent': jnp.asarray(latent, jnp.int32)},
      metrics={'com_x': jnp.asarray(xy[..., 0], jnp.float32),
               'com_y': jnp.asarray(xy[..., 1], jnp.float32),
               'com_speed': jnp.zeros((t_len, b))})
  final_obs = jnp.zeros((b, obs_size))
  shaped, final, metrics = skill_training.mi_bonus_transform(config)(
      traj, final_obs)
  # Valid visits of cell A: skill 0 3 + 2, skill 1 1 + 1; of B: skill 1 4.
  counts = {(a, 0): 5, (a, 1): 2, (b_cell, 1): 4}
  log_post = np.zeros((t_len, b))
  for t in range(t_len):
    for j in range(b):
      if valid[t, j]:
        cell = tuple(xy[t, j])
        own = counts.get((cell, latent[t, j]), 0)
        total = sum(v for (c, _), v in counts.items() if c == cell)
        log_post[t, j] = math.log(own / total)
  want = reward + config.mi_bonus * log_post
  np.testing.assert_allclose(shaped.reward, want,
                             atol=tolerances.atol(np.abs(want).max() + 1, 4))
  assert np.abs(log_post).max() > 0.5  # the bonus is not ~0 here
  # The latent rides in the observations the policy and baseline see.
  np.testing.assert_array_equal(shaped.obs[..., obs_size:],
                                np.eye(2)[latent])
  np.testing.assert_array_equal(final[:, obs_size:], np.eye(2)[latent[-1]])
  # Sums of T terms, then a mean over B, all of one sign.
  np.testing.assert_allclose(metrics['bonus_return'],
                             np.mean(np.sum(log_post, 0)),
                             rtol=tolerances.rtol(t_len + b))


# ---------------------------------------------------------------- HiPPO


def test_hippo_commitments_are_uniform_on_p_min_to_p_max():
  obs_size, steps, batch = 3, 200, 64
  config = hippo.HiPPOConfig(num_skills=3, p_min=2, p_max=5)
  nets = hippo.make_nets(obs_size, obs_size, 1, config, (4,), (4,), (4,))
  params = hippo.init_params(nets, obs_size, obs_size, config.num_skills,
                             jax.random.PRNGKey(0))
  policy = hippo.hippo_policy(nets, config, obs_size)
  obs = jax.random.normal(jax.random.PRNGKey(1), (batch, obs_size))

  @jax.jit
  def run(key):
    carry = policy.init_carry(key, batch)
    def body(carry, k):
      _, carry, extras = policy.step(params, carry, obs, k)
      return carry, (extras['decision'], extras['latent'], extras['time'])
    return jax.lax.scan(body, carry, jax.random.split(key, steps))[1]

  decision, latent, time = (np.asarray(x) for x in run(jax.random.PRNGKey(2)))
  assert (decision[0] == 1).all()
  periods = collections.Counter()
  for j in range(batch):
    starts = np.flatnonzero(decision[:, j])
    periods.update(np.diff(starts).tolist())
    for s, e in zip(starts, starts[1:]):
      assert (latent[s:e, j] == latent[s, j]).all()  # z held to the end
      # The time feature at a decision is p / p_max.
      np.testing.assert_allclose(time[s, j] * config.p_max, e - s,
                                 rtol=tolerances.rtol(2))
  values = range(config.p_min, config.p_max + 1)
  assert set(periods) == set(values)
  total = sum(periods.values())
  # p ~ U{p_min..p_max}: each of the 4 values a quarter of the time (the
  # binomial std over ~3700 commitments is 0.007).
  for p in values:
    assert abs(periods[p] / total - 1 / len(values)) < 0.03, periods


# ---------------------------------------------------------------- HER


def test_her_future_goal_is_uniform_over_the_rest_of_the_episode():
  # One episode of L = 5 steps; achieved[t] = t + 1 names the step.
  length, horizon = 5, 6
  buffer = replay.init(2, horizon, 1, 1, 1)
  steps = jnp.arange(horizon, dtype=jnp.float32)[None, :, None]
  buffer = replay.add(buffer, obs=steps, action=jnp.zeros((1, horizon, 1)),
                      next_obs=steps + 1, achieved=steps + 1,
                      goal=jnp.full((1, 1), -1.0),
                      length=jnp.array([length]))
  relabel = lambda obs, goal: jnp.concatenate([obs, goal], -1)
  reached = lambda achieved, goal: jnp.all(achieved == goal, -1).astype(
      jnp.float32)
  num = 40000
  batch = replay.sample(buffer, jax.random.PRNGKey(0), num, 0.8, reached,
                        relabel)
  step = np.asarray(batch.obs[:, 0]).astype(int)
  goal = np.asarray(batch.obs[:, 1]).astype(int)
  relabelled = goal >= 0
  # future_p = 0.8 of the goals are relabelled ...
  assert abs(relabelled.mean() - 0.8) < 0.01
  assert set(np.unique(step)) == set(range(length))
  # ... to f(s_t') with t' uniform on t + 1 .. L: P(t, t') = 1/L 1/(L - t).
  future = goal[relabelled]  # t' (achieved[t' - 1] = t')
  for t in range(length):
    here = future[step[relabelled] == t]
    freq = np.bincount(here, minlength=length + 1)[1:] / len(here)
    want = np.where(np.arange(1, length + 1) > t, 1 / (length - t), 0.0)
    np.testing.assert_allclose(freq, want, atol=0.03)


# ---------------------------------------------------------------- goalGAIL


def test_goalgail_reward_is_one_minus_delta_r_plus_delta_log_d():
  reward = jnp.array([0.0, 1.0, 1.0, 0.0])
  log_d = jnp.array([-0.7, -0.1, -3.0, 0.0])
  for delta in (0.0, 0.1, 1.0):
    got = her_training.gail_reward(reward, log_d, jnp.float32(delta))
    want = (1 - delta) * np.asarray(reward) + delta * np.asarray(log_d)
    np.testing.assert_allclose(got, want, atol=tolerances.atol(3.0, 3))
  np.testing.assert_allclose(
      her_training.gail_reward(reward, log_d, jnp.float32(0.25)),
      [-0.175, 0.725, 0.0, 0.0], atol=tolerances.atol(3.0, 3))


# ---------------------------------------------------------------- GUAPO


def _guapo_policy(method, close_loop=True):
  """pi_MB pushes +1, the script -1; the robot sits at point, obs [6]:
  point then the estimate."""
  task = guapo.GUAPOTask(
      point=lambda obs: obs[..., :3], estimate=lambda obs: obs[..., 3:],
      local_obs=lambda obs: obs[..., :2],
      approach=lambda point, g: jnp.ones_like(point),
      script=lambda point, g: -jnp.ones_like(point),
      locate=lambda point, g: point, std=jnp.array([0.01, 0.01, 0.0]))
  nets = sac.SACNets(sac.tanh_gaussian_policy(2, 3, (4,)),
                     networks.q_network(2, 3, (4,)))
  params = sac.init_params(nets, 2, jax.random.PRNGKey(0))
  params = params.replace(obs_stats=normalizer.identity(2))
  config = guapo.GUAPOConfig(method=method, close_loop=close_loop,
                             num_hypotheses=256)
  policy, _ = guapo.make_policy(task, nets, config, deterministic=True)
  return policy, nets, params, config


def test_guapo_acts_with_rl_inside_the_estimated_region_only():
  policy, nets, params, config = _guapo_policy('guapo')
  region = config.region
  estimate = jnp.zeros(3)
  # On the hole's axis; 2 cm off (inside the 3 cm radius for most of the
  # 1 cm-std hypotheses); 10 cm off; above the region's height.
  points = jnp.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.1, 0.0, 0.0],
                      [0.0, 0.0, region.height + 0.05]])
  obs = jnp.concatenate([points, jnp.broadcast_to(estimate, (4, 3))], -1)
  belief = guapo.Belief(localized=jnp.zeros(4, bool), located=jnp.zeros((4, 3)))
  action, _, extras = policy.step((params, belief), None, obs,
                                  jax.random.PRNGKey(1))
  # Eq. 4.4 by hand: the fraction of hypotheses g_i ~ N(estimate, std)
  # whose cylinder holds the point, against eps = 0.1.
  noise = np.asarray(jax.random.normal(jax.random.PRNGKey(0),
                                       (config.num_hypotheses, 3)))
  hyps = np.asarray(estimate) + np.array([0.01, 0.01, 0.0]) * noise
  horiz = np.linalg.norm(np.asarray(points)[:, None, :2] - hyps[None, :, :2],
                         axis=-1)
  dz = np.asarray(points)[:, None, 2] - hyps[None, :, 2]
  prob = np.mean((horiz <= region.radius) & (dz <= region.height)
                 & (dz >= -region.depth), -1)
  inside = prob > config.threshold
  np.testing.assert_array_equal(inside, [True, True, False, False])
  np.testing.assert_array_equal(extras['in_estimated_region'], inside)
  np.testing.assert_array_equal(extras['rl_active'], inside)
  rl = sac.act(nets, params, obs[:, :2], None, True)
  np.testing.assert_array_equal(action[inside], rl[inside])
  np.testing.assert_array_equal(action[~inside], 1.0)  # pi_MB


def test_a_located_goal_collapses_the_region_to_its_own():
  # Localised at (0.05, 0, 0): the point 5 cm from the estimate is now on
  # the located hole's axis (RL acts), the one at the estimate is 5 cm off
  # it (pi_MB acts), and one 3.3 cm beside the located hole is outside its
  # 3 cm radius, certain now (with the 1 cm perception std it would be in
  # hat S_u). Without closing the loop the estimate still rules.
  for close_loop, want in ((True, [False, True, False]),
                           (False, [True, False, False])):
    policy, _, params, _ = _guapo_policy('guapo', close_loop)
    points = jnp.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.083, 0.0, 0.0]])
    obs = jnp.concatenate([points, jnp.zeros((3, 3))], -1)
    belief = guapo.Belief(localized=jnp.ones(3, bool),
                          located=jnp.array([[0.05, 0.0, 0.0]] * 3))
    _, _, extras = policy.step((params, belief), None, obs,
                               jax.random.PRNGKey(1))
    np.testing.assert_array_equal(extras['in_estimated_region'], want)
