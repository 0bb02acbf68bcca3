"""MJX performance settings of a task's model, applied when it is built.

MJX's own performance advice: the fewest solver iterations that keep the
simulation stable, only the contacts that matter, eulerdamp off where joint
damping is absent or explicit Euler handles it, and caps on contact rows.
Under `vmap` every env pays for the slowest one: the Newton loop runs until
the last env converges, the line search is a fixed-length scan of
`ls_iterations` steps, and every potential contact is a constraint row
whether it touches or not. So each of these settings cuts work that every
env of a batch does.

A task names its settings in `MjxTaskEnv.mjx_tuning()`; the config's
`mjx_tuning` field (default True) applies them, False builds the model as it
was before tuning (benchmarks/physics_tuning.py measures both side by side).
The masses, gears, timesteps and frame skips of the thesis's tasks are not
touched. MuJoCo C steps the same tuned MjModel (options, contact bits and
caps alike; C ignores `max_contact_points`, so a cap must exceed the
contacts that can touch at once, and the MJX-against-C tests check it).
"""

from __future__ import annotations

import dataclasses

import mujoco


@dataclasses.dataclass(frozen=True)
class MjxTuning:
  """Model settings for fast MJX stepping (None: leave the model's own).

  Attributes:
    iterations: Newton iteration cap (`opt.iterations`).
    ls_iterations: line-search steps (`opt.ls_iterations`).
    tolerance: Newton's stopping tolerance (`opt.tolerance`).
    eulerdamp: False disables implicit joint damping in the Euler step
      (`mjDSBL_EULERDAMP`).
    no_contact: geoms that collide with nothing (contype and conaffinity 0).
    max_contact_points: contacts kept per condim group (MJX's custom
      numeric); caps the constraint rows.
  """

  iterations: int | None = None
  ls_iterations: int | None = None
  tolerance: float | None = None
  eulerdamp: bool = True
  no_contact: tuple[str, ...] = ()
  max_contact_points: int | None = None

  def apply(self, spec: mujoco.MjSpec) -> None:
    """Writes the settings into `spec` (before it is compiled)."""
    if self.iterations is not None:
      spec.option.iterations = self.iterations
    if self.ls_iterations is not None:
      spec.option.ls_iterations = self.ls_iterations
    if self.tolerance is not None:
      spec.option.tolerance = self.tolerance
    if not self.eulerdamp:
      spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    for name in self.no_contact:
      geom = spec.geom(name)
      if geom is None:
        raise ValueError(f'no geom named {name!r} to exclude from contacts')
      geom.contype, geom.conaffinity = 0, 0
    if self.max_contact_points is not None:
      numeric = spec.numeric('max_contact_points')
      if numeric is None:
        spec.add_numeric(name='max_contact_points',
                         data=[float(self.max_contact_points)])
      else:
        numeric.data = [float(self.max_contact_points)]


def build(xml: str, tuning: MjxTuning | None) -> mujoco.MjModel:
  """The MjModel of MJCF `xml`, with `tuning` applied if given."""
  if tuning is None:
    return mujoco.MjModel.from_xml_string(xml)
  spec = mujoco.MjSpec.from_string(xml)
  tuning.apply(spec)
  return spec.compile()


def numeric(model: mujoco.MjModel, name: str) -> float | None:
  """A custom numeric's value (e.g. 'max_contact_points'), None if absent."""
  id_ = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
  return None if id_ < 0 else float(model.numeric_data[
      model.numeric_adr[id_]])
