"""Inference settings fitted on ``val`` (``scod-bench calibrate``): mask threshold and minimum blob
area (``--fit cleanup``), or the test-time views (``--fit views``, ``tta.TestTimeViews``).

A learned mask model outputs per-pixel logits; ``predict`` turns them into masks with
``sigmoid > 0.5``, and the evaluator reads the outcome from the masks' coverage. A few spurious
pixels then turn free space into "moved". ``MaskCleanup`` replaces the fixed 0.5 with a fitted
probability threshold and drops 8-connected components smaller than ``min_area`` pixels (OpenCV),
each mask on its own. ``calibrate`` predicts the probabilities on ``val`` once, scores every grid
point with the evaluator (mean of the three headline metrics, as naive subtraction's τ is chosen)
and writes a copy of the checkpoint with the chosen cleanup under ``"postprocess"``; ``load_model``
attaches it to the model and ``predict`` applies it. The weights are not touched. ``choose_views``
scores the four view sets of ``tta.VIEW_SETS`` (threshold 0.5) the same way and writes the chosen
one under ``"tta"``.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .checkpoint import load_checkpoint, load_model, save_atomic
from .device import flush_denormals
from .postprocess import MaskCleanup
from .predict import pair_batches
from .tta import PASSES, VIEW_SETS, TestTimeViews, average, probabilities, view_probabilities

THRESHOLDS = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
MIN_AREAS = (0, 4, 8, 16, 32, 64, 96, 128, 192)
"""The grid searched on ``val`` (probability threshold x minimum component area in pixels)."""


def _batches(model, data: Path, device: str):
    """``predict.pair_batches`` over the split in ``data``, with ``model`` moved to ``device`` in eval mode."""
    from scod_bench.data.torch_dataset import SCODDataset


    model.to(device).eval()
    return pair_batches(SCODDataset(data), device)


def _probabilities(model, data: Path, device: str) -> tuple[list[str], np.ndarray]:
    """ids and float32 (n, 2, H, W) sigmoid probabilities of ``model`` (over its test-time views) on ``data``."""
    import torch


    ids, out = [], []
    with torch.no_grad():
        for batch_ids, a, b in _batches(model, data, device):
            out.append(probabilities(model, a, b).cpu().numpy())
            ids += batch_ids
    return ids, np.concatenate(out)


def fit_views(model, val: Path, device: str = "cpu") -> tuple[Any, dict[str, dict[str, Any]]]:
    """(best ``tta.TestTimeViews``, val metrics per view set), from four passes over ``val``; masks as
    ``predict`` makes them (threshold 0.5, or the model's fitted ``postprocess``).

    The objective is ``calibrate``'s; on a tie the view set with fewer passes wins (``VIEW_SETS`` order)."""
    import torch


    sets = [TestTimeViews.parse(n) for n in VIEW_SETS]
    cleanup = getattr(model, "postprocess", None) or MaskCleanup()
    ids: list[str] = []
    masks: dict[str, list[np.ndarray]] = {v.name: [] for v in sets}
    with torch.no_grad():
        for batch_ids, a, b in _batches(model, val, device):
            passes = view_probabilities(model, a, b, PASSES)
            for v in sets:
                masks[v.name].append(cleanup.apply(average(passes, v).cpu().numpy()))
            ids += batch_ids
    table = {v.name: _score(ids, np.concatenate(masks[v.name]), val) for v in sets}
    best = sets[0]
    for v in sets[1:]:
        if _objective(table[v.name]) > _objective(table[best.name]) + 1e-12:
            best = v
    return best, table


def _score(ids: list[str], masks: np.ndarray, data: Path) -> dict[str, Any]:
    from scod_bench.evaluation.evaluate import EvalConfig, evaluate
    from scod_bench.evaluation.predictions import PredictionWriter

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "val.jsonl"
        with PredictionWriter(path) as w:
            for i, tid in enumerate(ids):
                w.add(tid, masks[i, 0], masks[i, 1])
        report = evaluate(path, data, EvalConfig(verify_files=False))
    return {k: m["value"] for k, m in report["metrics"].items()}


def _objective(m: dict[str, Any]) -> float:
    return sum(m[k] or 0.0 for k in ("movable_iou", "immovable_accuracy", "free_space_accuracy")) / 3


def fit_cleanup(model, val: Path, device: str = "cpu") -> tuple[MaskCleanup, dict[str, Any], dict[str, Any]]:
    """(best cleanup, its val metrics, the val metrics of the plain 0.5 threshold) over the grid."""
    ids, probs = _probabilities(model, val, device)
    plain = _score(ids, probs > 0.5, val)
    best = (_objective(plain), MaskCleanup(), plain)
    for t in THRESHOLDS:
        for a in MIN_AREAS:
            c = MaskCleanup(t, a)
            m = _score(ids, c.apply(probs), val)
            if _objective(m) > best[0] + 1e-12:
                best = (_objective(m), c, m)
    return best[1], best[2], plain


def calibrate_checkpoint(checkpoint: Path, val: Path, out: Path, device: str = "cpu", model_name: str | None = None,
                         trust_model_file: bool = False) -> dict[str, Any]:
    """Fit the cleanup of ``checkpoint``'s model on ``val`` and write ``out`` (same weights + ``postprocess``);
    ``model_name`` / ``trust_model_file`` as in ``checkpoint.load_model``."""

    model, name = load_model(model_name, checkpoint, trust_model_file=trust_model_file)
    with flush_denormals(device == "cpu"):
        cleanup, metrics, plain = fit_cleanup(model, val, device)
    ckpt = load_checkpoint(checkpoint)
    ckpt["postprocess"] = dataclasses.asdict(cleanup)
    ckpt["postprocess_fitted_on"] = str(val)
    save_atomic(ckpt, out)
    return {"model": name, "cleanup": dataclasses.asdict(cleanup), "val": metrics, "val_plain": plain}


def choose_views(checkpoint: Path, val: Path, out: Path, device: str = "cpu", model_name: str | None = None,
                 trust_model_file: bool = False) -> dict[str, Any]:
    """Pick the test-time views of ``checkpoint``'s model on ``val`` and write ``out`` (same weights + ``"tta"``);
    ``model_name`` / ``trust_model_file`` as in ``checkpoint.load_model``."""

    model, name = load_model(model_name, checkpoint, trust_model_file=trust_model_file)
    with flush_denormals(device == "cpu"):
        views, table = fit_views(model, val, device)
    ckpt = load_checkpoint(checkpoint)
    ckpt["tta"] = dataclasses.asdict(views)
    ckpt["tta_fitted_on"] = str(val)
    save_atomic(ckpt, out)
    return {"model": name, "views": views.name, "val": table}
