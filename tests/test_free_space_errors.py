"""bench/free_space_errors.py: where predictions on identical tuples lie, on a generated split."""


import pytest
from bench_scripts import load_bench

from scod_bench.evaluation.predictions import PredictionWriter



@pytest.fixture(scope="module")
def tool():
    return load_bench("free_space_errors")


def _write(path, ids, make):
    with PredictionWriter(path) as w:
        for tid in ids:
            m = make(tid)
            w.add(tid, m, m)
    return path


def test_predictions_of_the_input_difference_lie_wholly_on_it(tool, generated_split, tmp_path):
    from scod_bench.evaluation.evaluate import load_ground_truth

    regions = tool.changed_regions(generated_split)
    assert regions, "the generated split has identical tuples"
    gt = load_ground_truth(generated_split)
    shape = gt.shape
    import numpy as np

    diff = _write(tmp_path / "diff.jsonl", gt.ids,
                  lambda t: regions[t][0] if t in regions else np.zeros(shape, bool))
    r = tool.summarize(diff, regions, shape)
    assert r["identical_tuples"] == len(regions)
    assert r["share_on_changed"] == 1.0 and r["share_within_3px_of_changed"] == 1.0


def test_ground_truth_is_empty_and_read_identical_on_every_identical_tuple(tool, generated_split, tmp_path):
    from scod_bench.evaluation.evaluate import load_ground_truth

    regions = tool.changed_regions(generated_split)
    gt = load_ground_truth(generated_split)
    path = tmp_path / "gt.jsonl"
    with PredictionWriter(path) as w:
        for i, tid in enumerate(gt.ids):
            w.add(tid, gt.mask(i, 0), gt.mask(i, 1))
    r = tool.summarize(path, regions, gt.shape)
    assert r["empty"] == r["read_identical"] == len(regions)
    assert r["share_on_changed"] is None and r["nonempty_px_median"] is None

