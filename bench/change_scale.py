"""How much the robot, the objects and the image change in *different* and *moved* tuples, per split
(no image decoded).

Usage: python bench/change_scale.py SPLIT_DIR [SPLIT_DIR ...] [--json OUT]

An SC-experiment's *different* tuple is a blocked arm: its two final poses differ by a few
hundredths of a radian of shoulder pan and millimetres of base, and the images differ on a small
share of their pixels; a procedural one moves or turns the robot far more. From the labeller's
``diagnostics`` of every *different* tuple: the 5th / 50th / 95th percentile of the changed-pixel
fraction; where recorded (SC-experiments), the median shoulder-pan / base-shift / base-turn
difference; where recorded (``train-dr-blocked``), the share of blocked-scale changes and their
median changed-pixel fraction. An SC-experiment's arm mostly nudges what it moves; from every
moved object of every *moved* tuple: the median displacement (m), rotation (deg) and mask1 xor
mask2 pixels; the share of moved tuples whose largest displacement is under 2 cm (the moves a
model most often reads as free space); and where recorded (``train-dr-nudge``) the share of nudged
tuples.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from split_table import print_split_table  # noqa: E402
from moved_misses import largest_move  # noqa: E402

from scod_bench.evaluation.metrics import DIFFERENT, MOVED  # noqa: E402

SMALL_MOVE_M = 0.02  # a moved tuple whose largest object displacement is under this is a small move


def _diagnostics(split_dir: Path, outcome: int) -> list[dict]:
    import pyarrow.parquet as pq

    rows = [r for shard in sorted((split_dir / "data").glob("*.parquet"))
            for r in pq.read_table(shard, columns=["outcome", "diagnostics"]).to_pylist()]
    return [json.loads(r["diagnostics"]) for r in rows if r["outcome"] == outcome]


def _median(values: list[float], scale: float = 1.0) -> float | None:
    return round(scale * float(np.median(values)), 4) if values else None


def scale(split_dir: Path) -> dict[str, float | int | None]:
    """Statistics of the *different* and *moved* tuples of the split in ``split_dir``."""
    diags = _diagnostics(split_dir, DIFFERENT)
    frac = np.array([d["changed_pixel_fraction"] for d in diags], float)
    out: dict[str, float | int | None] = {"different": len(diags)}
    for q in (5, 50, 95):
        out[f"changed_p{q}"] = round(float(np.percentile(frac, q)), 4) if len(frac) else None
    out["pan_mrad_median"] = _median([d["max_joint_diff"] for d in diags if "max_joint_diff" in d], 1000)
    out["base_mm_median"] = _median([d["base_pos_diff"] for d in diags if "base_pos_diff" in d], 1000)
    out["turn_mrad_median"] = _median([d["base_yaw_diff"] for d in diags if "base_yaw_diff" in d], 1000)
    named = [d for d in diags if "robot_change" in d]
    blocked = [d["changed_pixel_fraction"] for d in named if d["robot_change"] == "blocked"]
    out["blocked_share"] = round(len(blocked) / len(named), 4) if named else None
    out["blocked_changed_median"] = _median(blocked)
    moved = _diagnostics(split_dir, MOVED)
    objs = [d["objects"][n] for d in moved for n in d.get("moved_objects", [])]
    out["moved"] = len(moved)
    out["move_m_median"] = _median([o["displacement_m"] for o in objs])
    out["turn_deg_median"] = _median([o["rotation_deg"] for o in objs])
    out["xor_px_median"] = _median([o["xor_pixels"] for o in objs])
    largest = [largest_move(d) for d in moved]
    out["under_2cm_share"] = round(float(np.mean(np.array(largest) < SMALL_MOVE_M)), 4) if largest else None
    kinds = [d["object_move"] for d in moved if "object_move" in d]
    out["nudge_share"] = round(kinds.count("nudge") / len(kinds), 4) if kinds else None
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("splits", nargs="+", type=Path, help="split directories (manifest.json + data/)")
    ap.add_argument("--json", type=Path, help="also write the statistics as JSON")
    args = ap.parse_args(argv)
    stats = {str(s): scale(s) for s in args.splits}
    print_split_table(stats, list(next(iter(stats.values()))), args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
