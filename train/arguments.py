"""argparse for the subcommands, with the launcher's one-line errors."""

from __future__ import annotations

import argparse

from train.errors import UsageError


class OneLineParser(argparse.ArgumentParser):
  """An ArgumentParser whose errors are one `error:` line (a UsageError,
  exit 2) pointing at --help, instead of the usage block."""

  def error(self, message: str):
    raise UsageError(f'{" ".join(message.split())}; see `{self.prog} --help`')
