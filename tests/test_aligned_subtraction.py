"""aligned-subtraction: registration by phase correlation, residual clean-up, the outcome from the masks."""

import numpy as np
import pytest
import torch

from scod_bench.core.tuples import OUTCOMES
from scod_bench.evaluation.metrics import OutcomeRule, coverage
from scod_bench.models import build_model
from scod_bench.models.aligned_subtraction import GRID
from scod_bench.models.checkpoint import load_model
from scod_bench.models.train import TrainRequest, train


def _texture(seed: int = 0, size: int = 128) -> np.ndarray:
    """H x W x 3 float32 in [0, 1]: smooth random texture (phase correlation needs structure)."""
    import cv2

    x = cv2.GaussianBlur(np.random.default_rng(seed).random((size, size, 3)).astype(np.float32), (0, 0), 2.5)
    return (x - x.min()) / (x.max() - x.min())


@pytest.fixture
def model():
    return build_model("aligned-subtraction")


def test_an_unchanged_view_is_identical_with_empty_masks(model):
    a = _texture()
    v = model.verdict(a, a.copy())
    assert v.outcome == "identical" and not v.mask.any() and v.shift < 0.5


def test_a_shifted_view_is_different_with_all_ones_masks(model):
    a = _texture()
    b = np.roll(a, (3, -4), axis=(0, 1))
    v = model.verdict(a, b)
    assert v.outcome == "different" and v.mask.all() and v.shift > model.cfg.max_shift


def test_a_moved_patch_is_found_at_both_of_its_places(model):
    a = _texture()
    b = a.copy()
    patch = np.full((12, 12, 3), (0.9, 0.1, 0.1), np.float32)
    a[40:52, 40:52] = patch
    b[40:52, 60:72] = patch  # moved 20 px right; its old place shows the background again
    b[40:52, 40:52] = _texture()[40:52, 40:52]
    v = model.verdict(a, b)
    assert v.outcome == "moved"
    assert v.mask[44:48, 44:48].all() and v.mask[44:48, 64:68].all()
    assert v.mask.sum() < 2.5 * 144


def test_small_residual_specks_are_dropped(model):
    a = _texture()
    b = a.copy()
    b[10:12, 10:12] = 1 - b[10:12, 10:12]  # 4 px: below min_area (and removed by the opening)
    assert model.verdict(a, b).outcome == "identical"


def test_the_evaluators_rule_reads_the_same_outcome_from_the_logits(model):
    a = _texture()
    pairs = {"identical": (a, a.copy()), "different": (a, np.roll(a, 5, axis=1))}
    rule = OutcomeRule()
    for want, (x, y) in pairs.items():
        t = lambda im: torch.from_numpy(im).permute(2, 0, 1)[None]
        logits = model(t(x), t(y))
        masks = (torch.sigmoid(logits) > 0.5).numpy()[0]
        assert OUTCOMES[rule.classify(coverage(masks[0]), coverage(masks[1]))] == want


def test_it_is_fitted_on_val_and_its_thresholds_come_from_the_grid(tmp_path, generated_split):
    res = train(TrainRequest("aligned-subtraction", generated_split, tmp_path / "run", val=generated_split),
                progress=False)
    for key, values in GRID.items():
        assert res["val"][key] in values
    loaded, name = load_model(None, tmp_path / "run" / "model.pt")
    assert name == "aligned-subtraction" and loaded.cfg.tau == res["val"]["tau"]


def test_hysteresis_keeps_the_faint_part_of_a_changed_region_that_touches_a_strong_part():
    a = _texture()
    b = a.copy()
    b[50:60, 50:60] += 0.3  # strong
    b[60:70, 50:60] += 0.04  # faint, below tau, touching the strong part
    b[20:30, 90:100] += 0.04  # faint and alone: not a change
    b = np.clip(b, 0, 1)
    grown = build_model("aligned-subtraction", {"low_ratio": 0.25}).verdict(a, b).mask
    plain = build_model("aligned-subtraction", {"low_ratio": 1.0}).verdict(a, b).mask
    assert grown[62:68, 52:58].mean() > 0.8 and not plain[62:68, 52:58].any()
    assert not grown[20:30, 90:100].any()
