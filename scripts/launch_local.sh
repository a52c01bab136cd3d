#!/usr/bin/env bash
# Starts N cooperating `cofs train` processes on this machine (data-parallel training on
# c10d Gloo over loopback), the way torchrun would: RANK, WORLD_SIZE, LOCAL_RANK,
# MASTER_ADDR, MASTER_PORT set per process, one torch thread each. Rank 0's output goes
# to the terminal, the others' to OUT/rank<R>.log. Ctrl-C stops all of them at the same
# step with a checkpoint (resume with --resume, with any N).
#
#   scripts/launch_local.sh N [--port P] -- build/cofs --threads 1 train --config ... --out OUT ...
set -euo pipefail
if [[ $# -lt 3 ]]; then
  echo "usage: $0 N [--port P] -- COMMAND..." >&2
  exit 2
fi
n=$1
shift
port=29500
if [[ ${1:-} == --port ]]; then
  port=$2
  shift 2
fi
if [[ ${1:-} != -- ]]; then
  echo "$0: expected -- before the command" >&2
  exit 2
fi
shift
if ! [[ $n =~ ^[1-9][0-9]*$ ]]; then
  echo "$0: N must be a positive integer, got '$n'" >&2
  exit 2
fi
# The run folder, for the other ranks' logs: the value after --out.
out=.
args=("$@")
for ((i = 0; i < ${#args[@]} - 1; i++)); do
  [[ ${args[i]} == --out ]] && out=${args[i + 1]}
done
mkdir -p "$out"
pids=()
trap 'kill -INT "${pids[@]}" 2>/dev/null || true' INT TERM
for ((r = 1; r < n; r++)); do
  RANK=$r WORLD_SIZE=$n LOCAL_RANK=$r MASTER_ADDR=127.0.0.1 MASTER_PORT=$port OMP_NUM_THREADS=1 \
    OPENBLAS_NUM_THREADS=1 "$@" >"$out/rank$r.log" 2>&1 &
  pids+=($!)
done
RANK=0 WORLD_SIZE=$n LOCAL_RANK=0 MASTER_ADDR=127.0.0.1 MASTER_PORT=$port OMP_NUM_THREADS=1 \
  OPENBLAS_NUM_THREADS=1 "$@" &
pids+=($!)
rc=0
for p in "${pids[@]}"; do
  wait "$p" || rc=$?
done
exit $rc
