"""Test-time views (``predict --tta``, ``calibrate --fit views``): averaged mirrored / order-swapped passes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from scod_bench.core.errors import ConfigError
from scod_bench.models.shipped import read_index
from scod_bench.models.tta import VIEW_SETS, TestTimeViews

CKPTS = Path(__file__).resolve().parents[1] / "baselines" / "checkpoints"
SHIPPED = {r.model: CKPTS / r.file for r in read_index(CKPTS)}
CKPT = SHIPPED["diff-unet-small-outcome"]
FLOWNET = SHIPPED["flownet-s-small-diff"]
"""diff-unet is order-symmetric by its design; FlowNet-S is neither order-symmetric nor mirror-equivariant."""


@pytest.fixture(scope="module")
def model_and_pair(generated_split):
    """FlowNet-S-mask and the B x 3 x H x W obs1, obs2 of the generated split's tuples."""
    import torch

    from scod_bench.data.torch_dataset import SCODDataset
    from scod_bench.models.checkpoint import load_model

    model, _ = load_model(None, FLOWNET)
    items = [SCODDataset(generated_split)[i] for i in range(len(SCODDataset(generated_split)))]
    return model.eval(), torch.stack([it["obs1"] for it in items]), torch.stack([it["obs2"] for it in items])


def test_view_set_names_parse_and_print_back():
    assert [TestTimeViews.parse(n).name for n in VIEW_SETS] == list(VIEW_SETS)
    assert [TestTimeViews.parse(n).passes for n in VIEW_SETS] == [1, 2, 2, 4]
    with pytest.raises(ConfigError, match="flip, swap"):
        TestTimeViews.parse("rotate")


def test_no_views_is_the_plain_sigmoid_of_the_final_logits(model_and_pair):
    import torch

    from scod_bench.models.base import final_logits
    from scod_bench.models.tta import probabilities

    model, a, b = model_and_pair
    with torch.no_grad():
        assert torch.equal(probabilities(model, a, b), torch.sigmoid(final_logits(model(a, b))))


def test_swap_view_makes_the_masks_order_symmetric(model_and_pair):
    import torch

    from scod_bench.models.tta import probabilities

    model, a, b = model_and_pair
    sym = TestTimeViews(swap=True)
    with torch.no_grad():
        plain_gap = (probabilities(model, a, b) - probabilities(model, b, a)[:, [1, 0]]).abs().max()
        gap = (probabilities(model, a, b, sym) - probabilities(model, b, a, sym)[:, [1, 0]]).abs().max()
    assert plain_gap > 1e-3 and gap < 1e-6


def test_flip_view_makes_the_masks_mirror_equivariant(model_and_pair):
    import torch

    from scod_bench.models.tta import probabilities

    model, a, b = model_and_pair
    fa, fb = torch.flip(a, dims=[-1]), torch.flip(b, dims=[-1])
    views = TestTimeViews(flip=True)
    with torch.no_grad():
        plain_gap = (probabilities(model, fa, fb) - torch.flip(probabilities(model, a, b), dims=[-1])).abs().max()
        gap = (probabilities(model, fa, fb, views) - torch.flip(probabilities(model, a, b, views), dims=[-1])).abs().max()
    assert plain_gap > 1e-3 and gap < 1e-6


def test_predict_refuses_swap_scoring_with_the_swap_view_and_writes_nothing(generated_split, tmp_path):
    out = tmp_path / "p.jsonl"
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "predict", "--checkpoint", str(CKPT), "--data",
                        str(generated_split), "--out", str(out), "--swap", "--tta", "flip+swap", "--quiet"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode != 0 and "--swap" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_calibrate_fit_views_writes_a_checkpoint_whose_views_predict_applies(generated_split, tmp_path):
    import torch

    from scod_bench.models.calibrate import _objective, fit_views
    from scod_bench.models.checkpoint import load_model

    out = tmp_path / "views.pt"
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "calibrate", "--fit", "views", "--checkpoint",
                        str(CKPT), "--val", str(generated_split), "--out", str(out), "--threads", "1"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert [line.split(":")[0].split()[-1] for line in r.stdout.splitlines()[1:]] == list(VIEW_SETS)
    ckpt = torch.load(out, weights_only=True)
    model, _ = load_model(None, out)
    assert model.tta == TestTimeViews(**ckpt["tta"]) and ckpt["tta_fitted_on"] == str(generated_split)
    best, table = fit_views(load_model(None, CKPT)[0], generated_split)
    assert best == model.tta and _objective(table[best.name]) == max(_objective(m) for m in table.values())
    preds = tmp_path / "p.jsonl"
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "predict", "--checkpoint", str(out), "--data",
                        str(generated_split), "--out", str(preds), "--tta", "flip", "--quiet"], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0 and "test-time views flip" in r.stdout and preds.read_text().count("\n") == 4
