"""scod-bench compare: paired bootstrap on the same tuples, exact McNemar, Holm; a file against itself is no
difference; bad input is one clear line."""

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.stats import binomtest

from scod_bench.evaluation.compare import (
    CompareConfig,
    compare_methods,
    compare_scores,
    holm,
    mcnemar_exact,
    paired_movable_iou,
)
from scod_bench.evaluation.evaluate import (
    EvaluationError,
    load_ground_truth,
    moved_sizes,
    score_predictions,
    tuple_scores,
)
from scod_bench.evaluation.metrics import BootstrapConfig, StratifiedBootstrap
from scod_bench.evaluation.predictions import PredictionWriter


@pytest.fixture(scope="module")
def gt(generated_split):
    return load_ground_truth(generated_split)


def _write(path, gt, masks):
    with PredictionWriter(path) as w:
        for i, tid in enumerate(gt.ids):
            m1, m2 = masks(i)
            w.add(tid, m1, m2)
    return path


@pytest.fixture(scope="module")
def files(gt, tmp_path_factory):
    d = tmp_path_factory.mktemp("cmp")
    truth = _write(d / "truth.jsonl", gt, lambda i: (gt.mask(i, 0), gt.mask(i, 1)))
    z = np.zeros(gt.shape, bool)
    empty = _write(d / "empty.jsonl", gt, lambda i: (z, z))
    return truth, empty


def test_a_file_against_itself_differs_by_nothing(files, generated_split):
    truth, _ = files
    rep = compare_methods([truth, truth], generated_split, ["a", "b"])
    c = rep["comparisons"][0]
    for name, e in c["metrics"].items():
        assert e["delta"] == 0.0 and e["ci"] == [0.0, 0.0] and e["p"] == 1.0 and not e["significant"], name
    assert c["mcnemar"] == {"a_only_correct": 0, "b_only_correct": 0, "p": 1.0, "p_holm": 1.0, "significant": False}


def test_the_deltas_are_b_minus_a_on_the_same_tuples(files, generated_split, gt):
    truth, empty = files
    rep = compare_methods([truth, empty], generated_split, ["truth", "empty"])
    c = rep["comparisons"][0]
    identical = int((gt.truth == 0).sum())
    assert c["metrics"]["free_space_accuracy"]["delta"] == 0.0  # both call identical tuples identical
    assert c["metrics"]["immovable_accuracy"]["delta"] == -1.0
    assert c["mcnemar"]["b_only_correct"] == 0 and c["mcnemar"]["a_only_correct"] == len(gt.ids) - identical
    assert rep["methods"][0]["metrics"]["balanced_accuracy"] == 1.0


def test_the_movable_iou_comparison_alone_is_the_full_reports_one(files, gt):
    cfg = CompareConfig(BootstrapConfig(resamples=500))
    truth, empty = (tuple_scores(gt, score_predictions(f, gt, cfg.eval)[0], moved_sizes(gt)) for f in files)
    full = compare_scores(["truth", "empty"], [("", "", truth), ("", "", empty)], {}, cfg)
    alone = paired_movable_iou(truth, empty, cfg)
    assert alone["delta"] < 0 and alone == {k: v for k, v in full["comparisons"][0]["metrics"]["movable_iou"].items()
                                            if k in alone}


def test_scores_of_other_tuples_are_refused_by_both_paired_comparisons(files, gt):
    import dataclasses

    cfg = CompareConfig(BootstrapConfig(resamples=50))
    truth, empty = (tuple_scores(gt, score_predictions(f, gt, cfg.eval)[0], moved_sizes(gt)) for f in files)
    other = dataclasses.replace(empty, ids=empty.ids[1:] + empty.ids[:1])
    with pytest.raises(EvaluationError, match="empty was scored on other tuples than truth"):
        compare_scores(["truth", "empty"], [("", "", truth), ("", "", other)], {}, cfg)
    with pytest.raises(EvaluationError, match="scored on other tuples"):
        paired_movable_iou(truth, other, cfg)


def test_holm_adjusts_step_down_and_keeps_the_order():
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5]) == [0.5]
    assert holm([0.4, 0.6]) == pytest.approx([0.8, 0.8])


def test_mcnemar_is_the_exact_binomial_test_on_the_discordant_tuples():
    a = np.array([True] * 3 + [False] * 10 + [True] * 20)
    b = np.array([False] * 3 + [True] * 10 + [True] * 20)
    r = mcnemar_exact(a, b)
    assert (r["a_only_correct"], r["b_only_correct"]) == (3, 10)
    assert r["p"] == pytest.approx(binomtest(3, 13, 0.5).pvalue)


def test_a_constant_paired_difference_has_a_zero_width_interval():
    truth = np.array([0, 1, 2] * 20)
    boot = StratifiedBootstrap(truth, BootstrapConfig(resamples=500))
    rng = np.random.default_rng(0)
    a = rng.random(60)
    stats = boot.means(a + 0.1 - a, np.ones(60, bool))
    assert np.allclose(stats, 0.1)


def test_fewer_than_two_files_or_mismatched_names_are_refused(files, generated_split):
    truth, _ = files
    with pytest.raises(EvaluationError, match="at least two"):
        compare_methods([truth], generated_split)
    with pytest.raises(EvaluationError, match="names"):
        compare_methods([truth, truth], generated_split, ["only-one"])


def test_the_cli_prints_the_table_and_writes_json_and_a_png(files, generated_split, tmp_path):
    truth, empty = files
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "compare", str(truth), str(empty), "--data",
                        str(generated_split), "--names", "truth", "empty", "--resamples", "300",
                        "--json", str(tmp_path / "c.json"), "--plot", str(tmp_path / "c.png")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "empty  vs  truth" in r.stdout and "immovable_accuracy" in r.stdout
    assert json.loads((tmp_path / "c.json").read_text())["protocol"] == "scod-compare-1"
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_file_for_another_split_is_one_error_line(files, generated_split, tmp_path):
    truth, _ = files
    other = tmp_path / "other.jsonl"
    other.write_text(truth.read_text().replace("/test-id/", "/val/"))
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "compare", str(truth), str(other), "--data",
                        str(generated_split)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "wrong split" in r.stderr


def test_each_method_is_listed_with_its_own_values_and_intervals(files, generated_split):
    truth, empty = files
    rep = compare_methods([truth, empty], generated_split, ["truth", "empty"],
                          CompareConfig(BootstrapConfig(resamples=200)))
    own = {m["name"]: m for m in rep["methods"]}
    assert own["truth"]["metrics"]["movable_iou"] == 1.0 and own["truth"]["ci"]["movable_iou"] == [1.0, 1.0]
    assert own["empty"]["metrics"]["immovable_accuracy"] == 0.0
    from scod_bench.evaluation.compare import format_comparison

    text = format_comparison(rep)
    assert "each method (95 % CI):" in text and "truth (reference)" in text and "1.000 [1.000, 1.000]" in text


def test_the_reference_can_be_any_method_by_name(files, generated_split):
    truth, empty = files
    rep = compare_methods([truth, empty], generated_split, ["truth", "empty"],
                          CompareConfig(BootstrapConfig(resamples=200), reference="empty"))
    assert rep["reference"] == "empty" and [m["name"] for m in rep["methods"]] == ["empty", "truth"]
    c = rep["comparisons"][0]
    assert (c["a"], c["b"]) == ("empty", "truth") and c["metrics"]["immovable_accuracy"]["delta"] == 1.0
    with pytest.raises(EvaluationError, match="--reference 'mine' is none of the compared methods"):
        compare_methods([truth, empty], generated_split, ["truth", "empty"], CompareConfig(reference="mine"))
