"""Leaderboard: schema, submit (evaluated, never trusted), duplicates, version checks, locking, rendering."""

import copy
import json
import subprocess
import sys
from pathlib import Path

import pytest

from scod_bench.evaluation.evaluate import load_ground_truth
from scod_bench.evaluation.leaderboard import (
    LeaderboardError,
    Method,
    Submission,
    load,
    new_leaderboard,
    render,
    render_html,
    render_markdown,
    submit,
    validate,
)
from scod_bench.evaluation.predictions import PredictionWriter

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def preds(generated_split, tmp_path_factory):
    """Ground-truth predictions, all-empty masks and all-full masks."""
    import numpy as np

    gt = load_ground_truth(generated_split)
    d = tmp_path_factory.mktemp("preds")
    with PredictionWriter(d / "gt.jsonl") as w:
        for i, tid in enumerate(gt.ids):
            w.add(tid, gt.mask(i, 0), gt.mask(i, 1))
    for name, fill in (("empty", False), ("full", True)):
        m = np.full(gt.shape, fill)
        with PredictionWriter(d / f"{name}.jsonl") as w:
            for tid in gt.ids:
                w.add(tid, m, m)
    return d


def _sub(preds, data, name="oracle", file="gt.jsonl"):
    return Submission(preds / file, data, Method(name, "test method", "https://example.org/code", 1234), "ci", "")


def test_committed_leaderboard_validates_and_holds_the_paper_rows():
    doc = load(REPO / "leaderboard" / "leaderboard.json")
    reported = [e for e in doc["entries"] if e["kind"] == "reported"]
    assert {(e["method"]["name"], e["dataset"]["split"]) for e in reported} == {
        ("FlowNet (paper)", "test-id"), ("RAFT (paper)", "test-id"),
        ("FlowNet (paper)", "test-gen"), ("RAFT (paper)", "test-gen")}
    raft_id = next(e for e in reported if e["method"]["name"] == "RAFT (paper)" and e["dataset"]["split"] == "test-id")
    assert raft_id["metrics"]["movable_iou"]["value"] == 0.97
    assert all("not reproduced here" in e["notes"] for e in reported)


def test_committed_renderings_are_up_to_date():
    doc = load(REPO / "leaderboard" / "leaderboard.json")
    assert (REPO / "leaderboard" / "README.md").read_text() == render(doc, "md")
    assert (REPO / "leaderboard" / "index.html").read_text() == render(doc, "html")


def test_repo_schema_is_the_packaged_schema():
    assert json.loads((REPO / "leaderboard" / "schema.json").read_text())["title"] == "scod-bench leaderboard"


@pytest.mark.parametrize("field, value, where", [
    ("date", "yesterday", "entries/0/date"),
    ("url", "not a uri", "entries/0/method/url"),
    ("kind", "claimed", "entries/0/kind"),
])
def test_schema_checks_formats_and_enums(field, value, where):
    doc = new_leaderboard()
    e = doc["entries"][0]
    (e["method"] if field == "url" else e)[field] = value
    with pytest.raises(LeaderboardError, match=where):
        validate(doc)


def test_evaluated_entries_must_carry_hashes():
    doc = new_leaderboard()
    e = copy.deepcopy(doc["entries"][0])
    e["kind"] = "evaluated"
    doc["entries"].append(e)
    with pytest.raises(LeaderboardError, match="entries/4"):
        validate(doc)


def test_submit_scores_the_predictions_itself(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    entry = submit(_sub(preds, generated_split, file="empty.jsonl"), lb)
    assert entry["metrics"]["free_space_accuracy"]["value"] == 1.0
    assert entry["metrics"]["immovable_accuracy"]["value"] == 0.0
    doc = load(lb)
    assert doc["entries"][-1] == entry and len(doc["entries"]) == 5  # 4 paper rows + this one


def test_an_exact_duplicate_is_refused(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split), lb)
    before = lb.read_bytes()
    with pytest.raises(LeaderboardError, match="already on"):
        submit(_sub(preds, generated_split, name="renamed"), lb)
    assert lb.read_bytes() == before


def test_a_leaderboard_of_another_version_refuses_the_submission(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    lb.write_text(json.dumps(new_leaderboard(version="v2")))
    with pytest.raises(LeaderboardError, match="ranks scod-bench v2 but --data holds scod-bench v1"):
        submit(_sub(preds, generated_split), lb)


def test_two_concurrent_submits_both_land(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    cmd = [sys.executable, "-m", "scod_bench.cli", "submit", "--data", str(generated_split), "--leaderboard", str(lb)]
    procs = [subprocess.Popen(cmd + [str(preds / f), "--name", f], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for f in ("gt.jsonl", "empty.jsonl")]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert "movable IoU 1.000 [1.000, 1.000], immovable acc 100.0 %" in outs[0][0]  # the ground truth's scores
    names = {e["method"]["name"] for e in load(lb)["entries"] if e["kind"] == "evaluated"}
    assert names == {"gt.jsonl", "empty.jsonl"}


def test_html_escapes_every_text_field(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, name="<script>alert(1)</script>"), lb)
    page = render_html(load(lb))
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "<script>alert" not in page
    assert page.count("<script>") == 1  # only the page's own inline sorter
    assert "src=" not in page and "http://" not in page.replace("https://example.org/code", "")


def test_markdown_has_one_table_per_split_and_sorts_by_the_chosen_metric(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, name="empty", file="empty.jsonl"), lb)
    submit(_sub(preds, generated_split, name="full", file="full.jsonl"), lb)
    doc = load(lb)
    by_immovable = render_markdown(doc, "immovable_accuracy")
    assert "## test-id (mini, 4 tuples)" in by_immovable and "## test-gen" in by_immovable
    assert by_immovable.index("[full]") < by_immovable.index("[empty]")
    by_free = render_markdown(doc, "free_space_accuracy")
    assert by_free.index("[empty]") < by_free.index("[full]")
    with pytest.raises(LeaderboardError, match="--sort"):
        render_markdown(doc, "speed")


def test_cli_leaderboard_writes_html(tmp_path):
    out = tmp_path / "index.html"
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "leaderboard", "--format", "html", "--out", str(out),
                        "--leaderboard", str(REPO / "leaderboard" / "leaderboard.json")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert out.read_text().startswith("<!DOCTYPE html>")
