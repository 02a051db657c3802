"""How far apart the two images of *identical* (free-space) tuples are, per split.

Usage: python bench/identical_residual.py SPLIT_DIR [SPLIT_DIR ...] [--limit N] [--json OUT]

An SC-experiment's free-space tuple shows two renders from base poses a fraction of a
millimetre and a few milliradians apart (the drift of the two orders), so edges flicker; a
procedural identical tuple without a base drift shows one frame twice. For the identical
tuples among the first ``--limit`` tuples of each split: the share with any changed pixel and
the median / 90th percentile of changed pixels per tuple, at two thresholds of the max-channel
|obs1 - obs2| (RGB in [0, 1]); and, where the split records them, the base drift's median
position (mm) and yaw (mrad) from the labeller's diagnostics.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from scod_bench.data.torch_dataset import SCODDataset  # noqa: E402
from split_table import print_split_table  # noqa: E402

from scod_bench.evaluation.metrics import IDENTICAL  # noqa: E402

THRESHOLDS = (0.02, 0.08)
"""Max-channel |obs1 - obs2| above which a pixel counts as changed (RGB in [0, 1])."""


def _drift(split_dir: Path, limit: int) -> tuple[list[float], list[float]]:
    """Labeller's base_pos_diff (m) and base_yaw_diff (rad) of the identical tuples, where recorded."""
    import pyarrow.parquet as pq

    rows = [r for shard in sorted((split_dir / "data").glob("*.parquet"))
            for r in pq.read_table(shard, columns=["outcome", "diagnostics"]).to_pylist()][:limit]
    diags = [json.loads(r["diagnostics"]) for r in rows if r["outcome"] == IDENTICAL]
    recorded = [d for d in diags if "base_pos_diff" in d]
    return [d["base_pos_diff"] for d in recorded], [d["base_yaw_diff"] for d in recorded]


def residual(split_dir: Path, limit: int = 600) -> dict[str, float | int | None]:
    """Statistics of the identical tuples among the first ``limit`` tuples of the split in ``split_dir``."""
    ds = SCODDataset(split_dir)
    counts: dict[float, list[int]] = {t: [] for t in THRESHOLDS}
    for i in np.flatnonzero(ds.outcomes[:limit] == IDENTICAL):
        item = ds[int(i)]
        diff = (item["obs1"] - item["obs2"]).abs().amax(0).numpy()
        for t in THRESHOLDS:
            counts[t].append(int((diff > t).sum()))
    out: dict[str, float | int | None] = {"identical": len(counts[THRESHOLDS[0]])}
    for t, c in counts.items():
        a = np.asarray(c)
        out[f"changed>{t}"] = float((a > 0).mean()) if len(a) else None
        out[f"median_px>{t}"] = float(np.median(a)) if len(a) else None
        out[f"p90_px>{t}"] = float(np.percentile(a, 90)) if len(a) else None
    pos, yaw = _drift(split_dir, limit)
    out["drift_pos_mm_median"] = round(1000 * float(np.median(pos)), 3) if pos else None
    out["drift_yaw_mrad_median"] = round(1000 * float(np.median(yaw)), 3) if yaw else None
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("splits", nargs="+", type=Path, help="split directories (manifest.json + data/)")
    ap.add_argument("--limit", type=int, default=600, help="first N tuples of each split (default 600)")
    ap.add_argument("--json", type=Path, help="also write the statistics as JSON")
    args = ap.parse_args(argv)
    stats = {str(s): residual(s, args.limit) for s in args.splits}
    cols = ["identical"] + [f"{k}>{t}" for t in THRESHOLDS for k in ("changed", "median_px", "p90_px")]
    cols += ["drift_pos_mm_median", "drift_yaw_mrad_median"]
    print_split_table(stats, cols, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
