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
