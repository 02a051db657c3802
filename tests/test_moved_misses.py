"""bench/moved_misses.py: moved tuples a predictor misses, binned by how far their objects moved."""


import numpy as np
import pytest
from bench_scripts import load_bench

from scod_bench.evaluation.evaluate import load_ground_truth
from scod_bench.evaluation.predictions import PredictionWriter



@pytest.fixture(scope="module")
def tool():
    return load_bench("moved_misses")


def _write(path, gt, masks):
    with PredictionWriter(path) as w:
        for i, tid in enumerate(gt.ids):
            w.add(tid, *masks(i))
    return path


def test_every_moved_tuple_lands_in_the_bin_of_its_largest_move(tool, generated_split):
    moves = tool.largest_moves(generated_split)
    gt = load_ground_truth(generated_split)
    assert sorted(moves) == sorted(t for t, o in zip(gt.ids, gt.truth) if o == 2) and moves
    assert all(v > 0 for v in moves.values())


def test_the_ground_truth_misses_nothing_and_empty_masks_miss_every_move(tool, generated_split, tmp_path):
    gt = load_ground_truth(generated_split)
    moves = tool.largest_moves(generated_split)
    exact = _write(tmp_path / "gt.jsonl", gt, lambda i: (gt.mask(i, 0), gt.mask(i, 1)))
    empty = np.zeros(gt.shape, bool)
    blind = _write(tmp_path / "empty.jsonl", gt, lambda i: (empty, empty))
    rows = [r for r in tool.misses(exact, generated_split, moves) if r["tuples"]]
    assert sum(r["tuples"] for r in rows) == len(moves)
    assert all(r["read_identical"] == 0 and r["read_different"] == 0 and r["mean_pair_iou"] == 1 for r in rows)
    rows = [r for r in tool.misses(blind, generated_split, moves) if r["tuples"]]
    assert all(r["read_identical"] == 1 and r["mean_pair_iou"] == 0 for r in rows)
