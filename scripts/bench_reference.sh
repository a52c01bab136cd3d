#!/usr/bin/env bash
# cofs against the plain PyTorch reference (tests/reference/cofs_reference.py), back to
# back on the same machine and thread count: `cofs bench` (paper configuration, random
# weights, bedroom k objects, batch 1, every refresh mode with and without the decoder
# cache, a training step at a fixed k), then the reference on the very network cofs timed
# (its config is read from cofs's JSON): the exact sampler (the whole prefix recomputed
# every token, the floor feature once per layout, and naively at every step), the object /
# once refresh modes, and the same training step (forward, backward, clipping, AdamW).
# Prints one table: cofs ms, reference ms and their ratio per sampling mode, and training
# samples/s. Timings on a loaded machine are upper bounds; the ratios, measured in the
# same run, are what to read. Needs /usr/bin/python3 with python3-torch (scripts/setup.sh).
#
# cofs's training step runs once per entry of --train-workers (its rows split over that many
# threads, training.workers; default 1 and, with 2 threads or more, the thread count too).
#
# Usage: scripts/bench_reference.sh [--cofs build/cofs] [--threads 1] [--k 8] [--repeats 5]
#                                   [--train-batch 32] [--train-steps 3] [--train-workers 1,2]
#                                   [--out DIR]
set -euo pipefail
cd "$(dirname "$0")/.."

cofs=build/cofs threads=1 k=8 repeats=5 train_batch=32 train_steps=3 train_workers="" out=""
while [ $# -gt 0 ]; do
  case "$1" in
    --cofs) cofs=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --k) k=$2; shift 2 ;;
    --repeats) repeats=$2; shift 2 ;;
    --train-batch) train_batch=$2; shift 2 ;;
    --train-steps) train_steps=$2; shift 2 ;;
    --train-workers) train_workers=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    -h|--help) sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "bench_reference: unknown option $1" >&2; exit 2 ;;
  esac
done
[ -x "$cofs" ] || { echo "bench_reference: $cofs not built (scripts/setup.sh)" >&2; exit 2; }
/usr/bin/python3 -c 'import torch' 2>/dev/null || {
  echo "bench_reference: /usr/bin/python3 has no torch (apt-get install python3-torch)" >&2; exit 2; }
if [ -z "$out" ]; then out=$(mktemp -d); fi
if [ -z "$train_workers" ]; then
  if [ "$threads" -gt 1 ]; then train_workers="1,$threads"; else train_workers=1; fi
fi
mkdir -p "$out"

export OMP_NUM_THREADS=$threads OPENBLAS_NUM_THREADS=1
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
echo "bench_reference: cofs bench ($cofs, $threads thread(s)) ..." >&2
"$cofs" --threads "$threads" bench --rooms "bedroom:$k" --batch 0 --repeats "$repeats" --compare \
  --train-batch "$train_batch" --train-k "$k" --train-steps "$train_steps" \
  --train-workers "$train_workers" --json "$out/cofs.json" >"$out/cofs.txt" 2>"$out/cofs.log"
echo "bench_reference: reference ..." >&2
# Both get one OpenBLAS thread (torch's threads are the budget): with 2 torch and 2
# OpenBLAS threads the reference's exact sampler took 5069 ms instead of 1285 ms at one
# thread (2026-12-16, the two pools spinning against each other on 2 cores).
/usr/bin/python3 tests/reference/cofs_reference.py bench --config "$out/cofs.json" --threads "$threads" \
  --k "$k" --repeats "$repeats" --train-batch "$train_batch" --train-steps "$train_steps" \
  --json "$out/reference.json" 2>"$out/reference.log"
load_after=$(cut -d' ' -f1-3 /proc/loadavg)

/usr/bin/python3 - "$out/cofs.json" "$out/reference.json" "$load_before" "$load_after" <<'EOF'
import json, sys
cofs, ref = (json.load(open(p)) for p in sys.argv[1:3])
model = cofs["model"][0]
same = model["config"] == ref["config"] and model["parameters"] == ref["parameters"]
print(f"cofs vs plain PyTorch reference: bedroom, paper network ({model['parameters']} parameters, random "
      f"weights), k = {ref['k']}, batch 1, {cofs['runtime']['torch_threads']} torch thread(s) each; "
      f"same network: {'yes' if same else 'NO'}")
print(f"load average before / after: {sys.argv[3]} / {sys.argv[4]} "
      f"({cofs['runtime']['hardware_threads']} hardware threads)")
r = {s["mode"]: s["ms_per_layout"] for s in ref["sampling"]}
exact = r["token"]
print()
print(f"{'sampling (median)':<26}{'cofs ms':>10}{'ref exact ms':>14}{'cofs/exact':>12}{'ref same mode':>15}{'cofs/same':>11}")
for s in cofs["sampling"]:
    name = f"{s['refresh']}, cache {'on' if s['use_cache'] else 'off'}"
    same_ms = r[s["refresh"]]
    print(f"{name:<26}{s['ms_per_layout']:>10.1f}{exact:>14.1f}{s['ms_per_layout'] / exact:>12.3f}"
          f"{same_ms:>15.1f}{s['ms_per_layout'] / same_ms:>11.3f}")
naive = r["token_naive_floor"]
print(f"{'reference exact, floor every step':<36}{naive:>14.1f} ms ({naive / exact:.2f}x the exact sampler "
      f"with the floor feature once)")
print()
rt = ref["training"][0]
print(f"training step, batch {rt['batch']}, k = {rt['k']} (median of {rt['steps']} steps): "
      f"reference {rt['samples_per_s']:.2f} samples/s ({rt['step_ms']:.0f} ms)")
for ct in cofs["training"]:
    print(f"  cofs, {ct.get('workers', 1)} worker(s): {ct['samples_per_s']:.2f} samples/s ({ct['step_ms']:.0f} ms): "
          f"cofs/reference {ct['samples_per_s'] / rt['samples_per_s']:.3f}")
EOF
echo "bench_reference: raw results in $out" >&2
