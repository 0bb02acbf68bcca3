#!/usr/bin/env bash
# Training runs side by side on one GPU within a time budget.
#
#   bash scripts/gpu_sweep.sh OUT_DIR SECONDS 'PRESET [--FIELD VALUE ...]' ...
#
# Each spec trains into OUT_DIR/<spec as a folder name>, with its log beside
# it. SEEDS=N adds `--seeds N` to every spec that does not give its own. A
# run still going after SECONDS gets SIGTERM, which the launcher turns into
# a checkpointed stop, so its metrics and plots so far are kept. Running the
# same command again resumes every run folder that has a checkpoint (raise
# `--iterations` in a spec to extend a finished run) and starts the others.
set -uo pipefail
out=${1:?usage: gpu_sweep.sh OUT_DIR SECONDS SPEC ...}
budget=${2:?seconds}
shift 2
[ $# -gt 0 ] || { echo "no run specs given" >&2; exit 2; }
export XLA_PYTHON_CLIENT_PREALLOCATE=false PYTHONUNBUFFERED=1
mkdir -p "$out"
command -v nvidia-smi > /dev/null && nvidia-smi -L > "$out/gpu.txt" 2>&1

pids=()
for spec in "$@"; do
  # shellcheck disable=SC2206  # a spec is a word list on purpose
  args=($spec)
  if [ -n "${SEEDS:-}" ] && [[ " $spec " != *" --seeds "* ]]; then
    args+=(--seeds "$SEEDS")
  fi
  name=$(printf '%s' "${args[*]}" | sed 's/ --/_/g' | tr -c 'A-Za-z0-9_.-' '_')
  dir=$out/$name
  if [ -d "$dir/checkpoints" ] && [ -n "$(ls -A "$dir/checkpoints")" ]; then
    # Only launcher flags may change on a resume; --iterations extends.
    extra=()
    for ((k = 0; k < ${#args[@]}; k++)); do
      [ "${args[k]}" = --iterations ] && extra=(--iterations "${args[k + 1]}")
    done
    cmd=(python -m train --resume "$dir" "${extra[@]}")
  else
    rm -rf "$dir"
    cmd=(python -m train "${args[@]}" --run-dir "$dir")
  fi
  [[ " $spec " == *" --log-every "* ]] || cmd+=(--log-every 5)
  echo "== ${cmd[*]}" >> "$dir.log"
  timeout -s TERM -k 60 "$budget" "${cmd[@]}" >> "$dir.log" 2>&1 &
  pids+=($!)
done
# 124: stopped at the deadline, resumable; anything else is a failure.
status=0
for pid in "${pids[@]}"; do
  wait "$pid"; rc=$?
  [ "$rc" -eq 0 ] || [ "$rc" -eq 124 ] || status=1
done
for log in "$out"/*.log; do echo "== $log"; tail -n 3 "$log"; done
exit $status
