"""Ground-truth mask coverage per split: where the evaluator's outcome thresholds must sit.

Usage: python bench/mask_coverage.py ROOT [--json OUT]

ROOT holds split directories (e.g. out/data/v1/mini with test-id/, test-gen/, ...).
For each split prints, per true outcome, the mean coverage of the two masks
(fraction of the image): min, 10th percentile, median, max; and the moved-mask
size in pixels. It also scores the ground truth as predictions (every metric must be 1). ``--json`` writes the same numbers (``tests/data/mask_coverage_v1_mini.json``
is this output for the v1 mini suite, read by the evaluator's threshold test).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import asdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scod_bench.core.tuples import OUTCOMES  # noqa: E402
from scod_bench.evaluation.evaluate import evaluate, load_ground_truth  # noqa: E402
from scod_bench.evaluation.metrics import OutcomeRule  # noqa: E402
from scod_bench.evaluation.predictions import PredictionWriter  # noqa: E402


def split_stats(directory: Path) -> dict:
    gt = load_ground_truth(directory)
    h, w = gt.shape
    cov = np.array([0.5 * (gt.mask(i, 0).mean() + gt.mask(i, 1).mean()) for i in range(len(gt.ids))])
    per = {}
    for c, name in enumerate(OUTCOMES):
        v = cov[gt.truth == c]
        if len(v):
            q = np.quantile(v, [0.0, 0.1, 0.5, 1.0])
            per[name] = {"n": int(len(v)), "min": float(q[0]), "p10": float(q[1]), "median": float(q[2]),
                         "max": float(q[3]), "median_px": float(q[2] * h * w)}
    with tempfile.TemporaryDirectory() as tmp:
        with PredictionWriter(Path(tmp) / "gt.jsonl") as wr:
            for i, tid in enumerate(gt.ids):
                wr.add(tid, gt.mask(i, 0), gt.mask(i, 1), swapped=(gt.mask(i, 1), gt.mask(i, 0)))
        report = evaluate(Path(tmp) / "gt.jsonl", gt)
    gt_scores = {k: m["value"] for k, m in report["metrics"].items()}
    return {"split": gt.manifest["split"], "size": len(gt.ids), "resolution": [h, w], "coverage": per,
            "ground_truth_as_predictions": gt_scores}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    dirs = sorted(p.parent for p in args.root.glob("*/manifest.json"))
    if not dirs:
        print(f"no split directories under {args.root}", file=sys.stderr)
        return 1
    rule = OutcomeRule()
    stats = [split_stats(d) for d in dirs]
    print(f"outcome rule: identical below {rule.identical_below}, different above {rule.different_above}")
    print(f"{'split':<16}{'outcome':<11}{'n':>5}{'min':>9}{'p10':>9}{'median':>9}{'max':>9}{'median px':>11}")
    for s in stats:
        for name, v in s["coverage"].items():
            print(f"{s['split']:<16}{name:<11}{v['n']:>5}{v['min']:>9.4f}{v['p10']:>9.4f}{v['median']:>9.4f}"
                  f"{v['max']:>9.4f}{v['median_px']:>11.0f}")
    for s in stats:
        worst = min(s["ground_truth_as_predictions"].values())
        print(f"{s['split']}: ground truth scored as predictions, lowest metric = {worst}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rule": asdict(rule),
                                         "splits": stats}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
