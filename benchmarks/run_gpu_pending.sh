#!/usr/bin/env bash
# Every GPU measurement that issues 3 and 4 still lack, in one device call
# (benchmarks/RESULTS.md, "Not measured on a GPU yet"): the benchmarks
# first, each alone on the GPU and time-boxed, then training runs side by
# side until the deadline (train/run_gpu_sweep.sh;
# their run folders, with the last checkpoint, come back as OUT/runs.tgz).
# Usage: bash benchmarks/run_gpu_pending.sh OUT_DIR SECONDS [all|bench|train] [SPEC ...]
# (600 fits both benchmarks; with `all`, training starts only with time
# left over; `train` skips the benchmarks; SPECs, each 'PRESET [--FIELD V]',
# replace the default Ant U-maze pair)
set -uo pipefail
out=${1:?out dir}; budget=${2:?seconds}; mode=${3:-all}
shift $(($# < 3 ? $# : 3))
case $mode in all|bench|train) ;; *) echo "mode: all, bench or train" >&2; exit 2;; esac
export MJX_SCALES_JAX_CACHE=${MJX_SCALES_JAX_CACHE:-/tmp/mjx_scales_cache}
export XLA_PYTHON_CLIENT_PREALLOCATE=false PYTHONUNBUFFERED=1
mkdir -p "$out"
log=$out/bench.log
nvidia-smi -L | tee "$log"

boxed() {  # boxed SECONDS COMMAND...: a benchmark that may not outlive SECONDS
  # (scaled down when the whole budget is under the 440 s the boxes sum to)
  local limit=$1; shift
  [ "$budget" -lt 440 ] && limit=$((limit * budget / 440))
  echo "== $*" >> "$log"
  timeout -s TERM "$limit" "$@" 2>&1 | grep -v -i warp >> "$log"
}

# On a cold H100 (session 7) 130 s boxes were too short for the Ant and arm
# compiles, and on an H200 80 s was too short for control_cost's three Ant
# programs (session 12); the key's outer iteration took about 230 s cold
# there. Every other benchmark of issues 3 and 4 is in benchmarks/RESULTS.md.
if [ "$mode" != train ]; then
boxed 240 python benchmarks/outer_iteration.py brownian_ring --repeats 2 \
  --json "$out/outer_brownian_ring.json"
boxed 200 python benchmarks/control_cost.py --task ant_u_maze --batch 1000 \
  --steps 100 --json "$out/control_cost.json"
echo "== benchmarks done at ${SECONDS} s" >> "$log"
fi

# Training with the time left: by default the Ant U-maze pair of Fig. 3.2b,
# one seed each (3 seeds each took about 34 s per outer iteration side by
# side on an H200, 2.8 hours for 300). Their last checkpoints come back in
# OUT/runs.tgz; carried to a later call as gpu_carry/runs.tgz, they continue
# (FROM) instead of starting again. They checkpoint every 5 iterations: a
# run that outlives SIGTERM's grace (an iteration in flight) is killed and
# loses what came after its last checkpoint. A tarball over the device's
# return limit does not come back: on a still-warm machine, `RESUME=1 bash
# train/run_gpu_sweep.sh OUT SECONDS` finishes the runs and returns them
# without checkpoints.
left=$((budget - SECONDS - 40))
if [ "$mode" != bench ] && [ "$left" -gt 60 ]; then
  specs=("$@")
  keep='--keep-checkpoints 1 --checkpoint-every 5'
  if [ ${#specs[@]} -eq 0 ] && [ ! -f gpu_carry/runs.tgz ]; then
    specs=('goalgan_ant_maze' 'uniform_ant_maze')
  fi
  [ ${#specs[@]} -gt 0 ] && specs=("${specs[@]/%/ $keep}")
  if [ -f gpu_carry/runs.tgz ]; then
    FROM=gpu_carry/runs.tgz bash train/run_gpu_sweep.sh "$out" "$left" "${specs[@]}"
  else
    KEEP_CHECKPOINTS=1 bash train/run_gpu_sweep.sh "$out" "$left" "${specs[@]}"
  fi
fi
cat "$log"
