#!/usr/bin/env bash
# Predict (with swapped inputs) and evaluate one trained model on several splits.
# Usage: baselines/score.sh NAME CHECKPOINT OUT_DIR SPLIT_DIR [SPLIT_DIR ...]
# PREDICT_ARGS (default --swap) are passed to predict, e.g. PREDICT_ARGS="--tta flip+swap".
# Writes OUT_DIR/NAME--<size>-<split>.jsonl and .report.json; then
#   python baselines/results.py OUT_DIR/*.report.json   prints the table.
set -euo pipefail
name=$1 ckpt=$2 out=$3
shift 3
bin=${SCOD_BENCH:-scod-bench}
mkdir -p "$out"
for split_dir in "$@"; do
  label=$(python3 -c "import json,sys; m=json.load(open(sys.argv[1])); print(m['size_name'] + '-' + m['split'])" \
          "$split_dir/manifest.json")
  "$bin" predict --checkpoint "$ckpt" --data "$split_dir" --out "$out/$name--$label.jsonl" ${PREDICT_ARGS---swap} --quiet
  "$bin" evaluate "$out/$name--$label.jsonl" --data "$split_dir" --json "$out/$name--$label.report.json" > /dev/null
done
