#!/usr/bin/env bash
# The convergence runs of the three learned baselines, resumable end to end: makes (or finishes) the full
# val and train-mix, verifies both against the pinned release, then trains each *-mix-full config on the
# whole train-mix, selected on full val, continuing a run that RUNS_DIR already holds (--resume).
#
# Usage: baselines/convergence.sh DATA_DIR RUNS_DIR [CONFIG_STEM ...]
#   default stems, shortest run first so that finished baselines land early:
#   flownet-s-small-diff-mix-full diff-unet-small-outcome-mix-full raft-small-diff-mix-full
# env: SCOD_BENCH (the command, default scod-bench), WORKERS (generation processes, default 2)
# Run it again after a stop: every step continues where it was.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:?usage: baselines/convergence.sh DATA_DIR RUNS_DIR [CONFIG_STEM ...]}
RUNS=${2:?usage: baselines/convergence.sh DATA_DIR RUNS_DIR [CONFIG_STEM ...]}
shift 2
STEMS=("$@")
[ ${#STEMS[@]} -gt 0 ] || STEMS=(flownet-s-small-diff-mix-full diff-unet-small-outcome-mix-full raft-small-diff-mix-full)
SB=${SCOD_BENCH:-scod-bench}

for stem in "${STEMS[@]}"; do
  [ -f "baselines/configs/$stem.json" ] || { echo "convergence.sh: no baselines/configs/$stem.json" >&2; exit 2; }
done
for split in val train-mix; do
  $SB generate --split "$split" --size full --workers "${WORKERS:-2}" --out "$DATA/full/$split"
  $SB verify "$DATA/full/$split"
done
for stem in "${STEMS[@]}"; do
  resume=()
  [ -f "$RUNS/$stem/run.json" ] && resume=(--resume)
  $SB train --config "baselines/configs/$stem.json" --data "$DATA/full/train-mix" --val "$DATA/full/val" \
    --out "$RUNS/$stem" "${resume[@]}"
done
