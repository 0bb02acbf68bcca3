#!/usr/bin/env bash
# The GPU benchmarks of benchmarks/RESULTS.md.
#
#   bash scripts/gpu_benchmarks.sh throughput OUT_DIR [TASKS] [BATCHES] [UNROLL]
#     env steps/s of training against raw mjx.step, per task and batch:
#     first every program compiles once, one process per (task, batch) in
#     parallel (cold compile times, and JAX's persistent cache is filled),
#     then everything is timed in one process with the GPU to itself.
#   bash scripts/gpu_benchmarks.sh outer OUT_DIR SEEDS PRESET [PRESET ...]
#     seconds per compiled outer iteration of each preset, one process per
#     preset in sequence.
set -uo pipefail
mode=${1:?usage: gpu_benchmarks.sh throughput|outer OUT_DIR ...}
out=${2:?out dir}
shift 2
export XLA_PYTHON_CLIENT_PREALLOCATE=false PYTHONUNBUFFERED=1
mkdir -p "$out"
command -v nvidia-smi > /dev/null && nvidia-smi \
  --query-gpu=name,memory.total,driver_version --format=csv > "$out/gpu.txt" 2>&1

case $mode in
  throughput)
    tasks=${1:-point_2d,ant_u_maze}
    batches=${2:-1024,4096,16384,65536}
    unroll=${3:-64}
    pids=()
    for t in ${tasks//,/ }; do for b in ${batches//,/ }; do
      python benchmarks/throughput.py --tasks "$t" --batch "$b" --compile-only \
        --unroll "$unroll" --json "$out/cold_${t}_${b}.json" \
        > "$out/cold_${t}_${b}.log" 2>&1 &
      pids+=($!)
    done; done
    wait "${pids[@]}"
    python benchmarks/throughput.py --tasks "$tasks" --batch "$batches" \
      --unroll "$unroll" --json "$out/throughput.json" 2>&1 \
      | tee "$out/throughput.log"
    ;;
  outer)
    seeds=${1:?seeds}
    shift
    for p in "$@"; do
      python benchmarks/outer_iteration.py "$p" --seeds "$seeds" --repeats 3 \
        --json "$out/outer_${p}_s${seeds}.json" 2>&1 \
        | tee "$out/outer_${p}_s${seeds}.log"
    done
    ;;
  *) echo "mode: throughput or outer" >&2; exit 2 ;;
esac
