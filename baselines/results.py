"""Markdown results table from evaluator reports (``scod-bench evaluate --json``).

Usage: python baselines/results.py REPORT.json [REPORT.json ...]

One row per report: method (from the file name ``<method>--<label>.report.json``),
split and size, the three headline metrics with 95 % CIs, n per class.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def _cell(m: dict, pct: bool) -> str:
    if m["value"] is None:
        return "–"
    if pct:
        return f"{100 * m['value']:.1f} % [{100 * m['ci'][0]:.1f}, {100 * m['ci'][1]:.1f}]"
    return f"{m['value']:.3f} [{m['ci'][0]:.3f}, {m['ci'][1]:.3f}]"


def main(paths: list[str]) -> int:
    print("| method | split (tuples) | movable IoU | immovable acc. | free-space acc. | swap consistency |")
    print("|---|---|---|---|---|---|")
    for p in paths:
        r = json.loads(Path(p).read_text())
        method = Path(p).name.split("--")[0]
        d, m = r["dataset"], r["metrics"]
        swap = _cell(m["swap_mask_consistency"], False) if "swap_mask_consistency" in m else "–"
        print(f"| {method} | {d['split']} ({d['size']}) | {_cell(m['movable_iou'], False)} | "
              f"{_cell(m['immovable_accuracy'], True)} | {_cell(m['free_space_accuracy'], True)} | {swap} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
