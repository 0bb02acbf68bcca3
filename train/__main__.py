"""`python -m train ...`: see train/cli.py."""

import sys

# Before the imports below: a SIGTERM or Ctrl-C from here on is recorded
# (train/stop_signals.py), never lost.
from train import stop_signals

stop_signals.install()

from train.cli import main  # pylint: disable=g-import-not-at-top,wrong-import-position

if __name__ == '__main__':
  sys.exit(main())
