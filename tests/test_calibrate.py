"""``scod-bench calibrate``: a threshold and minimum blob area fitted on a split, applied by predict."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from scod_bench.models.postprocess import MaskCleanup
from scod_bench.models.shipped import read_index

CHECKPOINTS = Path(__file__).resolve().parents[1] / "baselines" / "checkpoints"
CKPT = CHECKPOINTS / next(r.file for r in read_index(CHECKPOINTS) if r.model == "diff-unet-small-outcome")


def test_cleanup_thresholds_and_drops_components_below_the_minimum_area():
    probs = np.zeros((1, 2, 16, 16), np.float32)
    probs[0, 0, 1:3, 1:3] = 0.9  # 4 px blob
    probs[0, 0, 8:14, 8:14] = 0.7  # 36 px blob
    probs[0, 1, 8:14, 8:14] = 0.55
    out = MaskCleanup(threshold=0.6, min_area=5).apply(probs)
    assert out.dtype == bool and out.shape == probs.shape
    assert not out[0, 0, 1:3, 1:3].any() and out[0, 0, 8:14, 8:14].all()
    assert not out[0, 1].any()  # 0.55 is below the threshold
    assert MaskCleanup().apply(probs).sum() == 4 + 36 + 36


def test_calibrate_writes_a_checkpoint_whose_cleanup_predict_applies(generated_split, tmp_path):
    import torch

    from scod_bench.models.checkpoint import load_model

    out = tmp_path / "cal.pt"
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "calibrate", "--checkpoint", str(CKPT), "--val",
                        str(generated_split), "--out", str(out), "--threads", "1"], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    assert "val, fitted:" in r.stdout
    ckpt = torch.load(out, weights_only=True)
    model, name = load_model(None, out)
    assert name == "diff-unet-small-outcome" and model.postprocess == MaskCleanup(**ckpt["postprocess"])
    plain = torch.load(CKPT, weights_only=True)
    assert all(torch.equal(plain["state_dict"][k], v) for k, v in ckpt["state_dict"].items())
    preds = tmp_path / "p.jsonl"
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "predict", "--checkpoint", str(out), "--data",
                        str(generated_split), "--out", str(preds), "--quiet"], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0 and preds.read_text().count("\n") == 4


def test_predict_masks_uses_the_models_cleanup():
    import torch

    from scod_bench.models.checkpoint import load_model
    from scod_bench.models.predict import predict_masks

    model, _ = load_model(None, CKPT)
    a, b = torch.rand(1, 3, 128, 128), torch.rand(1, 3, 128, 128)
    with torch.no_grad():
        assert predict_masks(model, a, b).any()
        model.postprocess = MaskCleanup(threshold=0.5, min_area=128 * 128 + 1)
        assert not predict_masks(model, a, b).any()
