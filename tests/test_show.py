"""`show`: a PNG grid of the expected size, one row per tuple."""

import cv2
import pytest

from scod_bench.core.errors import ScodError
from scod_bench.evaluation.evaluate import load_ground_truth
from scod_bench.evaluation.predictions import PredictionWriter
from scod_bench.tools.show import ShowRequest, grid_size, show


@pytest.mark.parametrize("rows, with_predictions", [(1, False), (3, True)])
def test_show_writes_an_image_of_the_expected_size(generated_split, tmp_path, rows, with_predictions):
    preds = None
    if with_predictions:
        gt = load_ground_truth(generated_split)
        preds = tmp_path / "p.jsonl"
        with PredictionWriter(preds) as w:
            for i, tid in enumerate(gt.ids):
                w.add(tid, gt.mask(i, 0), gt.mask(i, 1))
    out = tmp_path / "grid.png"
    hw = show(ShowRequest(generated_split, out, preds, sample=rows, scale=2))
    img = cv2.imread(str(out))
    assert hw == img.shape[:2] == grid_size(rows, 6 if with_predictions else 4, 128, 2)


def test_show_draws_the_requested_ids_and_refuses_unknown_ones(generated_split, tmp_path):
    ids = load_ground_truth(generated_split).ids
    assert show(ShowRequest(generated_split, tmp_path / "a.png", ids=(ids[2], ids[0]), scale=1)) == grid_size(2, 4, 128, 1)
    with pytest.raises(ScodError, match="v1/test-id/999999 is not in"):
        show(ShowRequest(generated_split, tmp_path / "b.png", ids=("v1/test-id/999999",)))
    assert not (tmp_path / "b.png").exists()


def _predictions(split, path, wrong):
    """Ground truth, except the tuples at positions ``wrong``: empty masks there."""
    gt = load_ground_truth(split)
    with PredictionWriter(path) as w:
        for i, tid in enumerate(gt.ids):
            m1, m2 = gt.mask(i, 0), gt.mask(i, 1)
            w.add(tid, m1 & (i not in wrong), m2 & (i not in wrong))
    return gt


def test_errors_picks_the_wrong_tuples_only_and_the_grid_has_their_rows(generated_split, tmp_path):
    from scod_bench.core.tuples import IDENTICAL
    from scod_bench.tools.show import error_ids

    gt = load_ground_truth(generated_split)
    wrong = {i for i in range(len(gt.ids)) if gt.truth[i] != IDENTICAL}  # empty masks: called identical
    _predictions(generated_split, tmp_path / "p.jsonl", wrong)
    assert error_ids(tmp_path / "p.jsonl", generated_split, 10) == [gt.ids[i] for i in sorted(wrong)]
    hw = show(ShowRequest(generated_split, tmp_path / "e.png", tmp_path / "p.jsonl", sample=10, scale=1, errors=True))
    assert hw == grid_size(len(wrong), 6, 128, 1)


def test_errors_without_any_error_says_there_is_nothing_to_draw(generated_split, tmp_path):
    _predictions(generated_split, tmp_path / "p.jsonl", set())
    with pytest.raises(ScodError, match="nothing to draw: every outcome .* is right"):
        show(ShowRequest(generated_split, tmp_path / "e.png", tmp_path / "p.jsonl", errors=True))
    assert not (tmp_path / "e.png").exists()


def test_a_manifest_pointing_outside_its_split_is_refused_and_nothing_is_drawn(generated_split, tmp_path):
    import json
    import shutil

    copy = tmp_path / "split"
    shutil.copytree(generated_split, copy)
    m = json.loads((copy / "manifest.json").read_text())
    outside = tmp_path / "elsewhere.parquet"
    shutil.copy(copy / m["files"][0]["path"], outside)
    m["files"][0]["path"] = "../elsewhere.parquet"
    (copy / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(ScodError, match="outside the split directory"):
        show(ShowRequest(copy, tmp_path / "x.png"))
    assert not (tmp_path / "x.png").exists()
