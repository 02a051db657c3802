"""Leaderboard: schema, submit (evaluated, never trusted), tracks, releases, duplicates, version checks, locking,
rendering (main table, ablations page)."""

import copy
import dataclasses
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from scod_bench.evaluation.evaluate import load_ground_truth
from scod_bench.evaluation.leaderboard import (
    MIGRATED_TRAINING_DATA,
    LeaderboardError,
    Method,
    Retirement,
    Submission,
    entry_roles,
    load,
    main_table,
    new_leaderboard,
    render,
    render_html,
    render_markdown,
    retire,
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


def _sub(preds, data, name="oracle", file="gt.jsonl", training_data=("train",), **kw):
    return Submission(preds / file, data, Method(name, "test method", "https://example.org/code", 1234), "ci", "",
                      training_data, **kw)


def test_committed_leaderboard_validates_and_holds_the_paper_rows():
    doc = load(REPO / "leaderboard" / "leaderboard.json")
    reported = [e for e in doc["entries"] if e["kind"] == "reported"]
    assert {(e["method"]["name"], e["dataset"]["split"]) for e in reported} == {
        ("FlowNet (paper)", "test-id"), ("RAFT (paper)", "test-id"),
        ("FlowNet (paper)", "test-gen"), ("RAFT (paper)", "test-gen")}
    raft_id = next(e for e in reported if e["method"]["name"] == "RAFT (paper)" and e["dataset"]["split"] == "test-id")
    assert raft_id["metrics"]["movable_iou"]["value"] == 0.97
    assert all("not reproduced here" in e["notes"] for e in reported)


def test_committed_renderings_are_up_to_date(monkeypatch):
    monkeypatch.chdir(REPO)  # rendered by `scod-bench leaderboard --leaderboard leaderboard/leaderboard.json` here
    path = Path("leaderboard/leaderboard.json")
    doc = load(path)
    assert (REPO / "leaderboard" / "README.md").read_text() == render(doc, "md", path=path)
    assert (REPO / "leaderboard" / "ablations.md").read_text() == render(doc, "md", path=path, page="ablations")
    assert (REPO / "leaderboard" / "index.html").read_text() == render(doc, "html", path=path)


def test_committed_main_table_has_one_row_per_baseline_and_no_ablation():
    doc = load(REPO / "leaderboard" / "leaderboard.json")
    rows = main_table(doc)
    assert sorted(e["method"]["short_name"] for r in rows for e in list(r["entries"].values())[:1]) == [
        "FlowNet-S-mask small + |Δ|", "RAFT-mask small + |Δ|", "RAFT-mask small + |Δ| + refiner", "aligned subtraction",
        "diff-unet small + outcome", "naive subtraction"]
    assert not any(e["ablation"] for r in rows for e in r["entries"].values())
    main_md = render_markdown(doc).split("## Method details")[0]
    for e in doc["entries"]:
        if e["ablation"]:
            assert f"[{e['method']['short_name']}]".replace("|", "\\|") not in main_md


def test_every_checkpoint_a_committed_entry_names_is_shipped_or_says_how_to_get_it_back():
    doc = load(REPO / "leaderboard" / "leaderboard.json")
    for e in doc["entries"]:
        for name in set(re.findall(r"baselines/checkpoints/([\w.-]+\.pt)", e["notes"] or "")):
            if not (REPO / "baselines" / "checkpoints" / name).is_file():
                assert e["ablation"] and re.search(rf"sha256 [0-9a-f]{{64}}\), retired .*git show [0-9a-f]{{7,}}:"
                                                   rf"baselines/checkpoints/{re.escape(name)}", e["notes"]), (
                    e["method"]["name"], name)


def test_committed_entries_state_track_training_data_and_release():
    from scod_bench.data.release import entry_revision, load_release, official_train

    doc, pinned = load(REPO / "leaderboard" / "leaderboard.json"), load_release("v1")["splits"]
    for e in doc["entries"]:
        if e["kind"] == "reported":
            assert (e["track"], e["training_data"], e["release"]) == (None, None, None)
        else:
            assert e["release"] in ("v1 r1", "v1 r2") and isinstance(e["training_data"], list)
            if e["release"] == "v1 r2":  # scored on a split the release now pins as revision 2
                assert entry_revision(pinned[e["dataset"]["split"]][e["dataset"]["size_name"]]) == 2
            assert e["track"] == ("standard" if set(e["training_data"]) <= set(official_train("v1")) else "open")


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
    procs = [subprocess.Popen(cmd + [str(preds / f), "--name", f, "--training-data", "train"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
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


@pytest.mark.parametrize("url", ["javascript:alert(3)", "JavaScript:alert(3)", "data:text/html,<b>x</b>",
                                 "//evil.example/x", "https://example.org/\" onmouseover=\"alert(1)"])
def test_submit_refuses_a_url_that_is_not_an_http_address_and_writes_nothing(preds, generated_split, tmp_path, url):
    lb = tmp_path / "lb.json"
    sub = _sub(preds, generated_split)
    sub = dataclasses.replace(sub, method=dataclasses.replace(sub.method, url=url))
    with pytest.raises(LeaderboardError, match="--url must be an http:// or https:// address"):
        submit(sub, lb)
    assert not lb.exists() and not (tmp_path / "scores").exists()


def test_a_stored_javascript_url_renders_as_text_not_a_link(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split), lb)
    doc = load(lb)
    for e in doc["entries"]:
        if e["kind"] == "evaluated":
            e["method"]["url"] = "javascript:alert(3)"  # a leaderboard file written by hand or another tool
    page, md = render_html(doc), render_markdown(doc, main_size="mini")  # details of the mini entries
    assert 'href="javascript' not in page and "code (not linked): javascript:alert(3)" in page
    assert "<javascript:" not in md and "code (not linked): javascript:alert(3)" in md


def test_a_markdown_link_in_a_short_name_stays_text(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    sub = _sub(preds, generated_split, name="a method with a long name that needs a short one in the tables")
    submit(dataclasses.replace(sub, method=dataclasses.replace(sub.method, short_name="[click](https://evil.example)")),
           lb)
    md = render_markdown(load(lb), page="ablations") + render_markdown(load(lb))
    assert "[click](https://evil.example)" not in md
    assert "\\[click\\](https://evil.example)" in md


def test_entries_of_two_release_revisions_are_never_ranked_in_one_table(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, name="older", file="empty.jsonl"), lb)
    submit(_sub(preds, generated_split, name="newer", file="full.jsonl"), lb)
    doc = load(lb)
    for e, release in zip(doc["entries"][-2:], ("v1 r1", "v1 r2")):
        e["release"] = release
    md = render_markdown(doc, page="ablations")
    r2, r1 = md.index("## test-id (mini, 4 tuples, v1 r2)"), md.index("## test-id (mini, 4 tuples, v1 r1)")
    assert r2 < md.index("[newer]") < r1 < md.index("[older]")  # the newest revision's table first


def test_markdown_has_one_table_per_split_and_sorts_by_the_chosen_metric(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, name="empty", file="empty.jsonl"), lb)
    submit(_sub(preds, generated_split, name="full", file="full.jsonl"), lb)
    doc = load(lb)
    by_immovable = render_markdown(doc, "immovable_accuracy", page="ablations")
    assert "## test-id (mini, 4 tuples)" in by_immovable and "## test-gen" in by_immovable
    assert by_immovable.index("[full]") < by_immovable.index("[empty]")
    by_free = render_markdown(doc, "free_space_accuracy", page="ablations")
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


# ---------------------------------------------------------------- per-tuple scores, compare --leaderboard, marks


def test_submit_keeps_per_tuple_scores_that_reproduce_the_entry(preds, generated_split, tmp_path):
    from scod_bench.data.manifest import sha256_of
    from scod_bench.evaluation.tuple_scores import read_scores

    lb = tmp_path / "lb.json"
    entry = submit(_sub(preds, generated_split, "empty masks", "empty.jsonl"), lb)
    path = tmp_path / entry["scores"]["path"]
    assert entry["scores"]["path"].startswith("scores/test-id-mini-empty-masks-") and path.is_file()
    assert sha256_of(path) == entry["scores"]["sha256"]
    scores, meta = read_scores(path)
    gt = load_ground_truth(generated_split)
    assert scores.ids == gt.ids and list(scores.truth) == list(gt.truth)
    assert meta["manifest_sha256"] == entry["dataset"]["manifest_sha256"] and meta["method"] == "empty masks"
    free = scores.truth == 0
    assert (scores.pred[free] == scores.truth[free]).mean() == entry["metrics"]["free_space_accuracy"]["value"]
    validate(load(lb))


def test_compare_leaderboard_matches_compare_on_the_files(preds, generated_split, tmp_path):
    from scod_bench.evaluation.compare import compare_methods
    from scod_bench.evaluation.leaderboard import compare_entries

    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, "empty masks", "empty.jsonl"), lb)
    submit(_sub(preds, generated_split, "oracle", "gt.jsonl"), lb)
    stored = compare_entries(lb, "test-id", "mini", ["empty masks", "oracle"])
    files = compare_methods([preds / "empty.jsonl", preds / "gt.jsonl"], generated_split, ["empty masks", "oracle"])
    assert stored["comparisons"][0]["metrics"] == files["comparisons"][0]["metrics"]
    assert stored["comparisons"][0]["by_size"] == files["comparisons"][0]["by_size"]
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "compare", "--leaderboard", str(lb), "--split",
                        "test-id", "--size", "mini", "empty masks", "oracle"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert "oracle  vs  empty masks" in r.stdout


def test_compare_leaderboard_refuses_an_altered_scores_file_and_an_unknown_name(preds, generated_split, tmp_path):
    from scod_bench.evaluation.leaderboard import compare_entries

    lb = tmp_path / "lb.json"
    a = submit(_sub(preds, generated_split, "empty masks", "empty.jsonl"), lb)
    submit(_sub(preds, generated_split, "oracle", "gt.jsonl"), lb)
    with pytest.raises(LeaderboardError, match="entries there: 'empty masks', 'oracle'"):
        compare_entries(lb, "test-id", "mini", ["empty masks", "nobody"])
    with open(tmp_path / a["scores"]["path"], "ab") as f:
        f.write(b"x")
    with pytest.raises(LeaderboardError, match="does not match the sha256 its entry records"):
        compare_entries(lb, "test-id", "mini", ["empty masks", "oracle"])


def test_compare_leaderboard_refuses_entries_scored_on_other_content_of_the_split(preds, generated_split, tmp_path):
    import shutil

    from scod_bench.evaluation.leaderboard import compare_entries

    other = tmp_path / "other-revision"
    shutil.copytree(generated_split, other)
    m = json.loads((other / "manifest.json").read_text())
    (other / "manifest.json").write_text(json.dumps(dict(m, created="2026-01-01T00:00:00Z")))  # other content
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, "empty masks", "empty.jsonl"), lb)
    submit(_sub(preds, other, "oracle", "gt.jsonl"), lb)
    with pytest.raises(LeaderboardError, match="scored on different content of test-id \\(mini\\)"):
        compare_entries(lb, "test-id", "mini", ["empty masks", "oracle"])


def test_compare_leaderboard_finds_an_entry_by_its_short_name(preds, generated_split, tmp_path):
    from scod_bench.evaluation.leaderboard import compare_entries

    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, "empty masks", "empty.jsonl"), lb)
    long = _sub(preds, generated_split, "the oracle, a long method name needing a short one for tables", "gt.jsonl")
    submit(dataclasses.replace(long, method=dataclasses.replace(long.method, short_name="oracle")), lb)
    assert compare_entries(lb, "test-id", "mini", ["empty masks", "oracle"])["comparisons"]


def test_a_significantly_better_later_entry_is_marked_and_a_copy_is_not(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, "empty masks", "empty.jsonl"), lb)
    submit(_sub(preds, generated_split, "oracle", "gt.jsonl"), lb)
    doc = load(lb)
    md = render_markdown(doc, path=lb, page="ablations")
    assert f"scod-bench compare --leaderboard {lb} --split test-id --size mini 'empty masks' oracle" in md  # shlex
    assert "| [oracle](#a-oracle) ▲ |" in md
    assert "- ▲ oracle: Δ movable IoU +1.000" in md and "vs empty masks (the best before it)" in md
    page = render_html(doc, path=lb)
    assert 'class="mark" href="#t-test-id-mini-4-tuples-cmp-0"' in page and 'id="t-test-id-mini-4-tuples-cmp-0"' in page
    assert "▲" not in render_markdown(doc, page="ablations").split("\n", 4)[-1]  # no scores folder given: no marks

    lb2 = tmp_path / "copy" / "lb.json"
    submit(_sub(preds, generated_split, "oracle", "gt.jsonl"), lb2)
    doc2 = load(lb2)
    doc2["entries"].append(dict(copy.deepcopy(doc2["entries"][-1]), date="2030-01-01T00:00:00+00:00",
                                method=dict(doc2["entries"][-1]["method"], name="oracle again")))
    assert "▲" not in render_markdown(doc2, path=lb2, page="ablations").split("\n", 4)[-1]


def test_html_has_a_split_selector_a_chart_per_split_and_test_id_first(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, "oracle", "gt.jsonl"), lb)
    page = render_html(load(lb), path=lb)
    assert '<select id="split-select">' in page
    sections = re.findall(r'<section class="split" id="([^"]+)"', page)
    assert sections[0] == "t-test-id-mini-4-tuples" and "t-test-gen" in sections
    assert '<svg class="chart"' in page and 'data-method="oracle" data-v="1.000000"' in page
    assert "<script src" not in page and "http://" not in page.replace("https://example.org/code", "")


def test_backfill_attaches_scores_to_an_entry_submitted_without_them(preds, generated_split, tmp_path):
    from scod_bench.evaluation.leaderboard import backfill_scores, compare_entries

    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, "empty masks", "empty.jsonl"), lb)
    submit(_sub(preds, generated_split, "oracle", "gt.jsonl"), lb)
    doc = load(lb)
    old = next(e for e in doc["entries"] if e["method"]["name"] == "empty masks")
    (tmp_path / old.pop("scores")["path"]).unlink()  # as an entry from before scores were kept
    lb.write_text(json.dumps(doc, indent=1) + "\n")
    with pytest.raises(LeaderboardError, match="no entry on v1/test-id"):
        backfill_scores(preds / "full.jsonl", generated_split, lb)
    [e] = backfill_scores(preds / "empty.jsonl", generated_split, lb)
    assert e["method"]["name"] == "empty masks" and (tmp_path / e["scores"]["path"]).is_file()
    assert compare_entries(lb, "test-id", "mini", ["empty masks", "oracle"])["comparisons"][0]["metrics"]
    tampered = load(lb)
    next(x for x in tampered["entries"] if x["method"]["name"] == "oracle")["metrics"]["movable_iou"]["value"] = 0.5
    lb.write_text(json.dumps(tampered, indent=1) + "\n")
    with pytest.raises(LeaderboardError, match="re-scores 'oracle' differently"):
        backfill_scores(preds / "gt.jsonl", generated_split, lb)


# ---------------------------------------------------------------- tracks, training data, releases, short names


def test_submit_records_the_standard_track_for_official_training_data_and_no_release_for_unpinned_data(
        preds, generated_split, tmp_path):
    entry = submit(_sub(preds, generated_split), tmp_path / "lb.json")
    assert (entry["track"], entry["training_data"], entry["ablation"]) == ("standard", ["train"], False)
    assert entry["release"] is None  # a 4-tuple split in 2 shards: not the pinned mini test-id
    assert entry["method"]["short_name"] == "oracle"


def test_other_training_data_is_the_open_track_and_standard_is_refused_for_it(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    assert submit(_sub(preds, generated_split, training_data=("train", "train-dr")), lb)["track"] == "open"
    with pytest.raises(LeaderboardError, match="train-dr is not one: use --track open"):
        submit(_sub(preds, generated_split, "again", "empty.jsonl", ("train-dr",), track="standard"), lb)


def test_a_method_without_training_is_standard(preds, generated_split, tmp_path):
    entry = submit(_sub(preds, generated_split, training_data=()), tmp_path / "lb.json")
    assert (entry["track"], entry["training_data"]) == ("standard", [])


def test_submit_requires_the_training_data(preds, generated_split, tmp_path):
    with pytest.raises(LeaderboardError, match="--training-data"):
        submit(_sub(preds, generated_split, training_data=None), tmp_path / "lb.json")
    assert not (tmp_path / "lb.json").exists()


def test_the_official_training_splits_are_read_from_the_release(tmp_path):
    from scod_bench.core.errors import ScodError
    from scod_bench.data.release import official_train

    listed = json.loads((REPO / "splits" / "v1" / "release.json").read_text())["official_train"]
    assert official_train("v1") == listed and official_train("v1+res256") == listed
    bare = tmp_path / "release.json"
    bare.write_text(json.dumps({"version": "v1", "splits": {}}))
    with pytest.raises(ScodError, match="names no official training splits"):
        official_train("v1", bare)


def test_the_release_revision_is_found_from_the_pinned_shards(preds, generated_split, tmp_path, monkeypatch):
    from scod_bench.data.release import RELEASE_REVISION, load_release, matching_revision, pin_splits

    assert matching_revision(generated_split, load_release("v1")) is None
    pins = tmp_path / "splits" / "v1" / "release.json"
    pins.parent.mkdir(parents=True)
    pin_splits([generated_split], pins)
    pinned = json.loads(pins.read_text())
    pins.write_text(json.dumps(dict(pinned, official_train=["train"])))
    assert matching_revision(generated_split, load_release("v1", pins)) == RELEASE_REVISION
    monkeypatch.setenv("SCOD_SPLITS_DIR", str(tmp_path / "splits"))  # a release that pins this very split
    assert submit(_sub(preds, generated_split), tmp_path / "lb.json")["release"] == f"v1 r{RELEASE_REVISION}"


def test_a_short_name_over_40_characters_is_refused(preds, generated_split, tmp_path):
    long_name = "a method name that is much longer than forty characters"
    with pytest.raises(LeaderboardError, match="give --short-name"):
        submit(Submission(preds / "gt.jsonl", generated_split, Method(long_name), training_data=("train",)),
               tmp_path / "lb.json")
    with pytest.raises(LeaderboardError, match="is 41 characters; at most 40"):
        submit(Submission(preds / "gt.jsonl", generated_split, Method(long_name, short_name="x" * 41),
                          training_data=("train",)), tmp_path / "lb.json")
    doc = new_leaderboard()
    doc["entries"][0]["method"]["short_name"] = "x" * 41
    with pytest.raises(LeaderboardError, match="entries/0/method/short_name"):
        validate(doc)
    entry = submit(Submission(preds / "gt.jsonl", generated_split, Method(long_name, short_name="short"),
                              training_data=("train",)), tmp_path / "lb.json")
    assert (entry["method"]["name"], entry["method"]["short_name"]) == (long_name, "short")


def test_cli_submit_names_the_missing_short_name_in_one_line(preds, generated_split, tmp_path):
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "submit", str(preds / "gt.jsonl"), "--data",
                        str(generated_split), "--name", "n" * 41, "--training-data", "train", "--leaderboard",
                        str(tmp_path / "lb.json")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--short-name" in r.stderr


def test_an_ablation_is_absent_from_the_main_table_and_listed_with_the_ablations(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, "oracle", "gt.jsonl"), lb)
    submit(_sub(preds, generated_split, "empty masks", "empty.jsonl", ablation=True), lb)
    doc = load(lb)
    assert [r["name"] for r in main_table(doc, "mini")] == ["oracle"]
    main = render_markdown(doc, main_size="mini").split("## Method details")[0]
    assert "[oracle](#m-oracle)" in main and "empty masks" not in main
    abl = render_markdown(doc, page="ablations", main_size="mini")
    assert "| [empty masks](#a-empty-masks) | ablation | standard |" in abl
    page = render_html(doc, main_size="mini")
    table = page.split('<table id="main-table">')[1].split("</table>")[0]
    assert 'data-method="oracle"' in table and "empty masks" not in table


def test_an_entry_of_a_newer_release_supersedes_the_older_one(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    old = submit(_sub(preds, generated_split, "oracle", "gt.jsonl"), lb)
    doc = load(lb)
    newer = dict(copy.deepcopy(old), release="v1 r2", date="2020-01-01T00:00:00+00:00",  # older date, newer release
                 predictions_sha256="0" * 64)
    doc["entries"].append(newer)
    validate(doc)
    [row] = main_table(doc, "mini")
    assert row["entries"]["test-id"]["release"] == "v1 r2"
    assert entry_roles(doc, "mini")[id(doc["entries"][-2])] == "superseded"


def test_a_schema_1_document_is_migrated_on_load(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(Submission(preds / "gt.jsonl", generated_split, Method("m" * 45, short_name="m"), training_data=("train",)),
           lb)
    doc = json.loads(lb.read_text())
    doc["schema_version"] = 1
    for e in doc["entries"]:
        for k in ("track", "training_data", "release", "ablation"):
            del e[k]
        del e["method"]["short_name"]
        e["trained_on_official_train"] = True if e["kind"] == "evaluated" else None
    lb.write_text(json.dumps(doc))
    e = load(lb)["entries"][-1]
    assert (e["track"], e["training_data"], e["release"], e["ablation"]) == ("open", [MIGRATED_TRAINING_DATA], None,
                                                                            False)
    assert e["method"]["short_name"] == "m" * 39 + "…" and "trained_on_official_train" not in e
    assert load(lb)["schema_version"] == 2


def test_retire_flags_renames_and_notes_a_method_once(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, "oracle", "gt.jsonl"), lb)
    submit(_sub(preds, generated_split, "empty masks", "empty.jsonl"), lb)
    ret = Retirement("baselines/checkpoints/o.pt", "ab" * 32, "1234abc", ("oracle",), "oracle · old", "2026-12-18")
    [changed] = retire(ret, lb)
    assert changed["ablation"] and changed["method"]["short_name"] == "oracle · old"
    assert changed["notes"].endswith("Checkpoint baselines/checkpoints/o.pt (sha256 " + "ab" * 32 + "), retired from "
                                     "the tree on 2026-12-18: git show 1234abc:baselines/checkpoints/o.pt > o.pt")
    assert retire(dataclasses.replace(ret, short_names=("oracle · old",), rename=None), lb) == []  # noted once
    doc = load(lb)
    assert [r["name"] for r in main_table(doc, "mini")] == ["empty masks"]
    with pytest.raises(LeaderboardError, match="no entry has the short name 'oracle'"):
        retire(ret, lb)
    with pytest.raises(LeaderboardError, match="already used by 'empty masks'"):
        retire(dataclasses.replace(ret, short_names=("oracle · old",), rename="empty masks"), lb)
    assert load(lb) == doc


def test_cli_retire_reads_the_checkpoint_from_the_commit_and_refuses_a_changed_file(preds, generated_split, tmp_path):
    import hashlib

    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split, "oracle", "gt.jsonl"), lb)
    ck = tmp_path / "baselines" / "checkpoints" / "o.pt"
    ck.parent.mkdir(parents=True)
    ck.write_bytes(b"weights")
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@example.org"]
    for cmd in (["init", "-q"], ["add", "baselines"], ["commit", "-qm", "checkpoint"]):
        subprocess.run(git + cmd, cwd=tmp_path, check=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=tmp_path, capture_output=True, text=True,
                            check=True).stdout.strip()
    run = [sys.executable, "-m", "scod_bench.cli", "retire", "baselines/checkpoints/o.pt", "--commit", commit,
           "--short-name", "oracle", "--leaderboard", str(lb)]
    ck.write_bytes(b"other weights")
    r = subprocess.run(run, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "differs from" in r.stderr
    assert not load(lb)["entries"][-1]["ablation"]
    ck.unlink()
    r = subprocess.run(run, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    [entry] = [e for e in load(lb)["entries"] if e["kind"] == "evaluated"]
    assert entry["ablation"] and f"(sha256 {hashlib.sha256(b'weights').hexdigest()})" in entry["notes"]


@pytest.mark.parametrize("content, says", [
    (b"\xff\xfe{}", "is not valid JSON"), (b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
    (b'{"schema_version": 1, "entries": [1]}', "schema 1 'entries' must be an array of objects"),
    (b'{"schema_version": 1, "entries": "abc"}', "schema 1 'entries' must be an array of objects"),
    (b'{"schema_version": 2, "entries": [' + b"1" * 5000 + b"]}", "is not valid JSON"), (None, "is a directory")])
def test_a_hostile_leaderboard_file_is_one_line_and_exit_2(tmp_path, content, says):
    lb = tmp_path / "lb.json"
    lb.mkdir() if content is None else lb.write_bytes(content)
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "leaderboard", "--leaderboard", str(lb)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and says in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_submit_to_a_read_only_leaderboard_is_refused_and_changes_nothing(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split), lb)
    before, scores = lb.read_bytes(), sorted((tmp_path / "scores").iterdir())
    lb.chmod(0o444)
    with pytest.raises(LeaderboardError, match=r"is read-only \(mode 444\); make it writable"):
        submit(_sub(preds, generated_split, name="another", file="empty.jsonl"), lb)
    assert lb.read_bytes() == before and sorted((tmp_path / "scores").iterdir()) == scores
    assert lb.stat().st_mode & 0o777 == 0o444


def test_a_replaced_leaderboard_keeps_its_permission_bits(preds, generated_split, tmp_path):
    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split), lb)
    lb.chmod(0o640)
    submit(_sub(preds, generated_split, name="another", file="empty.jsonl"), lb)
    assert lb.stat().st_mode & 0o777 == 0o640 and len(load(lb)["entries"]) > 1


def test_the_main_page_shows_movable_iou_by_moved_object_size_from_the_stored_scores(preds, generated_split, tmp_path):
    from scod_bench.evaluation.evaluate import SIZE_BIN_NAMES

    lb = tmp_path / "lb.json"
    submit(_sub(preds, generated_split), lb)  # the ground truth: IoU 1 in every bin that holds a tuple
    md = render_markdown(load(lb), path=lb, main_size="mini")
    table = md.split("## Movable IoU by moved-object size (mini)")[1].split("## Method details")[0]
    assert "| method | split | " + " | ".join(SIZE_BIN_NAMES) + " |" in table
    row = next(line for line in table.splitlines() if line.startswith("| oracle | test-id |"))
    cells = [c.strip() for c in row.strip("|").split("|")[2:]]
    assert all(c == "–" or c.startswith("1.000 (") for c in cells) and any(c != "–" for c in cells)
    assert 'id="size-table"' in render_html(load(lb), lb, "mini")
    assert "by moved-object size" not in render_markdown(load(lb), main_size="mini")  # no scores without the path


def test_cli_submit_without_a_leaderboard_creates_none_where_there_is_none(preds, generated_split, tmp_path):
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "submit", str(preds / "gt.jsonl"), "--data",
                        str(generated_split), "--name", "oracle", "--training-data", "train"], capture_output=True,
                       text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 2 and "no --leaderboard given and there is no leaderboard/leaderboard.json here" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_leaderboard_copied_without_its_scores_folder_says_so_in_one_line(tmp_path):
    import shutil

    shutil.copy(REPO / "leaderboard" / "leaderboard.json", tmp_path / "leaderboard.json")
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "leaderboard", "--leaderboard",
                        str(tmp_path / "leaderboard.json"), "--page", "ablations"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and r.stdout
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{tmp_path / 'scores'}/" in lines[0] and "copy it beside it" in lines[0]
    shutil.copytree(REPO / "leaderboard" / "scores", tmp_path / "scores")
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "leaderboard", "--leaderboard",
                        str(tmp_path / "leaderboard.json"), "--page", "ablations"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and r.stderr == ""
    shown = r.stdout.replace(str(tmp_path / "leaderboard.json"), "leaderboard/leaderboard.json")
    assert shown == (REPO / "leaderboard" / "ablations.md").read_text()  # every mark back with the folder
