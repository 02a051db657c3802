"""Which *moved* tuples a mask predictor misses, by how far their objects moved.

Usage: python bench/moved_misses.py SPLIT_DIR PREDICTIONS.jsonl [PREDICTIONS.jsonl ...] [--json OUT]

A moved tuple's visible change shrinks with its move: a 1 cm push leaves a ring of a few dozen
changed pixels that a model can read as base drift (free space). For each predictions file, the
split's moved tuples are binned by their largest object displacement (the labeller's
``diagnostics``, m) and each bin gets: its tuples, the share the evaluator reads as *identical*, as
*different*, and the mean pair IoU (the movable-IoU term of those tuples; an outcome miss scores 0).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scod_bench.evaluation.evaluate import GroundTruth, evaluate_with_scores, load_ground_truth  # noqa: E402
from scod_bench.evaluation.metrics import DIFFERENT, IDENTICAL, MOVED  # noqa: E402

BIN_EDGES_M = (0.0, 0.015, 0.02, 0.03, 0.05, 0.10, float("inf"))
"""Largest-displacement bins (m): [0, 1.5 cm), [1.5, 2), [2, 3), [3, 5), [5, 10), >= 10 cm."""


def largest_move(diagnostics: dict) -> float:
    """Largest displacement (m) among a moved tuple's moved objects (its labeller ``diagnostics``)."""
    return max((diagnostics["objects"][n]["displacement_m"] for n in diagnostics.get("moved_objects", [])), default=0.0)


def largest_moves(split_dir: Path) -> dict[str, float]:
    """Tuple id -> largest displacement (m) of its moved objects, for every moved tuple of the split."""
    import pyarrow.parquet as pq

    out = {}
    for shard in sorted((split_dir / "data").glob("*.parquet")):
        for r in pq.read_table(shard, columns=["id", "outcome", "diagnostics"]).to_pylist():
            if r["outcome"] == MOVED:
                out[r["id"]] = largest_move(json.loads(r["diagnostics"]))
    return out


def _bin_name(lo: float, hi: float) -> str:
    return f">= {100 * lo:g} cm" if hi == float("inf") else f"{100 * lo:g}-{100 * hi:g} cm"


def misses(pred_path: Path, data: Path | GroundTruth, moves: dict[str, float]) -> list[dict]:
    """One row per displacement bin: tuples, share read identical / different, mean pair IoU (None if empty).
    ``data``: the split directory, or its ground truth already loaded (several predictions files)."""
    _, scores = evaluate_with_scores(pred_path, data)
    index = {t: i for i, t in enumerate(scores.ids)}
    ids = [t for t in moves if t in index]
    disp = np.array([moves[t] for t in ids])
    pred = scores.pred[[index[t] for t in ids]]
    iou = scores.pair_iou[[index[t] for t in ids]]
    rows = []
    for lo, hi in zip(BIN_EDGES_M[:-1], BIN_EDGES_M[1:]):
        m = (disp >= lo) & (disp < hi)
        n = int(m.sum())
        rows.append({"largest_move": _bin_name(lo, hi), "tuples": n,
                     "read_identical": round(float((pred[m] == IDENTICAL).mean()), 4) if n else None,
                     "read_different": round(float((pred[m] == DIFFERENT).mean()), 4) if n else None,
                     "mean_pair_iou": round(float(iou[m].mean()), 4) if n else None})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("split", type=Path, help="split directory (manifest.json + data/)")
    ap.add_argument("predictions", nargs="+", type=Path, help="predictions files (JSONL) of that split")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    moves, gt = largest_moves(args.split), load_ground_truth(args.split)
    out = {}
    for p in args.predictions:
        rows = out[str(p)] = misses(p, gt, moves)
        print(f"\n{p.name}\n\n| largest move | tuples | read identical | read different | mean pair IoU |\n|---|---|---|---|---|")
        for r in rows:
            cells = ["–" if r[k] is None else f"{r[k]:g}" for k in ("tuples", "read_identical", "read_different", "mean_pair_iou")]
            print(f"| {r['largest_move']} | " + " | ".join(cells) + " |")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
