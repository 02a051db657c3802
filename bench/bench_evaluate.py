"""Evaluator throughput next to a plain pycocotools loop on the same data.

Usage: python bench/bench_evaluate.py SPLIT_DIR [--tuples N] [--work DIR]

Builds an N-tuple split (default 3000) by repeating the rows of a real split
(e.g. out/data/v1/mini/test-id) under new ids, writes predictions (ground truth
with moved masks dilated by 2 px, plus swapped outputs), then times:

* reference: a plain loop that reads each line, ``json.loads`` it, decodes both
  masks with pycocotools and computes ``pycocotools.mask.iou`` against the
  ground-truth RLEs (held in memory) -- the least any evaluator must do;
* ``scod-bench`` scoring only (``score_predictions``: validation, outcome rule,
  IoU, swap consistency);
* ``evaluate`` end to end (re-hash the split, decode the ground truth, score,
  bootstrap CIs, breakdowns).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scod_bench.data.manifest import sha256_of  # noqa: E402
from scod_bench.evaluation.evaluate import EvalConfig, evaluate, load_ground_truth, score_predictions  # noqa: E402
from scod_bench.evaluation.predictions import PredictionWriter  # noqa: E402
from scod_bench.generation.dataset_writer import parquet_rows  # noqa: E402


def tile_split(src: Path, n: int, out: Path) -> Path:
    """A split directory of n rows: the rows of ``src`` repeated, ids renumbered (schema kept)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    manifest = json.loads((src / "manifest.json").read_text())
    table = pa.concat_tables([pq.read_table(str(src / e["path"])) for e in manifest["files"]])
    reps = table.take(np.arange(n) % table.num_rows)
    prefix = f"{manifest['version']}/{manifest['split']}/"
    reps = reps.set_column(reps.schema.get_field_index("id"), "id", pa.array([f"{prefix}{i:06d}" for i in range(n)]))
    (out / "data").mkdir(parents=True, exist_ok=True)
    path = out / "data" / f"{manifest['split']}-00000-of-00001.parquet"
    pq.write_table(reps, str(path))
    manifest.update(size=n, size_name=str(n), source="bench (tiled)",
                    files=[{"path": str(path.relative_to(out)), "bytes": path.stat().st_size,
                            "sha256": sha256_of(path), "num_rows": parquet_rows(path)}])
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    return out


def write_predictions(gt, path: Path) -> None:
    import cv2

    kernel = np.ones((5, 5), np.uint8)
    with PredictionWriter(path) as w:
        for i, tid in enumerate(gt.ids):
            m1, m2 = gt.mask(i, 0), gt.mask(i, 1)
            if gt.truth[i] == 2:
                m1 = cv2.dilate(m1.astype(np.uint8), kernel) > 0
                m2 = cv2.dilate(m2.astype(np.uint8), kernel) > 0
            w.add(tid, m1, m2, swapped=(m2, m1))


def reference_loop(pred_path: Path, gt_rles: dict[str, list[dict]]) -> float:
    from pycocotools import mask as coco

    total = 0.0
    with open(pred_path) as f:
        for line in f:
            obj = json.loads(line)
            g = gt_rles[obj["id"]]
            for k, key in enumerate(("mask1", "mask2")):
                r = {"size": obj[key]["size"], "counts": obj[key]["counts"].encode("ascii")}
                coco.decode(r)
                total += float(coco.iou([r], [g[k]], [0])[0][0])
    return total


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("split_dir", type=Path)
    ap.add_argument("--tuples", type=int, default=3000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = tile_split(args.split_dir, args.tuples, Path(tmp) / "split")
        gt = load_ground_truth(data)
        preds = Path(tmp) / "preds.jsonl"
        write_predictions(gt, preds)
        from pycocotools import mask as coco

        gt_rles = {tid: [coco.encode(np.asfortranarray(gt.mask(i, j), dtype=np.uint8)) for j in range(2)]
                   for i, tid in enumerate(gt.ids)}
        mb = preds.stat().st_size / 1e6

        t = time.perf_counter()
        reference_loop(preds, gt_rles)
        t_ref = time.perf_counter() - t
        t = time.perf_counter()
        score_predictions(preds, gt, EvalConfig())
        t_score = time.perf_counter() - t
        t = time.perf_counter()
        report = evaluate(preds, data)
        t_eval = time.perf_counter() - t
    n = args.tuples
    print(f"{n} tuples at {gt.shape[0]}x{gt.shape[1]} (rows of {args.split_dir} repeated), predictions with swap")
    print(f"reference loop (json + pycocotools decode + iou, no swap): {n / t_ref:8.0f} tuples/s  ({t_ref:.2f} s)")
    print(f"scod-bench scoring (validate, rule, IoU, swap):           {n / t_score:8.0f} tuples/s  ({t_score:.2f} s)"
          f"  {t_score / t_ref:.2f}x the reference time")
    print(f"scod-bench evaluate end to end (hash, load GT, CIs):      {n / t_eval:8.0f} tuples/s  ({t_eval:.2f} s)")
    print(f"movable IoU of the dilated predictions: {report['metrics']['movable_iou']['value']:.3f}"
          f", predictions file {mb:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
