"""Qualitative grid of tuples (``scod-bench show``; core install: OpenCV, no simulator, no torch).

One row per tuple: obs1, obs2, the ground-truth masks over obs1 / obs2 and,
with predictions, the predicted masks over them; a caption line above each
row gives the id, the true outcome and, with predictions, the predicted
outcome and the pair IoU ½(IoU1 + IoU2). Layout (pixels, ``scale`` s,
resolution r): header ``HEADER`` px, then per row a ``CAPTION`` px caption and
r·s px images; columns r·s px wide separated by ``PAD`` px.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from scod_bench.core.atomic import write_atomic
from scod_bench.core.errors import ScodError
from scod_bench.core.png import decode_mask, decode_rgb, encode_png
from scod_bench.core.tuples import OUTCOMES
from scod_bench.data.manifest import read_manifest, split_files
from scod_bench.data.split_format import read_shard
from scod_bench.evaluation.metrics import OutcomeRule, coverage, iou

HEADER, CAPTION, PAD = 24, 20, 4
GT_COLOUR = (40, 220, 40)
PRED_COLOUR = (230, 60, 200)


@dataclass(frozen=True)
class ShowRequest:
    data: Path
    out: Path
    predictions: Path | None = None
    ids: tuple[str, ...] | None = None
    sample: int = 6
    """Rows when ``ids`` is not given: taken in turn from each true outcome, reproducibly from ``seed``."""
    seed: int = 0
    scale: int = 2
    errors: bool = False
    """Show only the predictions' errors (needs ``predictions``): a wrong outcome, or a moved tuple whose pair
    IoU is below ``iou_below``; wrong outcomes first, then the lowest IoU, at most ``sample`` rows."""
    iou_below: float = 0.5


def error_ids(predictions: Path, data: Path, limit: int, iou_below: float = 0.5) -> list[str]:
    """The ids of the worst ``limit`` tuples of a predictions file: wrong outcomes (in split order), then moved
    tuples by pair IoU below ``iou_below``, lowest first (the evaluator's own per-tuple scores)."""
    from scod_bench.core.tuples import MOVED
    from scod_bench.evaluation.evaluate import EvalConfig, evaluate_with_scores

    sc = evaluate_with_scores(predictions, data, EvalConfig(verify_files=False))[1]
    wrong = [k for k in range(len(sc.ids)) if sc.pred[k] != sc.truth[k]]
    coarse = sorted((k for k in range(len(sc.ids)) if sc.pred[k] == sc.truth[k] == MOVED
                     and sc.pair_iou[k] < iou_below), key=lambda k: (sc.pair_iou[k], k))
    return [sc.ids[k] for k in (wrong + coarse)[:limit]]


def grid_size(rows: int, columns: int, resolution: int, scale: int) -> tuple[int, int]:
    """(height, width) in pixels of a grid with ``rows`` tuples and ``columns`` image columns."""
    cell = resolution * scale
    return HEADER + rows * (CAPTION + cell + PAD), columns * cell + (columns + 1) * PAD


def _rows(data: Path, ids: tuple[str, ...] | None, sample: int, seed: int) -> list[dict]:
    shards = split_files(data, read_manifest(data))  # inside data/, listed, nothing unlisted beside them
    tables = [read_shard(path, ["id", "outcome"]) for path in shards]
    all_ids = [i for t in tables for i in t.column("id").to_pylist()]
    outcomes = [o for t in tables for o in t.column("outcome").to_pylist()]
    if ids:
        position = {t: k for k, t in enumerate(all_ids)}
        missing = [i for i in ids if i not in position]
        if missing:
            raise ScodError(f"id {missing[0]} is not in {data}")
        chosen = [position[i] for i in ids]
    else:
        if sample < 1:
            raise ScodError("--sample must be >= 1")
        rng = np.random.default_rng(seed)
        pools = [list(rng.permutation([k for k, o in enumerate(outcomes) if o == c])) for c in range(len(OUTCOMES))]
        chosen = []
        while len(chosen) < min(sample, len(all_ids)):
            for pool in pools:
                if pool and len(chosen) < sample:
                    chosen.append(int(pool.pop(0)))
    want = {all_ids[k] for k in chosen}
    found: dict[str, dict] = {}
    for path in shards:
        t = read_shard(path, ["id", "obs1", "obs2", "mask1", "mask2", "outcome"])
        for r in range(t.num_rows):
            tid = t.column("id")[r].as_py()
            if tid in want:
                found[tid] = {"id": tid, "outcome": t.column("outcome")[r].as_py(),
                              **{c: (decode_mask if c.startswith("mask") else decode_rgb)(t.column(c)[r].as_py()["bytes"])
                                 for c in ("obs1", "obs2", "mask1", "mask2")}}
    return [found[all_ids[k]] for k in chosen]


def _predictions(path: Path, ids: set[str], shape: tuple[int, int]) -> dict:
    from scod_bench.evaluation.predictions import PredictionReader

    out = {}
    for p in PredictionReader(path, shape):
        if p.id in ids:
            out[p.id] = p.pair
    missing = ids - set(out)
    if missing:
        raise ScodError(f"{path} has no prediction for {sorted(missing)[0]}")
    return out


def _overlay(rgb: np.ndarray, mask: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    out = (rgb.astype(np.float32) * 0.45).astype(np.uint8)
    out[mask] = (0.35 * rgb[mask] + 0.65 * np.array(colour)).astype(np.uint8)
    return out


def render(req: ShowRequest) -> np.ndarray:
    """The grid as an H x W x 3 uint8 RGB image (size: ``grid_size``)."""
    ids = req.ids
    if req.errors:
        if req.predictions is None or req.ids:
            raise ScodError("--errors shows a predictions file's errors: pass --predictions, and no --ids")
        ids = tuple(error_ids(Path(req.predictions), Path(req.data), req.sample, req.iou_below))
        if not ids:
            raise ScodError(f"nothing to draw: every outcome in {req.predictions} is right and every moved tuple's "
                            f"pair IoU is at least {req.iou_below:g} (raise --iou-below to see the weakest)")
    rows = _rows(Path(req.data), ids, req.sample, req.seed)
    res = rows[0]["obs1"].shape[0]
    preds = _predictions(Path(req.predictions), {r["id"] for r in rows}, (res, res)) if req.predictions else None
    titles = ["obs1", "obs2", "truth mask1", "truth mask2"] + (["predicted mask1", "predicted mask2"] if preds else [])
    h, w = grid_size(len(rows), len(titles), res, req.scale)
    cell = res * req.scale
    img = np.full((h, w, 3), 255, np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    for c, title in enumerate(titles):
        cv2.putText(img, title, (PAD + c * (cell + PAD), HEADER - 8), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    rule = OutcomeRule()
    for r, row in enumerate(rows):
        y = HEADER + r * (CAPTION + cell + PAD)
        caption = f"{row['id']}  truth: {OUTCOMES[row['outcome']]}"
        cells = [row["obs1"], row["obs2"], _overlay(row["obs1"], row["mask1"], GT_COLOUR),
                 _overlay(row["obs2"], row["mask2"], GT_COLOUR)]
        if preds:
            p = preds[row["id"]]
            outcome = p.outcome if p.outcome is not None else rule.classify(coverage(p.mask1), coverage(p.mask2))
            pair_iou = 0.5 * (iou(p.mask1, row["mask1"]) + iou(p.mask2, row["mask2"]))
            caption += f"  predicted: {OUTCOMES[outcome]}  IoU {pair_iou:.2f}"
            cells += [_overlay(row["obs1"], p.mask1, PRED_COLOUR), _overlay(row["obs2"], p.mask2, PRED_COLOUR)]
        colour = (0, 0, 0) if not preds or outcome == row["outcome"] else (200, 0, 0)
        cv2.putText(img, caption, (PAD, y + CAPTION - 6), font, 0.42, colour, 1, cv2.LINE_AA)
        for c, tile in enumerate(cells):
            x = PAD + c * (cell + PAD)
            img[y + CAPTION:y + CAPTION + cell, x:x + cell] = cv2.resize(tile, (cell, cell),
                                                                         interpolation=cv2.INTER_NEAREST)
    return img


def show(req: ShowRequest) -> tuple[int, int]:
    """Render and write the PNG atomically; returns its (height, width)."""
    img = render(req)
    write_atomic(req.out, encode_png(img))
    return img.shape[0], img.shape[1]
