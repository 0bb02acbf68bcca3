"""The low-gear Ant seen from its own body: HiPPO's quadruped (thesis ch. 2.7, A.2).

Model: envs/ant.py's Ant (its legs, contacts and Euler integration) with the
motors of rllab's "low-gear" Ant that HiPPO's Ant Gather used
(docs/reference-facts.md: gear 30 on a [-1, 1] control, timestep 0.01). rllab
steps the model once per control step (frame skip 1), so `ctrl_dt` is the
0.01 s physics step; the original integrated with RK4, we keep the Ant's
semi-implicit Euler (envs/ant.py says why).

Observation: egocentric, qpos[2:] + qvel (the torso xy left out), the 27
dimensions A.2 gives the Ant; this is what a skill reads. `heading` is the
yaw of the torso's x axis, which Gather's sensors measure bearings from
(rllab's `get_ori`).

Pretraining task (envs/locomotion.py, as for the Swimmer): reward the CoM's
planar speed minus 0.5e-2 |a|^2 (rllab's Ant control cost). The episode
fails when the torso height leaves `z_range`, as the goal Ant's does.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jp
import mujoco
from mujoco import mjx

from envs import ant, base, locomotion


@dataclasses.dataclass(frozen=True)
class EgoAntConfig(locomotion.DynamicsFields, base.EnvConfig):
  """Attributes:
    gear: motor torque (N m) at control 1.
    ctrl_cost: weight of |a|^2 (a in [-1, 1]) in the CoM-speed reward.
    z_range: torso heights outside which the episode fails.
    reset_noise: half-width of the uniform noise on the start joint angles.
  """

  ctrl_dt: float = 0.01
  sim_dt: float = 0.01
  episode_length: int = 500
  reward: str = 'com_speed'
  gear: float = 30.0
  ctrl_cost: float = 0.5e-2
  z_range: tuple[float, float] = (0.3, 1.0)
  reset_noise: float = 0.0


class EgoAnt(locomotion.CoMSpeedTask):
  """The low-gear Ant rewarded for moving its centre of mass."""

  config_class = EgoAntConfig
  wall_affinity = 2  # the torso, knee and foot spheres (envs/ant.py).

  def mjx_tuning(self):
    # Gather's subclass adds 4 wall planes, whose contacts the cap bounds;
    # it leaves the floor's 5 (torso and feet) alone.
    return ant.ant_tuning(walls=True)

  def mjcf(self) -> str:
    return self._arena_mjcf()

  def _arena_mjcf(self, arena: str = '') -> str:
    """The Ant's MJCF with `arena` geoms (conaffinity bit 2: the torso, knee
    and foot spheres meet them)."""
    return ant.ant_mjcf('low_gear_ant', self.config.sim_dt,
                        gear=self.config.gear, arena=arena)

  def _post_init(self) -> None:
    self._torso = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY,
                                    'torso')
    self._init_qpos = jp.asarray(self.mj_model.key_qpos[0])

  def com(self, data: mjx.Data) -> jax.Array:
    """[2] the whole Ant's centre of mass in the plane."""
    return data.subtree_com[self._torso, :2]

  def heading(self, data: mjx.Data) -> jax.Array:
    """[] the yaw of the torso's x axis (rad)."""
    xmat = data.xmat[self._torso]
    return jp.arctan2(xmat[1, 0], xmat[0, 0])

  def sample_start(self, key: jax.Array):
    """The rest pose, leg joints (qpos[7:]) jittered by `reset_noise`."""
    noise = self.config.reset_noise
    qpos = self._init_qpos.at[7:].add(jax.random.uniform(
        key, (self.mj_model.nq - 7,), minval=-noise, maxval=noise))
    return qpos, jp.zeros(self.mj_model.nv)

  def _failure(self, data: mjx.Data) -> jax.Array:
    return ant.torso_out_of_range(data, self.config.z_range)
