"""Per-tuple scores of one predictions file on one split, and their Parquet file (no simulator).

A leaderboard entry keeps them (``leaderboard/scores/<file>.parquet``) so that two entries can be
compared tuple by tuple long after their predictions files are gone (``compare --leaderboard``).

Parquet columns (one row per tuple, in the split's order):

* ``id`` string; ``truth``, ``pred`` int8 outcome index (0 identical, 1 different, 2 moved);
* ``pair_iou`` float64: mean IoU of the two predicted masks with the ground truth, in [0, 1];
* ``swap_mask_iou`` float64, ``swap_outcome_same`` float64 (1.0 / 0.0): the order-swap results,
  null when the predictions had no swapped outputs;
* ``scene_family``, ``palette``, ``object_set``, ``fov_deg`` string: the evaluator's factors;
* ``moved_size`` float64: mean ground-truth coverage of a moved tuple's masks (0 otherwise).

File metadata ``scod_bench.scores`` (JSON): dataset name, version, split, size and manifest sha256.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scod_bench.core.errors import ScodError

FACTOR_COLUMNS = ("scene_family", "palette", "object_set", "fov_deg")
META_KEY = b"scod_bench.scores"


@dataclass(frozen=True)
class TupleScores:
    """Arrays of length n (the split's tuples, in order): outcome indices int64, IoUs float64 (NaN: no swap)."""

    ids: list[str]
    truth: np.ndarray
    pred: np.ndarray
    pair_iou: np.ndarray
    swap_iou: np.ndarray
    swap_same: np.ndarray
    factors: dict[str, list[str]]
    moved_size: np.ndarray

    def records(self) -> list[dict[str, Any]]:
        """One JSON-ready dict per tuple, the Parquet file's columns by name (outcomes as names, NaN as None)."""
        from scod_bench.core.tuples import OUTCOMES

        def num(v: float) -> float | None:
            return None if np.isnan(v) else float(v)

        return [{"id": self.ids[i], "truth": OUTCOMES[int(self.truth[i])], "pred": OUTCOMES[int(self.pred[i])],
                 "pair_iou": float(self.pair_iou[i]), "swap_mask_iou": num(self.swap_iou[i]),
                 "swap_outcome_same": num(self.swap_same[i]), "moved_size": float(self.moved_size[i]),
                 **{f: self.factors[f][i] for f in FACTOR_COLUMNS}} for i in range(len(self.ids))]

    def write_parquet(self, path: Path, dataset: dict[str, Any]) -> Path:
        """Write atomically (temporary name + rename); ``dataset`` goes into the file metadata."""
        import os

        import pyarrow as pa
        import pyarrow.parquet as pq

        def nullable(a: np.ndarray) -> pa.Array:
            return pa.array(a, pa.float64(), mask=np.isnan(a))

        table = pa.table({
            "id": pa.array(self.ids, pa.string()), "truth": pa.array(self.truth, pa.int8()),
            "pred": pa.array(self.pred, pa.int8()), "pair_iou": pa.array(self.pair_iou, pa.float64()),
            "swap_mask_iou": nullable(self.swap_iou), "swap_outcome_same": nullable(self.swap_same),
            **{f: pa.array(self.factors[f], pa.string()) for f in FACTOR_COLUMNS},
            "moved_size": pa.array(self.moved_size, pa.float64()),
        }).replace_schema_metadata({META_KEY: json.dumps(dataset, sort_keys=True).encode()})
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            pq.write_table(table, str(tmp), compression="zstd")
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        return path


def read_scores(path: Path) -> tuple[TupleScores, dict[str, Any]]:
    """(scores, dataset metadata) of a scores file; ScodError if it is not one."""
    import pyarrow.parquet as pq

    try:
        t = pq.read_table(str(path))
        meta = json.loads((t.schema.metadata or {})[META_KEY])
    except (OSError, KeyError, ValueError) as e:
        raise ScodError(f"{path}: not a scod-bench per-tuple scores file ({type(e).__name__}: {e})") from None

    def col(name: str, dtype) -> np.ndarray:
        return t.column(name).to_numpy(zero_copy_only=False).astype(dtype)

    scores = TupleScores(
        ids=t.column("id").to_pylist(), truth=col("truth", np.int64), pred=col("pred", np.int64),
        pair_iou=col("pair_iou", np.float64),
        swap_iou=np.array([np.nan if v is None else v for v in t.column("swap_mask_iou").to_pylist()]),
        swap_same=np.array([np.nan if v is None else v for v in t.column("swap_outcome_same").to_pylist()]),
        factors={f: t.column(f).to_pylist() for f in FACTOR_COLUMNS}, moved_size=col("moved_size", np.float64))
    return scores, meta
