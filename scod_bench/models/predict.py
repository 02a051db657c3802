"""Run a mask model over a split and write the evaluator's predictions file (needs torch).

Masks are ``sigmoid(logits) > 0.5`` of the model's final full-resolution output (or the
threshold and minimum blob area ``scod-bench calibrate`` fitted on ``val``, where the checkpoint
has them), averaged over the checkpoint's test-time views or ``tta`` (``tta.TestTimeViews``);
no ``outcome`` field is written, so the evaluator reads the outcome from the
masks with its documented rule. With ``swap`` the model also runs on
(obs2, obs1) and the file carries ``swapped`` for the order-swap score.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scod_bench.core.errors import ConfigError
from scod_bench.evaluation.predictions import PredictionWriter

from .checkpoint import load_model
from .device import flush_denormals
from .tta import TestTimeViews, probabilities, views_of


@dataclass(frozen=True)
class PredictRequest:
    model: str | None
    checkpoint: Path | None
    data: Path
    out: Path
    swap: bool = False
    batch_size: int = 16
    device: str = "cpu"
    threads: int | None = None
    tta: str | None = None
    """Test-time views (``tta.VIEW_SETS``); None: the checkpoint's, else none."""
    trust_model_file: bool = False
    """Run the ``FILE.py:Class`` a checkpoint names when ``model`` is None (``checkpoint.load_model``)."""


def predict_masks(model, a, b):
    """B x 2 x H x W bool numpy masks: sigmoid(final logits) > 0.5 for inputs (a, b), averaged over the
    model's test-time views (``tta``), or its fitted ``postprocess`` (``calibrate.MaskCleanup``)."""

    probs = probabilities(model, a, b)
    cleanup = getattr(model, "postprocess", None)
    if cleanup is not None:
        return cleanup.apply(probs.cpu().numpy())
    return (probs > 0.5).cpu().numpy()


def pair_batches(ds, device: str, batch_size: int = 16):
    """(ids, obs1, obs2) per batch of the ``SCODDataset`` ``ds``: B x 3 x H x W float tensors on ``device``."""
    import torch

    for start in range(0, len(ds), batch_size):
        items = [ds[i] for i in range(start, min(start + batch_size, len(ds)))]
        yield ([it["id"] for it in items], torch.stack([it["obs1"] for it in items]).to(device),
               torch.stack([it["obs2"] for it in items]).to(device))


def write_predictions(model, data: Path, out: Path, device: str = "cpu", batch_size: int = 16, swap: bool = False,
                      progress: bool = True) -> dict[str, Any]:
    """Predict every tuple of the split in ``data``; returns {"tuples", "seconds", "ms_per_pair"}."""
    import torch
    from tqdm import tqdm

    from scod_bench.data.torch_dataset import SCODDataset

    ds = SCODDataset(data)
    model = model.to(device).eval()
    t0 = time.perf_counter()
    with torch.no_grad(), PredictionWriter(out) as w, tqdm(total=len(ds), unit="pair", desc="predict",
                                                            disable=not progress, file=sys.stderr) as bar:
        for ids, a, b in pair_batches(ds, device, batch_size):
            m = predict_masks(model, a, b)
            s = predict_masks(model, b, a) if swap else None
            for k, tid in enumerate(ids):
                w.add(tid, m[k, 0], m[k, 1], swapped=(s[k, 0], s[k, 1]) if swap else None)
            bar.update(len(ids))
    dt = time.perf_counter() - t0
    return {"tuples": len(ds), "seconds": dt, "ms_per_pair": 1000 * dt / len(ds) / (2 if swap else 1)}


def check_predict_options(batch_size: int, threads: int | None, device: str) -> None:
    """Refuse a batch size or thread count below 1 and a device torch cannot name (ConfigError, one line)."""
    import torch

    if batch_size < 1:
        raise ConfigError(f"--batch-size must be at least 1, got {batch_size}")
    if threads is not None and threads < 1:
        raise ConfigError(f"--threads must be at least 1, got {threads}")
    try:
        kind = torch.device(device).type
    except (RuntimeError, ValueError):
        raise ConfigError(f"--device {device[:40]!r} is not a torch device; use cpu or cuda") from None
    if kind not in ("cpu", "cuda"):
        raise ConfigError(f"--device {device[:40]!r}: scod-bench runs on cpu or cuda")
    if kind == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"--device {device}: torch sees no CUDA device here; use --device cpu")


def predict(req: PredictRequest, progress: bool = True) -> dict[str, Any]:
    import torch


    check_predict_options(req.batch_size, req.threads, req.device)
    if req.threads:
        torch.set_num_threads(req.threads)
    model, name = load_model(req.model, req.checkpoint, trust_model_file=req.trust_model_file)
    if req.tta is not None:
        model.tta = TestTimeViews.parse(req.tta)
    views = views_of(model)
    if req.swap and views.swap:
        raise ConfigError(f"the {views.name!r} test-time views make predictions order-symmetric, so --swap would "
                          "score a consistency of 1 by construction; drop --swap, or predict with --tta flip or none")
    with flush_denormals(req.device == "cpu"):  # subnormal activations slow CPU convolutions
        res = write_predictions(model, req.data, req.out, req.device, req.batch_size, req.swap, progress)
    return dict(res, model=name, tta=views.name)
