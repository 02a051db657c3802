"""Markdown results table from evaluator reports (``scod-bench evaluate --json``).

Usage: python baselines/results.py REPORT.json [REPORT.json ...]

One row per report: method (from the file name ``<method>--<label>.report.json``),
split and size, the three headline metrics with 95 % CIs, n per class.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scod_bench.evaluation.leaderboard import format_metric  # noqa: E402


def main(paths: list[str]) -> int:
    print("| method | split (tuples) | movable IoU | immovable acc. | free-space acc. | swap consistency |")
    print("|---|---|---|---|---|---|")
    for p in paths:
        r = json.loads(Path(p).read_text())
        method = Path(p).name.split("--")[0]
        d, m = r["dataset"], r["metrics"]
        swap = format_metric(m["swap_mask_consistency"], False) if "swap_mask_consistency" in m else "–"
        print(f"| {method} | {d['split']} ({d['size']}) | {format_metric(m['movable_iou'], False)} | "
              f"{format_metric(m['immovable_accuracy'], True)} | {format_metric(m['free_space_accuracy'], True)} | {swap} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
