"""The one exception type the launcher turns into a one-line error."""


class UsageError(Exception):
  """Bad input (flags, config, run folder); the CLI prints it and exits 2.

  Raised only before the launcher has changed anything on disk, so a run
  folder named in a failing command is always left as it was.
  """


class ExperimentError(Exception):
  """An Experiment breaks its contract (train/experiment.py): a bug in the
  preset, not in the command line. The CLI prints it and exits 1."""


class NonFiniteError(Exception):
  """Training produced NaN or Inf; the CLI prints it and exits 3. The run
  folder keeps its last finite checkpoint, so a resume (after a change) can
  start from there."""
