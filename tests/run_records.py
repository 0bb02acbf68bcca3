"""What two runs must share bit for bit, read from their run folders."""

import json
import pathlib

from train import metrics_log


def metrics_lines(run_dir: pathlib.Path) -> list[str]:
  """metrics.jsonl's lines without their wall-clock fields, as text: floats
  print with repr, which round-trips every bit (NaN included)."""
  out = []
  for line in (run_dir / 'metrics.jsonl').read_text().splitlines():
    record = json.loads(line)
    out.append(json.dumps({k: v for k, v in record.items()
                           if k not in metrics_log.WALL_CLOCK_FIELDS},
                          sort_keys=True))
  return out
