#!/usr/bin/env bash
# Seconds per compiled outer iteration on the GPU, against raw MJX stepping
# (benchmarks/RESULTS.md, "Outer iterations"). One process per preset, in
# sequence, so each has the GPU to itself.
# Usage: bash benchmarks/run_gpu_outer.sh OUT_DIR SEEDS PRESET [PRESET ...]
set -uo pipefail
out=${1:?out dir}; seeds=${2:?seeds}; shift 2
export MJX_SCALES_JAX_CACHE=${MJX_SCALES_JAX_CACHE:-/tmp/mjx_scales_cache}
export XLA_PYTHON_CLIENT_PREALLOCATE=false PYTHONUNBUFFERED=1
mkdir -p "$out"
for p in "$@"; do
  python benchmarks/outer_iteration.py "$p" --seeds "$seeds" --repeats 3 \
    --json "$out/outer_${p}_s${seeds}.json" 2>&1 | grep -v -i warp \
    | tee "$out/outer_${p}_s${seeds}.log"
done
