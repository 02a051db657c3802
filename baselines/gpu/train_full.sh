#!/usr/bin/env bash
# Train full-width RAFT-mask on one CUDA GPU (about 8 minutes on an H100-class card with the defaults),
# report training samples/s next to the CPU's (a few CPU steps measured in the same run) and score the
# model on a test split.
#
#   baselines/gpu/train_full.sh TRAIN_DIR TEST_DIR OUT_DIR
#
# TRAIN_DIR: a training split (at most 64 MiB of Parquet, e.g. `scod-bench generate --split train --size 2500`);
# TEST_DIR: a test split to score on; OUT_DIR: created (OUT_DIR/gpu is resumable with RESUME=1).
# Environment: PY (default .venv/bin/python), DEVICE (cuda), STEPS (2000), BATCH (32), CPU_STEPS (3),
# CPU_BATCH (8; at most the training split's tuples).
# Writes OUT_DIR/summary.json: samples/s on the GPU and the CPU, steps, batch, test metrics.
set -euo pipefail

die() { printf 'train_full.sh: error: %s\n' "$*" >&2; exit 2; }
[ $# -eq 3 ] || die "usage: baselines/gpu/train_full.sh TRAIN_DIR TEST_DIR OUT_DIR"
TRAIN="$1"; TEST="$2"; OUT="$3"
PY="${PY:-.venv/bin/python}"; DEVICE="${DEVICE:-cuda}"; STEPS="${STEPS:-2000}"; BATCH="${BATCH:-32}"
CPU_STEPS="${CPU_STEPS:-3}"; CPU_BATCH="${CPU_BATCH:-8}"; RESUME="${RESUME:-0}"
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
CONFIG="$HERE/raft-full-gpu.json"

[ -f "$TRAIN/manifest.json" ] || die "$TRAIN is not a split directory (no manifest.json); make one with scod-bench generate"
[ -f "$TEST/manifest.json" ] || die "$TEST is not a split directory (no manifest.json); make one with scod-bench generate"
bytes="$(du -sb "$TRAIN/data" | cut -f1)"
[ "$bytes" -le $((64 * 1024 * 1024)) ] || die "$TRAIN/data holds $bytes bytes; use a training subset of at most 64 MiB (--size 2500)"
"$PY" -c "import torch, sys; sys.exit(0 if '$DEVICE' == 'cpu' or torch.cuda.is_available() else 1)" \
  || die "DEVICE=$DEVICE but torch sees no CUDA device; install a CUDA build of torch or set DEVICE=cpu"
mkdir -p "$OUT"

run_train() {  # run_train DEVICE STEPS BATCH DIR [--resume]
  "$PY" -m scod_bench.cli train --model raft --data "$TRAIN" --config "$CONFIG" --device "$1" \
    --steps "$2" --batch-size "$3" --out "$4" --quiet "${@:5}"
}
samples_per_s() { "$PY" -c "import json,sys; r=[json.loads(l) for l in open(sys.argv[1]) if 'samples_per_s' in l]; print(r[-1]['samples_per_s'])" "$1/metrics.jsonl"; }

rm -rf "$OUT/cpu-ref"
echo "[train_full] CPU reference: $CPU_STEPS steps of batch $CPU_BATCH"
run_train cpu "$CPU_STEPS" "$CPU_BATCH" "$OUT/cpu-ref"
cpu_rate="$(samples_per_s "$OUT/cpu-ref")"

echo "[train_full] $DEVICE: $STEPS steps of batch $BATCH"
extra=(); [ "$RESUME" = 1 ] && extra=(--resume)
start=$(date +%s)
run_train "$DEVICE" "$STEPS" "$BATCH" "$OUT/gpu" "${extra[@]}"
wall=$(( $(date +%s) - start ))
gpu_rate="$(samples_per_s "$OUT/gpu")"

echo "[train_full] scoring on $TEST"
"$PY" -m scod_bench.cli predict --checkpoint "$OUT/gpu/model.pt" --data "$TEST" --out "$OUT/test.jsonl" \
  --device "$DEVICE" --swap --batch-size 64 --quiet
"$PY" -m scod_bench.cli evaluate "$OUT/test.jsonl" --data "$TEST" --json "$OUT/test-report.json" > "$OUT/test-report.txt"

"$PY" - "$OUT" "$DEVICE" "$STEPS" "$BATCH" "$cpu_rate" "$gpu_rate" "$wall" <<'PY'
import json, sys
from pathlib import Path
out, device, steps, batch, cpu, gpu, wall = sys.argv[1:]
report = json.loads((Path(out) / "test-report.json").read_text())
metrics = {k: report["metrics"][k]["value"] for k in ("movable_iou", "immovable_accuracy", "free_space_accuracy")}
summary = {"device": device, "steps": int(steps), "batch": int(batch), "train_wall_s": int(wall),
           "samples_per_s": float(gpu), "cpu_samples_per_s": float(cpu), "speedup": float(gpu) / float(cpu),
           "test": report["dataset"], "metrics": metrics}
(Path(out) / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
print(json.dumps(summary, indent=1))
PY
