#!/usr/bin/env bash
# Thesis runs side by side on one device machine within a time budget; every
# run folder comes back as OUT_DIR/runs_metrics.tgz, without checkpoints,
# and with them as OUT_DIR/runs.tgz when KEEP_CHECKPOINTS=1. A run still
# going at the deadline gets SIGTERM, which the launcher turns into a
# checkpointed stop, so its metrics and plots so far are kept. Usage:
#   bash train/run_gpu_sweep.sh OUT_DIR SECONDS 'PRESET [--FIELD VALUE ...]' ...
# RESUME=1 instead continues every run folder already in /tmp/gpu_runs (on a
# still-warm machine, or after unpacking a KEEP_CHECKPOINTS=1 tarball there):
#   RESUME=1 bash train/run_gpu_sweep.sh OUT_DIR SECONDS
# FROM=TGZ unpacks such a tarball (carried to a fresh machine) and resumes:
#   FROM=gpu_carry/runs.tgz bash train/run_gpu_sweep.sh OUT_DIR SECONDS
# Specs given with RESUME or FROM start beside the resumed runs.
set -uo pipefail
shopt -s nullglob
out=${1:?out dir}; budget=${2:?seconds}; shift 2
export MJX_SCALES_JAX_CACHE=${MJX_SCALES_JAX_CACHE:-/tmp/mjx_scales_cache}
export XLA_PYTHON_CLIENT_PREALLOCATE=false PYTHONUNBUFFERED=1
runs=/tmp/gpu_runs
mkdir -p "$runs" "$out"
if [ -n "${FROM:-}" ]; then
  tar xzf "$FROM" -C /tmp || { echo "cannot unpack $FROM" >&2; exit 2; }
  RESUME=1 KEEP_CHECKPOINTS=1
fi
if [ "${RESUME:-0}" = 1 ]; then
  for dir in "$runs"/*/; do
    dir=${dir%/}
    timeout -s TERM -k 60 "$budget" python -m train --resume "$dir" \
      --log-every 5 >> "$dir.log" 2>&1 &
  done
fi
# numbered after the folders already there, so a new run never reuses one
i=$(find "$runs" -mindepth 1 -maxdepth 1 -type d | wc -l)
for spec in "$@"; do
  i=$((i + 1))
  name=${spec%% *}
  # shellcheck disable=SC2086  # spec is a word list on purpose
  timeout -s TERM -k 60 "$budget" python -m train $spec --log-every 5 \
    --run-dir "$runs/${i}_${name}" > "$runs/${i}_${name}.log" 2>&1 &
done
wait
for log in "$runs"/*.log; do echo "== $log"; grep -v -i warp "$log" | tail -3; done
tar czf "$out/runs_metrics.tgz" --exclude=checkpoints -C /tmp gpu_runs
if [ "${KEEP_CHECKPOINTS:-0}" = 1 ]; then
  tar czf "$out/runs.tgz" -C /tmp gpu_runs
  # The device returns files of at most 16 MiB: a bigger tarball stays behind,
  # and runs_metrics.tgz (no checkpoints) still comes back.
  size=$(stat -c %s "$out/runs.tgz")
  if [ "$size" -gt $((16 * 1024 * 1024)) ]; then
    echo "runs.tgz is $((size >> 20)) MiB, over the 16 MiB a file may come" \
      "back with; runs_metrics.tgz holds the metrics"
  fi
fi
