#!/usr/bin/env bash
# Data-parallel training throughput: `cofs train` with 1 and with 2 processes on this
# machine (c10d Gloo over loopback, one torch thread each, the same global batch), back
# to back on the same data; prints samples/s of each (median over the log rows after the
# first) and the scaling efficiency = (samples/s with 2) / (2 x samples/s with 1).
#
#   bench/dist_scaling.sh [--cofs build/cofs] [--config configs/embedded.yaml]
#                         [--room bedroom] [--steps 60] [--batch 32]
set -euo pipefail
cd "$(dirname "$0")/.."
cofs=build/cofs config=configs/embedded.yaml room=bedroom steps=60 batch=32
while [ $# -gt 0 ]; do
  case "$1" in
    --cofs) cofs=$2; shift 2 ;;
    --config) config=$2; shift 2 ;;
    --room) room=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;;
    --batch) batch=$2; shift 2 ;;
    -h|--help) sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "dist_scaling: unknown option $1" >&2; exit 2 ;;
  esac
done
[ -x "$cofs" ] || { echo "dist_scaling: $cofs not built" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$cofs" --threads 1 synth --room-type "$room" --rooms 1024 --seed 5 --out "$tmp/data" >/dev/null 2>&1
common=(--config "$config" --data "$tmp/data" --max-steps "$steps" --set training.batch_size="$batch"
        --set training.log_every=10 --set validation.every_steps=100000 --set validation.sample_rooms=0)
median_rate() {
  /usr/bin/python3 - "$1" <<'PY'
import json, sys
rates = [json.loads(l)["samples_per_s"] for l in open(sys.argv[1]) if "samples_per_s" in l]
rates = sorted(rates[1:] or rates)
print(f"{rates[len(rates) // 2]:.2f}")
PY
}
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 "$cofs" --threads 1 train "${common[@]}" --out "$tmp/one" >"$tmp/one.log" 2>&1
one=$(median_rate "$tmp/one/train_log.jsonl")
scripts/launch_local.sh 2 --port $((20000 + $$ % 20000)) -- "$cofs" --threads 1 train "${common[@]}" --out "$tmp/two" \
  >"$tmp/two.log" 2>&1
two=$(median_rate "$tmp/two/train_log.jsonl")
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
/usr/bin/python3 - "$one" "$two" "$config" "$room" "$batch" <<'PY'
import sys
one, two = float(sys.argv[1]), float(sys.argv[2])
print(f"| processes | samples/s ({sys.argv[3]}, {sys.argv[4]}, global batch {sys.argv[5]}, 1 thread each) |")
print("|---|---|")
print(f"| 1 | {one:.1f} |")
print(f"| 2 | {two:.1f} |")
print(f"speed-up {two / one:.2f}x, scaling efficiency {two / (2 * one):.0%}")
PY
