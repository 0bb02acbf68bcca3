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

Cost: each physics call hands the batch to the host and back. Inside a
compiled loop on 2 shared CPU cores that hand-off measured 2-6 ms a call
(the host work itself 0.1 ms for 64 point masses), so for a cheap model at
a small batch MJX is faster: the 2-D point at batch 64 stepped 10-16k env
steps/s with C against 135k with MJX (2026-12-21). Contact-rich models
(the Ant, the arm) are where C wins.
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

# mjx.Data's fields of the mjSTATE_INTEGRATION components: what a simulation
# runs from, and the order of a state row (mj_getState's: by component bit).
_S = mujoco.mjtState
STATE_COMPONENTS = (
    ('time', _S.mjSTATE_TIME), ('qpos', _S.mjSTATE_QPOS),
    ('qvel', _S.mjSTATE_QVEL), ('act', _S.mjSTATE_ACT),
    ('history', _S.mjSTATE_HISTORY),
    ('qacc_warmstart', _S.mjSTATE_WARMSTART),
    ('plugin_state', _S.mjSTATE_PLUGIN), ('plastic', _S.mjSTATE_PLASTIC),
    ('ctrl', _S.mjSTATE_CTRL), ('qfrc_applied', _S.mjSTATE_QFRC_APPLIED),
    ('xfrc_applied', _S.mjSTATE_XFRC_APPLIED),
    ('eq_active', _S.mjSTATE_EQ_ACTIVE), ('mocap_pos', _S.mjSTATE_MOCAP_POS),
    ('mocap_quat', _S.mjSTATE_MOCAP_QUAT), ('userdata', _S.mjSTATE_USERDATA))
STATE_FIELDS = tuple(name for name, _ in STATE_COMPONENTS)
# The state components mj_step changes (the rest are inputs).
STEPPED_FIELDS = ('time', 'qpos', 'qvel', 'act', 'history', 'qacc_warmstart',
                  'plugin_state', 'plastic')
# Public mjx.Data fields that neither mj_step nor mj_forward computes.
NOT_COMPUTED = ('qfrc_inverse',)
INTEGRATION = int(_S.mjSTATE_INTEGRATION)


# The physics backends (`EnvConfig.physics`); 'auto' follows the device.
PHYSICS = ('mjx', 'c')


def check(physics: str) -> None:
  """Raises ValueError unless `physics` is 'auto' or a backend."""
  if physics != 'auto' and physics not in PHYSICS:
    raise ValueError(f"unknown physics {physics!r}; choose from 'auto', "
                     f"{', '.join(repr(p) for p in PHYSICS)}")


def resolve(physics: str, mjx_faster_on_cpu: bool = False) -> str:
  """'mjx' or 'c' for a `physics` setting.

  'auto' is 'c' where JAX's default backend is the CPU, 'mjx' on an
  accelerator; except for models a task marks `mjx_faster_on_cpu`, whose
  physics costs less than the host callback's hand-off (the contact-free
  N-d point mass at 64 envs on 2 CPU cores, 2026-12-21: 141k env steps/s
  with MJX against 48k with C; the walled point mazes ran at 1.0-1.9x
  with C).
  """
  check(physics)
  if physics == 'auto':
    on_cpu = jax.default_backend() == 'cpu'
    return 'c' if on_cpu and not mjx_faster_on_cpu else 'mjx'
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


def state_layout(model: mujoco.MjModel) -> tuple[tuple[str, int], ...]:
  """(field, size) of the non-empty components of a mjSTATE_INTEGRATION row,
  in mj_getState's order."""
  layout = sorted(((int(bit), name) for name, bit in STATE_COMPONENTS),
                  key=lambda x: x[0])
  out = tuple((name, mujoco.mj_stateSize(model, bit)) for bit, name in layout)
  out = tuple((name, size) for name, size in out if size)
  if sum(size for _, size in out) != mujoco.mj_stateSize(model, INTEGRATION):
    raise ValueError('mjSTATE_INTEGRATION holds components mjx.Data lacks')
  return out


class CPhysics:
  """Steps and forwards mjx.Data of one MjModel with MuJoCo C.

  A call passes one array each way (a host callback's cost grows with its
  operands): the state rows [..., nstate] in, and the new state rows with
  the derived fields packed after them out.

  Attributes:
    nthread: threads per call; read at each call, so it can change between
      calls of a compiled program (results do not depend on it).
  """

  def __init__(self, model: mujoco.MjModel, nthread: int | None = None):
    self.model = model
    self.nthread = default_threads() if nthread is None else nthread
    self._batches: dict[tuple[int, int], tuple] = {}
    self._lock = threading.Lock()
    template = mujoco.MjData(model)
    fields = public_fields(mjx.make_data(model))
    missing = set(STATE_FIELDS) - set(fields)
    if missing:
      raise ValueError(f'mjx.Data lacks state fields {sorted(missing)}')
    self._state = state_layout(model)
    self._nstate = sum(size for _, size in self._state)
    self._derived = tuple(
        (n, int(np.size(getattr(template, n)))) for n in fields
        if n not in STATE_FIELDS and n not in NOT_COMPUTED
        and n in mj_batch.DATA_FIELDS and np.size(getattr(template, n)))
    self._nout = {'step': self._nstate + sum(s for _, s in self._derived),
                  'forward': sum(s for _, s in self._derived)}

  def _batch(self, nsim: int):
    """(batch, lock, derived views) for `nsim` simulations."""
    key = (nsim, self.nthread)
    with self._lock:
      if key not in self._batches:
        # The model is copied here: the env's model is final by then.
        b = mj_batch.Batch(self.model, nsim, self.nthread)
        views = tuple(b.bind(n).reshape(nsim, size)
                      for n, size in self._derived)
        self._batches[key] = (b, threading.Lock(), views)
      return self._batches[key]

  def _host(self, kind: str, nstep: int, rows: np.ndarray) -> np.ndarray:
    """The callback: state rows [..., nstate] (any leading dims) -> the
    packed outputs [..., nout]."""
    lead = rows.shape[:-1]
    nsim = int(np.prod(lead, dtype=np.int64))
    b, lock, views = self._batch(nsim)
    out = np.empty((nsim, self._nout[kind]), rows.dtype)
    with lock:  # XLA may run independent callbacks at once
      b.state[...] = rows.reshape(nsim, self._nstate)
      if kind == 'step':
        b.step(nstep=nstep)
        out[:, :self._nstate] = b.state
        start = self._nstate
      else:
        b.forward()
        start = 0
      for view, (_, size) in zip(views, self._derived):
        out[:, start:start + size] = view
        start += size
    return out.reshape(lead + (self._nout[kind],))

  def _call(self, kind: str, data: mjx.Data, nstep: int = 1) -> mjx.Data:
    # Leading axes of a batch passed in as such (vmap's axes, which the host
    # sees too, are not in these shapes).
    lead = data.time.shape
    dtype = data.qpos.dtype
    rows = jp.concatenate(
        [getattr(data, n).reshape(lead + (size,)).astype(dtype)
         for n, size in self._state], -1)
    out = jax.pure_callback(
        functools.partial(self._host, kind, nstep),
        jax.ShapeDtypeStruct(lead + (self._nout[kind],), dtype), rows,
        vmap_method='broadcast_all')
    parts = list(self._derived)
    if kind == 'step':
      parts = list(self._state) + parts
    fields, start = {}, 0
    for name, size in parts:
      if kind != 'step' or name in STEPPED_FIELDS or name not in STATE_FIELDS:
        old = getattr(data, name)
        fields[name] = out[..., start:start + size].reshape(old.shape).astype(
            old.dtype)
      start += size
    return data.replace(**fields)

  def step(self, data: mjx.Data, nstep: int) -> mjx.Data:
    """`nstep` mj_steps of `data` (unbatched or with leading batch axes)."""
    return self._call('step', data, nstep)

  def forward(self, data: mjx.Data) -> mjx.Data:
    """mj_forward of `data`: its derived fields at its state."""
    return self._call('forward', data)
