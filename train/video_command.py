"""`python -m train video RUN_DIR --out FILE.mp4`: episodes of a run's trained
policy, rendered headless.

Restores a checkpoint (train/evaluate.py's `load_acting`) and renders it
with train/video.py, which `--video-every` uses during training too.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
from typing import Any, Sequence

from train import arguments
from train import evaluate
from train import gl_backend
from train import video
from train.errors import UsageError


def _parser() -> argparse.ArgumentParser:
  parser = arguments.OneLineParser(
      prog='python -m train video',
      description='An mp4 (and a contact-sheet PNG beside it) of episodes '
      'of a run\'s trained policy, rendered headless.')
  parser.add_argument('run_dir', help='a run folder')
  parser.add_argument('--out', required=True, help='the .mp4 to write')
  parser.add_argument('--checkpoint', type=int, default=None,
                      help='the iteration to restore (default: the latest)')
  parser.add_argument('--episodes', type=int, default=1)
  parser.add_argument('--task-from', choices=video.TASK_SOURCES,
                      default='eval',
                      help="the episodes' tasks: the preset's test points "
                      "(eval, default), uniform feasible goals, or starts "
                      'from rho_0')
  parser.add_argument('--seed-index', type=int, default=0,
                      help='which seed of a sweep (0: the first)')
  parser.add_argument('--deterministic', action='store_true',
                      help='act with the policy mean (default: sample)')
  parser.add_argument('--key', type=int, default=0,
                      help='PRNG seed of the episodes')
  parser.add_argument('--width', type=int, default=320)
  parser.add_argument('--height', type=int, default=240)
  parser.add_argument('--stride', type=int, default=0,
                      help='draw every N-th step (default: at most 400 '
                      'frames an episode)')
  parser.add_argument('--horizon', type=int, default=0,
                      help='steps per episode (default: the preset\'s)')
  return parser


def _check_size(width: int, height: int) -> None:
  if width < 16 or height < 16 or width % 16 or height % 16:
    raise UsageError(f'--width and --height must be multiples of 16 (the '
                     f'video codec\'s blocks), got {width}x{height}')


def main(argv: Sequence[str], registry: Any = None) -> int:
  args = _parser().parse_args(list(argv))
  if args.episodes < 1:
    raise UsageError(f'--episodes must be at least 1, got {args.episodes}')
  _check_size(args.width, args.height)
  out = pathlib.Path(args.out)
  if out.suffix != '.mp4':
    raise UsageError(f'--out must end in .mp4, got {out}')
  reason = gl_backend.unavailable()
  if reason:
    raise UsageError(f'cannot render: {reason}')
  _, exp, step, state = evaluate.load_acting(pathlib.Path(args.run_dir),
                                             args.checkpoint, args.seed_index,
                                             'video', registry)
  import jax  # pylint: disable=import-outside-toplevel
  summary = video.render_video(
      exp.acting, state, out, jax.random.PRNGKey(args.key), args.episodes,
      args.task_from, args.deterministic, args.width, args.height,
      args.stride, args.horizon or None)
  for k, row in enumerate(summary['episodes']):
    print(f'episode {k + 1}: return {row["return"]:.3f}, '
          f'{"success" if row["success"] else "no success"}, '
          f'{row["steps"]} steps')
  print(f'wrote {out} ({summary["frames"]} frames at {summary["fps"]:.1f} '
        f'fps, checkpoint {step}) and {out.with_suffix(".png")}')
  sys.stdout.flush()
  return 0
