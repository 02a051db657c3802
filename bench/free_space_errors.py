"""Where a mask predictor's errors on *identical* (free-space) tuples lie.

Usage: python bench/free_space_errors.py SPLIT_DIR PREDICTIONS.jsonl [PREDICTIONS.jsonl ...] [--json OUT]

A free-space tuple's two images are not pixel-identical: the arm's reaction
pushes the mobile base a little, differently in the two orders (median 0.5 mm
and 1.5 mrad on v1 mini val), so edges across the whole view flicker by about a
pixel (``bench/identical_residual.py``). The evaluator reads a tuple as *identical* only when the
predicted masks cover under ``OutcomeRule.identical_below`` of the image, so a
model that marks that flicker as a moved object loses the tuple.

For each predictions file, over the split's identical tuples: how many come out
empty, how many are read as *identical* by the evaluator's rule, the size of the
non-empty predictions (union of the two masks, px: median, 90th percentile), and
which share of those predicted pixels lies on or within 3 px of where the two
input images differ (max-channel |obs1 - obs2| > 0.02, RGB in [0, 1]).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scod_bench.data.torch_dataset import SCODDataset  # noqa: E402
from scod_bench.evaluation.metrics import IDENTICAL, OutcomeRule  # noqa: E402
from scod_bench.evaluation.predictions import PredictionReader  # noqa: E402

DIFF_THRESHOLD = 0.02
"""Max-channel |obs1 - obs2| above which a pixel counts as changed (RGB in [0, 1])."""
NEAR_PX = 3
"""Predicted pixels within this distance (px, square neighbourhood) of a changed pixel count as near it."""


def changed_regions(split_dir: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per identical tuple id: (changed, near) H x W bool masks of the input difference."""
    ds = SCODDataset(split_dir)
    kernel = np.ones((2 * NEAR_PX + 1, 2 * NEAR_PX + 1), np.uint8)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for i in np.flatnonzero(ds.outcomes == IDENTICAL):
        item = ds[int(i)]
        changed = ((item["obs1"] - item["obs2"]).abs().amax(0).numpy() > DIFF_THRESHOLD)
        out[item["id"]] = (changed, cv2.dilate(changed.astype(np.uint8), kernel).astype(bool))
    return out


def summarize(pred_path: Path, regions: dict[str, tuple[np.ndarray, np.ndarray]],
              shape: tuple[int, int]) -> dict[str, float | int | None]:
    """Statistics of one predictions file's masks on the identical tuples (see the module docstring)."""
    rule = OutcomeRule()
    sizes, inside, near, identical = [], 0, 0, 0
    pixels = shape[0] * shape[1]
    for p in PredictionReader(pred_path, shape):
        if p.id not in regions:
            continue
        union = p.pair.mask1 | p.pair.mask2
        cov = (p.pair.mask1.sum() / pixels, p.pair.mask2.sum() / pixels)
        identical += rule.classify(*cov) == IDENTICAL
        sizes.append(int(union.sum()))
        changed, close = regions[p.id]
        inside += int((union & changed).sum())
        near += int((union & close).sum())
    sizes_a = np.array(sizes)
    nonempty = sizes_a[sizes_a > 0]
    total = int(nonempty.sum())
    return {"identical_tuples": len(sizes), "empty": int((sizes_a == 0).sum()), "read_identical": identical,
            "nonempty_px_median": float(np.median(nonempty)) if total else None,
            "nonempty_px_p90": float(np.percentile(nonempty, 90)) if total else None,
            "share_on_changed": inside / total if total else None,
            "share_within_3px_of_changed": near / total if total else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("split_dir", type=Path, help="split directory (data/*.parquet, manifest.json)")
    ap.add_argument("predictions", type=Path, nargs="+", help="predictions JSONL files on that split")
    ap.add_argument("--json", type=Path, help="also write the numbers here")
    args = ap.parse_args(argv)
    regions = changed_regions(args.split_dir)
    if not regions:
        print(f"error: {args.split_dir} has no identical tuples", file=sys.stderr)
        return 2
    shape = next(iter(regions.values()))[0].shape
    rows = {}
    print("predictions | identical tuples | empty | read identical | non-empty px median / p90 | on changed | within 3 px")
    for path in args.predictions:
        r = rows[path.name] = summarize(path, regions, shape)

        def pct(v):
            return "-" if v is None else f"{100 * v:.1f} %"

        px = "-" if r["nonempty_px_median"] is None else f"{r['nonempty_px_median']:.0f} / {r['nonempty_px_p90']:.0f}"
        print(f"{path.name} | {r['identical_tuples']} | {r['empty']} | {r['read_identical']} | {px} | "
              f"{pct(r['share_on_changed'])} | {pct(r['share_within_3px_of_changed'])}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
