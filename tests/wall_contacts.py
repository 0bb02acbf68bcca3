"""MJX against MuJoCo C for a planar robot started against walls (tests' helper)."""

from __future__ import annotations

import jax
import jax.numpy as jp
import mujoco
import numpy as np
from mujoco import mjx


def _mjx_rollout(model, data, ctrls):
  def body(d, u):
    d = mjx.step(model, d.replace(ctrl=u))
    return d, d.qpos

  return jax.lax.scan(body, data, ctrls)[1]


_ROLLOUT = jax.jit(_mjx_rollout)


def wall_errors(env, starts, num_steps: int, hold: int, pose=None):
  """[(max |qpos_mjx - qpos_c|, steps touching a 'wall*' geom)] per start.

  Each start is `pose` (default: the model's qpos0) with qpos[:3] set to
  the start's root (slide x, slide y, heading; the Ant's torso x, y, z) and
  a push added to qvel[:2]; velocities are random and controls random,
  held for `hold` steps (seed = start index). The env must be built under
  x64 (a float64 MJX model).
  """
  m = env.mj_model
  wall = np.array([(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or '')
                   .startswith('wall') for g in range(m.ngeom)])
  out = []
  for seed, (root, push) in enumerate(starts):
    rng = np.random.default_rng(seed)
    qpos = np.asarray(m.qpos0 if pose is None else pose, np.float64).copy()
    qpos[:3] = root
    qvel = rng.normal(size=m.nv)
    qvel[:2] += push
    lo, hi = m.actuator_ctrlrange.T
    ctrls = np.repeat(rng.uniform(lo, hi, (num_steps // hold, m.nu)), hold, 0)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = qpos, qvel
    want, touching = np.empty((num_steps, m.nq)), 0
    for t, u in enumerate(ctrls):
      d.ctrl[:] = u
      mujoco.mj_step(m, d)
      want[t] = d.qpos
      touching += any(wall[c.geom1] or wall[c.geom2]
                      for c in d.contact[:d.ncon])
    data = mjx.make_data(env.mjx_model).replace(qpos=jp.asarray(qpos),
                                                qvel=jp.asarray(qvel))
    assert data.qpos.dtype == jp.float64
    got = np.asarray(_ROLLOUT(env.mjx_model, data, jp.asarray(ctrls)))
    out.append((float(np.abs(got - want).max()), touching))
  return out
