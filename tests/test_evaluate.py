"""The standard evaluator on a freshly generated split: exact scores for known predictions, clear errors."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from corrupting import flip_middle_byte

from scod_bench.core.errors import ScodError
from scod_bench.evaluation.evaluate import EvaluationError, evaluate, format_report, load_ground_truth
from scod_bench.evaluation.metrics import OutcomeRule
from scod_bench.evaluation.predictions import PredictionError, PredictionWriter, load_schema
from scod_bench.evaluation.rle import encode

COVERAGE_STATS = Path(__file__).parent / "data" / "mask_coverage_v1_mini.json"
HEADLINE = ("movable_iou", "immovable_accuracy", "free_space_accuracy")


@pytest.fixture(scope="module")
def gt(generated_split):
    return load_ground_truth(generated_split)


def _write(path, gt, masks=None, outcome=None, swapped=False, ids=None):
    """Predictions from ``masks(i) -> (m1, m2)`` (default: the ground truth)."""
    masks = masks or (lambda i: (gt.mask(i, 0), gt.mask(i, 1)))
    with PredictionWriter(path) as w:
        for i, tid in enumerate(ids or gt.ids):
            m1, m2 = masks(i % len(gt.ids))
            w.add(tid, m1, m2, outcome(i) if outcome else None, (m2, m1) if swapped else None)
    return path


def _lines(path):
    return Path(path).read_text().splitlines()


def test_ground_truth_scored_as_predictions_gives_one_on_every_metric(gt, tmp_path):
    rep = evaluate(_write(tmp_path / "p.jsonl", gt, swapped=True), gt)
    assert set(gt.truth.tolist()) == {0, 1, 2}  # every outcome present
    for name, m in rep["metrics"].items():
        assert m["value"] == 1.0, name
        assert m["ci"] == [1.0, 1.0], name
    assert np.trace(np.array(rep["confusion"]["matrix"])) == len(gt.ids)


def test_outcome_thresholds_sit_inside_the_measured_v1_coverage():
    """tests/data/mask_coverage_v1_mini.json is `python bench/mask_coverage.py` on all v1 mini splits."""
    stats = json.loads(COVERAGE_STATS.read_text())
    rule = OutcomeRule()
    assert {s["split"] for s in stats["splits"]} == {"train", "val", "test-id", "test-gen", "test-gen-scene",
                                                    "test-gen-object", "test-gen-fov"}
    for s in stats["splits"]:
        c = s["coverage"]
        assert c["identical"]["max"] == 0.0 and c["different"]["min"] == 1.0, s["split"]
        assert c["moved"]["min"] > 2 * rule.identical_below, s["split"]
        assert c["moved"]["max"] < rule.different_above / 2, s["split"]
        assert set(s["ground_truth_as_predictions"].values()) == {1.0}, s["split"]


def test_empty_masks_score_free_space_only(gt, tmp_path):
    z = np.zeros(gt.shape, bool)
    rep = evaluate(_write(tmp_path / "p.jsonl", gt, masks=lambda i: (z, z)), gt)
    m = rep["metrics"]
    assert m["free_space_accuracy"]["value"] == 1.0
    assert m["immovable_accuracy"]["value"] == 0.0
    assert m["movable_iou"]["value"] == 0.0  # moved truth is never empty


def test_full_masks_score_immovable_only(gt, tmp_path):
    one = np.ones(gt.shape, bool)
    rep = evaluate(_write(tmp_path / "p.jsonl", gt, masks=lambda i: (one, one)), gt)
    m = rep["metrics"]
    assert (m["free_space_accuracy"]["value"], m["immovable_accuracy"]["value"]) == (0.0, 1.0)
    moved = np.flatnonzero(gt.truth == 2)
    expect = np.mean([0.5 * (gt.mask(i, 0).mean() + gt.mask(i, 1).mean()) for i in moved])
    assert m["movable_iou"]["value"] == pytest.approx(expect)


def test_outcome_field_overrides_the_masks(gt, tmp_path):
    z = np.zeros(gt.shape, bool)
    rep = evaluate(_write(tmp_path / "p.jsonl", gt, masks=lambda i: (z, z), outcome=lambda i: "different"), gt)
    assert rep["metrics"]["immovable_accuracy"]["value"] == 1.0
    assert rep["metrics"]["free_space_accuracy"]["value"] == 0.0
    assert rep["predictions"]["outcome_from_field"] == len(gt.ids)


def test_swap_consistency_is_low_when_masks_do_not_swap(gt, tmp_path):
    one, z = np.ones(gt.shape, bool), np.zeros(gt.shape, bool)
    path = tmp_path / "p.jsonl"
    with PredictionWriter(path) as w:
        for tid in gt.ids:
            w.add(tid, one, z, swapped=(one, z))  # swapped output should have been (z, one)
    m = evaluate(path, gt)["metrics"]
    assert m["swap_mask_consistency"]["value"] == 0.0
    assert m["swap_outcome_consistency"]["value"] == 1.0


def test_report_lists_breakdowns_and_versions(gt, tmp_path):
    rep = evaluate(_write(tmp_path / "p.jsonl", gt), gt)
    assert rep["dataset"]["version"] == "v1" and rep["dataset"]["split"] == "test-id"
    assert rep["evaluator"]["protocol"] == "scod-eval-1"
    assert set(rep["breakdown"]) == {"scene_family", "palette", "object_set", "fov_deg", "moved_size"}
    assert sum(b["movable_iou"]["n"] for b in rep["breakdown"]["moved_size"].values()) == int((gt.truth == 2).sum())
    text = format_report(rep)
    assert "movable_iou" in text and "confusion" in text


def test_predictions_written_by_the_helper_validate_against_the_schema(gt, tmp_path):
    import jsonschema

    path = _write(tmp_path / "p.jsonl", gt, outcome=lambda i: "moved", swapped=True)
    validator = jsonschema.Draft202012Validator(load_schema())
    for line in _lines(path):
        validator.validate(json.loads(line))


def _edit(path, fn):
    lines = _lines(path)
    Path(path).write_text("".join(x + "\n" for x in fn(lines)))
    return path


def _bad_cases(gt):
    full = encode(np.zeros((64, 64), bool))
    return {
        "missing": (lambda ls: ls[:-1], f"1 of {len(gt.ids)} ids have no prediction"),
        "unknown": (lambda ls: ls + [ls[0].replace(gt.ids[0], "v1/test-id/999999")], "unknown id 'v1/test-id/999999'"),
        "duplicate": (lambda ls: ls + [ls[1]], f"duplicate id '{gt.ids[1]}' \\(first on line 2\\)"),
        "wrong-size": (lambda ls: [ls[0].split('"mask1"')[0] + '"mask1":' + json.dumps(full) + ',"mask2"'
                                   + ls[0].split('"mask2"')[1]] + ls[1:], "line 1 .*mask1: RLE size 64x64"),
        "malformed": (lambda ls: [ls[0].replace('"counts":"', '"counts":"~~', 1)] + ls[1:],
                      "line 1 .*outside the COCO RLE alphabet"),
        "non-json": (lambda ls: ls[:1] + ["{not json"] + ls[1:], "line 2: not valid JSON"),
        "wrong-split": (lambda ls: [x.replace("v1/test-id/", "v1/test-gen/") for x in ls],
                        "is not from v1/test-id .*wrong split or dataset version"),
        "empty": (lambda ls: [], "is empty"),
    }


@pytest.mark.parametrize("case", ["missing", "unknown", "duplicate", "wrong-size", "malformed", "non-json",
                                  "wrong-split", "empty"])
def test_bad_predictions_raise_an_error_naming_line_or_id(gt, tmp_path, case):
    edit, message = _bad_cases(gt)[case]
    path = _edit(_write(tmp_path / "p.jsonl", gt), edit)
    with pytest.raises(PredictionError, match=message):
        evaluate(path, gt)


def test_cli_evaluate_prints_a_table_and_writes_json(generated_split, gt, tmp_path):
    preds = _write(tmp_path / "p.jsonl", gt)
    out = tmp_path / "report.json"
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "evaluate", str(preds), "--data", str(generated_split),
                        "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "free_space_accuracy" in r.stdout
    assert json.loads(out.read_text())["metrics"]["accuracy"]["value"] == 1.0


def test_cli_evaluate_bad_input_is_one_line_and_nonzero(generated_split, gt, tmp_path):
    preds = _edit(_write(tmp_path / "p.jsonl", gt), lambda ls: ls + [ls[0]])
    out = tmp_path / "report.json"
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "evaluate", str(preds), "--data", str(generated_split),
                        "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[0].startswith("scod-bench evaluate: error: line 5: duplicate id")
    assert not out.exists()


def test_a_corrupted_split_file_is_refused(generated_split, gt, tmp_path):
    copy = tmp_path / "split"
    shutil.copytree(generated_split, copy)
    shard = sorted((copy / "data").glob("*.parquet"))[0]
    flip_middle_byte(shard)
    with pytest.raises(EvaluationError, match="sha256 mismatch"):
        evaluate(_write(tmp_path / "p.jsonl", gt), copy)


def _hostile_copy(generated_split, tmp_path):
    out = tmp_path / "split"
    shutil.copytree(generated_split, out)
    return out


@pytest.mark.parametrize("where", ["../outside/x.parquet", "/etc/hostname", "data/../../x.parquet", "README.md"])
def test_a_manifest_path_outside_the_split_data_is_refused_before_anything_is_read(generated_split, tmp_path,
                                                                                   where):
    from scod_bench.data.torch_dataset import SCODDataset

    split = _hostile_copy(generated_split, tmp_path)
    m = json.loads((split / "manifest.json").read_text())
    m["files"][0]["path"] = where
    (split / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(EvaluationError, match="refusing this manifest"):
        load_ground_truth(split, verify_files=False)
    with pytest.raises(ScodError, match="refusing this manifest"):
        SCODDataset(split)


def test_a_shard_the_manifest_does_not_list_is_refused_by_the_evaluator_and_the_loader(generated_split, tmp_path):
    from scod_bench.data.torch_dataset import SCODDataset

    split = _hostile_copy(generated_split, tmp_path)
    first = sorted((split / "data").glob("*.parquet"))[0]
    shutil.copy(first, split / "data" / "extra.parquet")
    with pytest.raises(EvaluationError, match=r"1 shard\(s\) manifest.json does not list \(data/extra.parquet\)"):
        load_ground_truth(split)
    with pytest.raises(ScodError, match="does not list"):
        SCODDataset(split)


@pytest.mark.parametrize("text, says", [("{not json", "is not readable JSON"), ('{"version": "v1"}', "lists no files"),
                                        ('{"files": [1]}', "files\\[0\\] is not an object"), ("[]", "lists no files")])
def test_a_broken_manifest_is_one_line_naming_the_problem(generated_split, tmp_path, text, says):

    split = _hostile_copy(generated_split, tmp_path)
    (split / "manifest.json").write_text(text)
    with pytest.raises(EvaluationError, match=says):
        load_ground_truth(split)


def test_a_damaged_shard_under_no_verify_is_one_line_not_a_traceback(generated_split, tmp_path):

    split = _hostile_copy(generated_split, tmp_path)
    shard = sorted((split / "data").glob("*.parquet"))[0]
    shard.write_bytes(shard.read_bytes()[:-1])  # the footer's last byte gone
    with pytest.raises(EvaluationError, match="is not a readable split shard"):
        load_ground_truth(split, verify_files=False)


def test_evaluate_json_into_a_directory_is_refused_before_scoring(generated_split, tmp_path):
    out = tmp_path / "report"
    out.mkdir()
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "evaluate", str(tmp_path / "none.jsonl"),
                        "--data", str(generated_split), "--json", str(out)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and "is a directory; give the path of a file to write" in r.stderr and not r.stdout


@pytest.mark.parametrize("tid", ["x" * 10_000_000, "v1/test-id/\x00\n\x1b[31mred"])
def test_an_echoed_id_is_quoted_and_cut_to_one_short_line(generated_split, tmp_path, tid):
    preds = tmp_path / "p.jsonl"
    preds.write_text(json.dumps({"id": tid, "mask1": {}, "mask2": {}}) + "\n")
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "evaluate", str(preds), "--data", str(generated_split)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and len(r.stderr) < 400, r.stderr[:300]
    assert "\x1b" not in r.stderr and "\x00" not in r.stderr
