"""``scod-bench evaluate-all`` and ``evaluate --per-tuple``: several splits in one command, per-tuple records."""

import json
import shutil
import subprocess
import sys

import pytest

from scod_bench.evaluation.evaluate import load_ground_truth
from scod_bench.evaluation.predictions import PredictionWriter


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "scod_bench.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=300)


@pytest.fixture(scope="module")
def data_root(generated_split, tmp_path_factory):
    """DATA/test-id (the shared 4-tuple split) and DATA/test-gen (3 tuples made here)."""
    from scod_bench.generation.generate import GenerateRequest, generate_split
    from scod_bench.generation.splits import load_spec

    root = tmp_path_factory.mktemp("data")
    shutil.copytree(generated_split, root / "test-id")
    generate_split(GenerateRequest(load_spec("test-gen"), "mini", 3, root / "test-gen"), progress=False)
    return root


def _truth_predictions(split_dir, path, wrong_first=False):
    """The ground truth as predictions (optionally the first tuple's masks swapped for empty ones)."""
    gt = load_ground_truth(split_dir)
    with PredictionWriter(path) as w:
        for i, tid in enumerate(gt.ids):
            m1, m2 = gt.mask(i, 0), gt.mask(i, 1)
            w.add(tid, m1 & False if wrong_first and i == 0 else m1, m2 & False if wrong_first and i == 0 else m2)
    return path


def test_each_file_is_scored_on_the_split_its_ids_name_in_table_order(data_root, tmp_path):
    gen = _truth_predictions(data_root / "test-gen", tmp_path / "mine-gen.jsonl")
    tid = _truth_predictions(data_root / "test-id", tmp_path / "mine-id.jsonl")
    res = run_cli("evaluate-all", gen, tid, "--data", data_root, "--json", tmp_path / "all.json")
    assert res.returncode == 0, res.stderr
    rows = [line.split()[0] for line in res.stdout.splitlines()[1:3]]
    assert rows == ["test-id", "test-gen"]
    assert "not given: test-gen-scene, test-gen-object, test-gen-fov" in res.stdout
    doc = json.loads((tmp_path / "all.json").read_text())
    assert list(doc["splits"]) == ["test-id", "test-gen"]
    assert doc["splits"]["test-gen"]["dataset"]["size"] == 3
    assert all(r["metrics"]["free_space_accuracy"]["value"] in (1.0, None) for r in doc["splits"].values())


def test_per_tuple_records_list_every_tuple_in_split_order(data_root, tmp_path):
    preds = _truth_predictions(data_root / "test-id", tmp_path / "p.jsonl", wrong_first=True)
    res = run_cli("evaluate", preds, "--data", data_root / "test-id", "--json", tmp_path / "r.json", "--per-tuple")
    assert res.returncode == 0, res.stderr
    tuples = json.loads((tmp_path / "r.json").read_text())["tuples"]
    gt = load_ground_truth(data_root / "test-id")
    assert [t["id"] for t in tuples] == list(gt.ids)
    assert tuples[1]["pair_iou"] == 1.0 and tuples[1]["truth"] == tuples[1]["pred"]
    first = tuples[0]
    assert first["truth"] in ("identical", "different", "moved") and first["swap_mask_iou"] is None
    assert {"scene_family", "palette", "object_set", "fov_deg", "moved_size"} <= set(first)


def test_per_tuple_without_a_json_report_is_refused(data_root, tmp_path):
    preds = _truth_predictions(data_root / "test-id", tmp_path / "p.jsonl")
    res = run_cli("evaluate", preds, "--data", data_root / "test-id", "--per-tuple")
    assert res.returncode == 2 and "pass --json OUT too" in res.stderr


def test_a_split_that_data_lacks_is_named_with_the_command_that_makes_it(data_root, tmp_path):
    preds = _truth_predictions(data_root / "test-id", tmp_path / "p.jsonl")
    empty = tmp_path / "empty"
    empty.mkdir()
    res = run_cli("evaluate-all", preds, "--data", empty, "--json", tmp_path / "out.json")
    assert res.returncode == 2
    assert f"{empty}/test-id is not a split directory" in res.stderr and "generate --split test-id" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not (tmp_path / "out.json").exists()


def test_two_files_on_one_split_are_refused(data_root, tmp_path):
    a = _truth_predictions(data_root / "test-id", tmp_path / "a.jsonl")
    b = _truth_predictions(data_root / "test-id", tmp_path / "b.jsonl")
    res = run_cli("evaluate-all", a, b, "--data", data_root)
    assert res.returncode == 2 and "are both predictions on test-id" in res.stderr


def test_a_file_that_is_not_predictions_is_named(data_root, tmp_path):
    other = tmp_path / "other.jsonl"
    other.write_text('{"name": "x"}\n')
    res = run_cli("evaluate-all", other, "--data", data_root)
    assert res.returncode == 2 and "is not a tuple id" in res.stderr and str(other) in res.stderr


def test_with_a_leaderboard_every_split_is_submitted_after_every_file_is_scored(data_root, tmp_path):
    from scod_bench.evaluation.leaderboard import load

    tid = _truth_predictions(data_root / "test-id", tmp_path / "a.jsonl")
    gen = _truth_predictions(data_root / "test-gen", tmp_path / "b.jsonl")
    lb = tmp_path / "lb.json"
    res = run_cli("evaluate-all", tid, gen, "--data", data_root, "--leaderboard", lb, "--name", "mine",
                  "--training-data", "none")
    assert res.returncode == 0, res.stderr
    mine = [e for e in load(lb)["entries"] if e["method"]["name"] == "mine"]
    assert sorted(e["dataset"]["split"] for e in mine) == ["test-gen", "test-id"]
    assert res.stdout.count("added 'mine'") == 2


def test_a_leaderboard_without_a_name_is_refused_and_nothing_is_written(data_root, tmp_path):
    tid = _truth_predictions(data_root / "test-id", tmp_path / "a.jsonl")
    res = run_cli("evaluate-all", tid, "--data", data_root, "--leaderboard", tmp_path / "lb.json")
    assert res.returncode == 2 and "pass --name" in res.stderr and not (tmp_path / "lb.json").exists()


def test_predict_over_several_splits_writes_one_file_per_split_that_evaluate_all_reads(data_root, tmp_path):
    from pathlib import Path

    ckpt = Path(__file__).resolve().parents[1] / "baselines" / "checkpoints" / "naive.pt"
    out = tmp_path / "preds"
    res = run_cli("predict", "--checkpoint", ckpt, "--data", data_root / "test-id", data_root / "test-gen",
                  "--out", out, "--quiet")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["test-gen.jsonl", "test-id.jsonl"]
    ev = run_cli("evaluate-all", *sorted(out.iterdir()), "--data", data_root)
    assert ev.returncode == 0 and [x.split()[0] for x in ev.stdout.splitlines()[1:3]] == ["test-id", "test-gen"]
    bad = run_cli("predict", "--checkpoint", ckpt, "--data", data_root / "test-id", data_root / "test-gen",
                  "--out", tmp_path / "one.jsonl")
    assert bad.returncode == 2 and "--out is a directory" in bad.stderr and not (tmp_path / "one.jsonl").exists()


def test_predict_over_several_splits_refuses_a_manifest_whose_split_name_is_a_path(data_root, tmp_path):
    import json
    from pathlib import Path

    evil = tmp_path / "evil"
    shutil.copytree(data_root / "test-gen", evil)
    m = json.loads((evil / "manifest.json").read_text())
    m["split"] = "../../outside"
    (evil / "manifest.json").write_text(json.dumps(m))
    ckpt = Path(__file__).resolve().parents[1] / "baselines" / "checkpoints" / "naive.pt"
    res = run_cli("predict", "--checkpoint", ckpt, "--data", data_root / "test-id", evil, "--out", tmp_path / "p",
                  "--quiet")
    assert res.returncode == 2 and "not a split name" in res.stderr
    assert not (tmp_path / "outside.jsonl").exists() and not (tmp_path / "p").exists()


def test_an_entry_submitted_by_evaluate_all_is_the_entry_submit_makes(data_root, tmp_path):
    from scod_bench.evaluation.leaderboard import load

    tid = _truth_predictions(data_root / "test-id", tmp_path / "a.jsonl")
    fields = ["--name", "mine", "--training-data", "none"]
    assert run_cli("evaluate-all", tid, "--data", data_root, "--leaderboard", tmp_path / "all.json", *fields).returncode == 0
    assert run_cli("submit", tid, "--data", data_root / "test-id", "--leaderboard", tmp_path / "one.json",
                   *fields).returncode == 0
    (a,), (b,) = ([e for e in load(tmp_path / n)["entries"] if e["method"]["name"] == "mine"]
                  for n in ("all.json", "one.json"))
    assert {k: v for k, v in a.items() if k != "date"} == {k: v for k, v in b.items() if k != "date"}


def test_a_leaderboard_with_no_verify_is_refused_before_scoring(data_root, tmp_path):
    tid = _truth_predictions(data_root / "test-id", tmp_path / "a.jsonl")
    res = run_cli("evaluate-all", tid, "--data", data_root, "--leaderboard", tmp_path / "lb.json", "--name", "mine",
                  "--training-data", "none", "--no-verify")
    assert res.returncode == 2 and "drop --no-verify" in res.stderr and not (tmp_path / "lb.json").exists()
