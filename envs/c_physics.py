"""MuJoCo C stepping of `mjx.Data` batches, behind `jax.pure_callback`.

The physics backend `physics='c'` (`MjxTaskEnv`): on a host without an
accelerator, MuJoCo C steps a batch of the env's model 16-90x faster than
MJX does on the same cores. The env's program still traces once and stays
one compiled program: each physics call is a host callback inside it, under
`lax.scan`, `vmap` (over envs and seeds) and `jit` alike; a vmapped call
reaches the host once, with the whole batch.

A call writes each simulation's state (every mjSTATE_INTEGRATION component
mjx.Data has: time, qpos, qvel, act, warm start, ctrl, applied forces,
mocap poses, ...) into a `mujoco.batch.Batch`, which runs mj_step (or
mj_forward) on a thread pool with the GIL released, and reads back the new
state and every public derived field of mjx.Data (body, geom, site and
camera poses, subtree_com, cdof, cvel, sensordata, the force and
acceleration vectors ...). As with `mjx.step`, derived fields describe the
state before the last substep. Each simulation runs from its own row, so
results are bit-identical at any thread count. The JAX implementation's own
fields (`data._impl`: contacts, constraint rows, the mass matrix in MJX's
layout) have no C counterpart of that layout and keep their reset values;
tasks read contact forces through sensors (sensordata), which C computes.

Threads: `MJX_SCALES_C_THREADS`, else every CPU this process may use.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import threading

import jax
import jax.numpy as jp
import mujoco
import numpy as np
from mujoco import batch as mj_batch
from mujoco import mjx

THREADS_ENV = 'MJX_SCALES_C_THREADS'

# mjx.Data's mjSTATE_INTEGRATION components: what a simulation runs from.
STATE_FIELDS = ('time', 'qpos', 'qvel', 'act', 'history', 'qacc_warmstart',
                'plugin_state', 'plastic', 'ctrl', 'qfrc_applied',
                'xfrc_applied', 'eq_active', 'mocap_pos', 'mocap_quat',
                'userdata')
# The state components mj_step changes (the rest are inputs).
STEPPED_FIELDS = ('time', 'qpos', 'qvel', 'act', 'history', 'qacc_warmstart',
                  'plugin_state', 'plastic')
# Public mjx.Data fields that neither mj_step nor mj_forward computes.
NOT_COMPUTED = ('qfrc_inverse',)


# The physics backends (`EnvConfig.physics`); 'auto' follows the device.
PHYSICS = ('mjx', 'c')


def check(physics: str) -> None:
  """Raises ValueError unless `physics` is 'auto' or a backend."""
  if physics != 'auto' and physics not in PHYSICS:
    raise ValueError(f"unknown physics {physics!r}; choose from 'auto', "
                     f"{', '.join(repr(p) for p in PHYSICS)}")


def resolve(physics: str) -> str:
  """'mjx' or 'c' for a `physics` setting: 'auto' is 'c' where JAX's default
  backend is the CPU (MuJoCo C is faster there), 'mjx' on an accelerator."""
  check(physics)
  if physics == 'auto':
    return 'c' if jax.default_backend() == 'cpu' else 'mjx'
  return physics


def default_threads() -> int:
  """`MJX_SCALES_C_THREADS`, else the CPUs this process may run on."""
  text = os.environ.get(THREADS_ENV, '')
  if text:
    threads = int(text)
    if threads < 1:
      raise ValueError(f'{THREADS_ENV} must be >= 1, got {text!r}')
    return threads
  try:
    return len(os.sched_getaffinity(0))
  except AttributeError:  # not Linux
    return os.cpu_count() or 1


def public_fields(data: mjx.Data) -> tuple[str, ...]:
  """mjx.Data's backend-independent fields (all but `_impl`)."""
  return tuple(f.name for f in dataclasses.fields(data) if f.name != '_impl')


class CPhysics:
  """Steps and forwards mjx.Data of one MjModel with MuJoCo C.

  Attributes:
    nthread: threads per call; read at each call, so it can change between
      calls of a compiled program (results do not depend on it).
  """

  def __init__(self, model: mujoco.MjModel, nthread: int | None = None):
    self.model = model
    self.nthread = default_threads() if nthread is None else nthread
    self._batches: dict[tuple[int, int], tuple[mj_batch.Batch,
                                               threading.Lock]] = {}
    self._lock = threading.Lock()
    template = mujoco.MjData(model)
    fields = public_fields(mjx.make_data(model))
    self._inputs = tuple(n for n in STATE_FIELDS if n in fields
                         and np.size(getattr(template, n)))
    derived = tuple(n for n in fields if n not in STATE_FIELDS
                    and n not in NOT_COMPUTED and n in mj_batch.DATA_FIELDS
                    and np.size(getattr(template, n)))
    stepped = tuple(n for n in STEPPED_FIELDS if n in self._inputs)
    # What a call returns: after a step the new state and derived fields;
    # after a forward only derived fields (mj_forward keeps the state).
    self._outputs = {'step': stepped + derived, 'forward': derived}

  def _batch(self, nsim: int) -> tuple[mj_batch.Batch, threading.Lock]:
    key = (nsim, self.nthread)
    with self._lock:
      if key not in self._batches:
        # The model is copied here: the env's model is final by then.
        b = mj_batch.Batch(self.model, nsim, self.nthread)
        for name in self._outputs['step']:
          b.bind(name)
        self._batches[key] = (b, threading.Lock())
      return self._batches[key]

  def _host(self, kind: str, nstep: int, outputs, *inputs: np.ndarray):
    """The callback: `inputs` in `self._inputs` order with leading batch
    dims; returns `outputs` (name, per-simulation shape, dtype)."""
    lead = np.shape(inputs[0])  # time: a scalar per simulation
    nsim = int(np.prod(lead, dtype=np.int64))
    b, lock = self._batch(nsim)
    with lock:  # XLA may run independent callbacks at once
      for name, value in zip(self._inputs, inputs):
        view = b.bind(name)
        view[...] = np.reshape(value, view.shape)
      if kind == 'step':
        b.step(nstep=nstep)
      else:
        b.forward()
      return tuple(b.bind(name).reshape(lead + shape).astype(dtype)
                   for name, shape, dtype in outputs)

  def _call(self, kind: str, data: mjx.Data, nstep: int = 1) -> mjx.Data:
    names = self._outputs[kind]
    fields = [getattr(data, n) for n in names]
    shapes = tuple(jax.ShapeDtypeStruct(x.shape, x.dtype) for x in fields)
    # Per simulation: without the axes of a batch passed in as such (vmap's
    # axes, which the host sees too, are not in these shapes).
    axes = data.time.ndim
    outputs = tuple((n, tuple(x.shape[axes:]), np.dtype(x.dtype))
                    for n, x in zip(names, fields))
    inputs = [getattr(data, n) for n in self._inputs]
    # C reads eq_active as a number.
    inputs = [x.astype(data.qpos.dtype) if x.dtype == jp.bool_ else x
              for x in inputs]
    outs = jax.pure_callback(
        functools.partial(self._host, kind, nstep, outputs), shapes, *inputs,
        vmap_method='broadcast_all')
    return data.replace(**dict(zip(names, outs)))

  def step(self, data: mjx.Data, nstep: int) -> mjx.Data:
    """`nstep` mj_steps of `data` (unbatched or with leading batch axes)."""
    return self._call('step', data, nstep)

  def forward(self, data: mjx.Data) -> mjx.Data:
    """mj_forward of `data`: its derived fields at its state."""
    return self._call('forward', data)
