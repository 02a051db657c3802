"""Hostile inputs to train, predict, evaluate-all, submit and retire: one line and exit 2 (or the right result),
nothing written, nothing deleted, nothing left under a temporary name (docs/security.md)."""

import json
import lzma
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from cli_errors import one_line
import torch

from scod_bench.evaluation.leaderboard.store import LeaderboardError, Method, Submission, load, submit, submit_all
from scod_bench.evaluation.predictions import PredictionWriter
from scod_bench.evaluation.evaluate import load_ground_truth

REPO = Path(__file__).resolve().parents[1]


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "scod_bench.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=600, cwd=cwd)


def _config(tmp_path, **train):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"model": {"width": 4}, "train": {"steps": 2, "batch_size": 2, **train}}))
    return cfg


@pytest.mark.parametrize("field, value, needle", [
    ("grad_clip", -1, "grad_clip must be > 0"), ("lr", "Infinity", "lr must be a finite number"),
    ("lr", -1, "lr must be >= 0"), ("lr", "fast", "lr must be a finite number"), ("val_every", -1, "val_every must be"),
    ("weight_decay", -1, "weight_decay must be"), ("steps", "2", "steps must be an integer"),
    ("steps", 2.5, "steps must be an integer"), ("steps", "1e400", "steps must be an integer"),
    ("eps", -1, "eps must be > 0"), ("log_every", 0, "log_every must be"), ("threads", -1, "threads must be"),
    ("hflip", 1, "hflip must be true or false"),
])
def test_a_config_field_of_the_wrong_type_or_range_is_refused_before_any_file(tmp_path, generated_split, field,
                                                                             value, needle):
    cfg = tmp_path / "cfg.json"
    raw = {"Infinity": "Infinity", "1e400": "1e400"}.get(value) if isinstance(value, str) else None
    body = json.dumps({"model": {"width": 4}, "train": {"steps": 2, "batch_size": 2, field: "__V__"}})
    cfg.write_text(body.replace('"__V__"', raw if raw else json.dumps(value)))
    r = cli("train", "--model", "diff-unet-small", "--config", cfg, "--data", generated_split, "--out",
            tmp_path / "run", "--quiet")
    one_line(r, needle)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("doc, needle", [({"train": [1, 2]}, "'train' must be an object"),
                                         ({"model": None}, "'model' must be an object"),
                                         ({"model_name": 7}, "model_name must be a string")])
def test_a_config_of_the_wrong_shape_is_refused(tmp_path, generated_split, doc, needle):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps(doc))
    one_line(cli("train", "--model", "diff-unet-small", "--config", cfg, "--data", generated_split, "--out",
                 tmp_path / "run", "--quiet"), needle)


def test_a_deeply_nested_config_is_one_line(tmp_path, generated_split):
    cfg = tmp_path / "cfg.json"
    cfg.write_text("[" * 100_000 + "]" * 100_000)
    one_line(cli("train", "--model", "diff-unet-small", "--config", cfg, "--data", generated_split, "--out",
                 tmp_path / "run", "--quiet"), "cannot read JSON")


def test_a_batch_larger_than_the_split_is_refused_before_decoding(tmp_path, generated_split):
    one_line(cli("train", "--model", "diff-unet-small", "--config", _config(tmp_path), "--batch-size", "1000000000",
                 "--data", generated_split, "--out", tmp_path / "run", "--quiet"), "--batch-size: 1000000000 is out of range")
    one_line(cli("train", "--model", "diff-unet-small", "--config", _config(tmp_path), "--batch-size", "5",
                 "--data", generated_split, "--out", tmp_path / "run", "--quiet"), "larger than the 4 training tuples")
    assert not (tmp_path / "run").exists()


def test_a_run_is_never_written_into_a_split_folder(tmp_path, generated_split):
    split = tmp_path / "split"
    shutil.copytree(generated_split, split)
    before = sorted(p.name for p in split.rglob("*"))
    for out in (split, split / "data" / "run"):
        one_line(cli("train", "--model", "diff-unet-small", "--config", _config(tmp_path), "--data", split,
                     "--out", out, "--quiet"), "is inside the split directory")
    assert sorted(p.name for p in split.rglob("*")) == before


def test_a_failed_first_attempt_leaves_no_run_that_refuses_the_corrected_one(tmp_path, generated_split):
    out = tmp_path / "run"
    one_line(cli("train", "--model", "diff-unet-small", "--config", _config(tmp_path, lr=-1), "--data",
                 generated_split, "--out", out, "--quiet"), "lr must be >= 0")
    r = cli("train", "--model", "diff-unet-small", "--config", _config(tmp_path), "--data", generated_split,
            "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("damage", ["truncated", "empty", "foreign", "truncated-xz", "garbage-run",
                                    "garbage-metrics"])
def test_resume_of_a_damaged_run_is_one_line(tmp_path, generated_split, damage):
    out = tmp_path / "run"
    cfg = _config(tmp_path, checkpoint_every=1, steps=3)
    assert cli("train", "--model", "diff-unet-small", "--config", cfg, "--data", generated_split, "--out", out,
               "--quiet").returncode == 0
    last = sorted((out / "checkpoints").glob("*.pt"))[-1]
    if damage == "truncated":
        last.write_bytes(last.read_bytes()[:1000])
    elif damage == "empty":
        last.write_bytes(b"")
    elif damage == "foreign":
        torch.save({"hello": "world"}, last)
    elif damage == "truncated-xz":
        last.with_name(f"{last.name}.xz").write_bytes(lzma.compress(last.read_bytes())[:-100])
        last.unlink()
    elif damage == "garbage-run":
        (out / "run.json").write_text("{nope")
    else:
        (out / "metrics.jsonl").write_text('{"step": 1}\n[1, 2]\n')
    one_line(cli("train", "--model", "diff-unet-small", "--config", cfg, "--data", generated_split, "--out", out,
                 "--quiet", "--resume"), {"truncated": "cannot be loaded", "empty": "cannot be loaded",
                                          "foreign": "not a training state",
                                          "truncated-xz": "step-0000003.pt.xz cannot be loaded",
                                          "garbage-run": "unreadable",
                                          "garbage-metrics": "line 2 is not a metrics record"}[damage])


@pytest.fixture(scope="module")
def checkpoint(generated_split, tmp_path_factory):
    d = tmp_path_factory.mktemp("ckpt")
    cfg = d / "cfg.json"
    cfg.write_text(json.dumps({"model": {"width": 4}, "train": {"steps": 1, "batch_size": 2}}))
    assert cli("train", "--model", "diff-unet-small", "--config", cfg, "--data", generated_split, "--out", d / "run",
               "--quiet").returncode == 0
    return d / "run" / "model.pt"


@pytest.mark.parametrize("edit, needle", [
    (lambda c: c.update(postprocess={"threshold": 0.5, "bogus": 1}), "'postprocess' holds ['bogus']"),
    (lambda c: c.update(tta={"nosuch": True}), "'tta' holds ['nosuch']"),
    (lambda c: c.update(model_config=[1, 2]), "'model_config' an object"),
    (lambda c: c.update(model_config="width=4"), "'model_config' an object"),
    (lambda c: c.pop("model_config"), "'model_config' an object"),
    (lambda c: c.update(model=7), "'model' must be a model name"),
    (lambda c: c.update(state_dict=[1, 2]), "'state_dict' is not a mapping"),
    (lambda c: c.update(state_dict={"x": torch.zeros(1)}), "its weights do not fit"),
], ids=["postprocess", "tta", "config-list", "config-str", "config-missing", "model-int", "state-list", "state-keys"])
def test_predict_on_a_checkpoint_with_odd_fields_is_one_line(checkpoint, tmp_path, generated_split, edit, needle):
    ckpt = torch.load(checkpoint, weights_only=True)
    edit(ckpt)
    torch.save(ckpt, tmp_path / "odd.pt")
    one_line(cli("predict", "--checkpoint", tmp_path / "odd.pt", "--data", generated_split, "--out",
                 tmp_path / "p.jsonl", "--quiet"), needle)
    assert not (tmp_path / "p.jsonl").exists()


@pytest.mark.parametrize("args, needle", [(["--batch-size", "0"], "--batch-size must be at least 1"),
                                          (["--threads", "-1"], "--threads must be at least 1"),
                                          (["--device", "nosuch"], "is not a torch device")])
def test_predict_options_out_of_range_are_one_line(checkpoint, tmp_path, generated_split, args, needle):
    one_line(cli("predict", "--checkpoint", checkpoint, "--data", generated_split, "--out", tmp_path / "p.jsonl",
                 "--quiet", *args), needle)


def test_predict_onto_a_directory_or_under_a_file_is_one_line_and_leaves_nothing(checkpoint, tmp_path,
                                                                                 generated_split):
    (tmp_path / "dir").mkdir()
    one_line(cli("predict", "--checkpoint", checkpoint, "--data", generated_split, "--out", tmp_path / "dir",
                 "--quiet"), "is a directory")
    assert not list((tmp_path / "dir").iterdir()) and not list(tmp_path.glob(".*.tmp"))
    (tmp_path / "file").write_text("x")
    one_line(cli("predict", "--checkpoint", checkpoint, "--data", generated_split, "--out",
                 tmp_path / "file" / "p.jsonl", "--quiet"), "is a file, not a directory")


def test_predict_over_several_splits_writes_every_file_or_none(checkpoint, tmp_path, generated_split):
    good = tmp_path / "a"
    shutil.copytree(generated_split, good)
    bad = tmp_path / "c"
    shutil.copytree(generated_split, bad)
    manifest = json.loads((bad / "manifest.json").read_text())
    manifest["split"] = "test-gen"
    (bad / "manifest.json").write_text(json.dumps(manifest))
    shard = sorted((bad / "data").glob("*.parquet"))[-1]
    shard.write_bytes(shard.read_bytes()[:-50])  # truncated: found only while reading the second split
    out = tmp_path / "preds"
    r = cli("predict", "--checkpoint", checkpoint, "--data", good, bad, "--out", out, "--quiet")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert not list(out.rglob("*")), list(out.rglob("*"))


@pytest.fixture(scope="module")
def truth_preds(generated_split, tmp_path_factory):
    gt = load_ground_truth(generated_split)
    d = tmp_path_factory.mktemp("preds")
    with PredictionWriter(d / "gt.jsonl") as w:
        for i, tid in enumerate(gt.ids):
            w.add(tid, gt.mask(i, 0), gt.mask(i, 1))
    return d / "gt.jsonl"


def _sub(preds, data, name):
    return Submission(preds, data, Method(name, "test method", None, 1), "ci", "", ("train",))


def test_a_batch_of_submissions_with_a_duplicate_inside_writes_nothing(truth_preds, generated_split, tmp_path):
    board = tmp_path / "lb" / "leaderboard.json"
    same = tmp_path / "same.jsonl"
    same.write_text(truth_preds.read_text().replace("\n", " \n"))  # the same masks, other bytes
    with pytest.raises(LeaderboardError, match="already on .*the same scores"):
        submit_all([_sub(truth_preds, generated_split, "A"), _sub(same, generated_split, "B")], board)
    assert not board.exists() and not list((tmp_path / "lb").rglob("*.parquet"))


def test_a_resubmission_with_an_added_space_is_recognised_by_its_scores(truth_preds, generated_split, tmp_path):
    board = tmp_path / "leaderboard.json"
    submit(_sub(truth_preds, generated_split, "A"), board)
    spaced = tmp_path / "spaced.jsonl"
    spaced.write_text(truth_preds.read_text().replace("\n", " \n"))
    with pytest.raises(LeaderboardError, match="the same scores"):
        submit(_sub(spaced, generated_split, "A again"), board)
    assert len([e for e in load(board)["entries"] if e["kind"] == "evaluated"]) == 1


def test_a_fifo_is_refused_by_type_without_blocking(tmp_path, generated_split):
    fifo = tmp_path / "preds.jsonl"
    os.mkfifo(fifo)
    for args in (["evaluate-all", fifo, "--data", tmp_path], ["evaluate", fifo, "--data", generated_split]):
        one_line(cli(*args), "is a FIFO (named pipe), not a regular file")


def test_retire_never_passes_an_option_to_git(tmp_path):
    target = tmp_path / "written-by-git"
    r = cli("retire", "baselines/checkpoints/naive.pt", f"--commit=--output={target}", "--short-name", "x",
            "--leaderboard", tmp_path / "lb.json", cwd=REPO)
    one_line(r, "starts with '-'")
    assert not target.exists()


@pytest.mark.parametrize("args, needle", [
    (["generate", "--split", "test-id", "--size", "mini", "--shard-size", "-1"], "--shard-size: -1 is out of range"),
    (["generate", "--split", "test-id", "--size", "３"], "unknown size '３'"),
    (["generate", "--split", "../v1/test-id"], "is not a split name"),
    (["experiment", "--seed", "-5"], "--seed: -5 is out of range"),
    (["procedural", "--seed", "-1"], "--seed: -1 is out of range"),
    (["map", "--oracle", "--experiments", "0"], "--experiments: 0 is out of range"),
    (["map", "--oracle", "--grid", "0"], "--grid: 0 is not a finite number above"),
    (["map", "--oracle", "--grid", "nan"], "--grid: nan is not a finite number"),
    (["show", "--data", "x", "--errors", "--sample", "0"], "--sample: 0 is out of range"),
    (["compare", "a.jsonl", "b.jsonl", "--data", "x", "--resamples", "0"], "--resamples must be between"),
])
def test_numbers_out_of_range_are_one_line_before_any_work(tmp_path, args, needle):
    out = [] if args[0] in ("show", "compare") else ["--out", str(tmp_path / "o")]
    one_line(cli(*args, *out), needle)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("command", [["generate", "--split", "test-id", "--size", "2"], ["map", "--oracle"]])
def test_an_out_that_is_a_file_is_refused_before_any_work(tmp_path, command):
    (tmp_path / "file").write_text("mine")
    one_line(cli(*command, "--out", tmp_path / "file"), "is a file")
    assert (tmp_path / "file").read_text() == "mine"


@pytest.mark.parametrize("name, needle", [("none", "which Python already uses"), ("a" * 300, "at most 40"),
                                          ("class", "which Python already uses")])
def test_new_model_refuses_a_name_python_cannot_hold(tmp_path, name, needle):
    one_line(cli("new-model", name, "--out", tmp_path / "m"), needle)
    assert not (tmp_path / "m").exists()


def test_new_model_quotes_its_folder_in_the_readme_commands(tmp_path):
    import shlex

    out = tmp_path / "my models; rm -rf x"
    assert cli("new-model", "my-net", "--out", out).returncode == 0
    lines = [ln for ln in (out / "README.md").read_text().splitlines() if ln.startswith("scod-bench train")]
    words = shlex.split(lines[0])
    assert words[words.index("--model") + 1] == f"{out.as_posix()}/my_net.py:MyNet"


def _run_dir(tmp_path, metrics, run=None, name="run"):
    d = tmp_path / name
    d.mkdir()
    (d / "run.json").write_text(json.dumps(run if run is not None else {"train": {"batch_size": 8}}))
    (d / "metrics.jsonl").write_text(metrics)
    return d


@pytest.mark.parametrize("metrics, run, needle", [
    ('{"step": 1e400, "loss": 1.0}\n', None, "step is"),
    ('[1, 2]\n', None, "line 1 is not a metrics record"),
    ('"text"\n', None, "line 1 is not a metrics record"),
    ('{"step": 1, "loss": 1.0}\n', {"train": {"batch_size": 1e400}}, "no train.batch_size"),
    ('{"step": 1, "loss": 1.0}\n', {"train": {"batch_size": 8}, "selected": {"step": "10"}}, "selected.step is"),
])
def test_curves_on_odd_run_records_are_one_line_and_write_nothing(tmp_path, metrics, run, needle):
    d = _run_dir(tmp_path, metrics, run)
    if "1e400" in json.dumps(run or {}) or "1e400" in metrics:  # json.dumps writes inf as Infinity
        (d / "run.json").write_text((d / "run.json").read_text().replace("Infinity", "1e400"))
    one_line(cli("curves", d, "--out", tmp_path / "c.svg"), needle)
    assert not (tmp_path / "c.svg").exists()


def test_curves_draw_a_run_name_with_a_dollar_literally(tmp_path):
    d = _run_dir(tmp_path, '{"step": 1, "loss": 1.0}\n{"step": 1, "val": {"movable_iou": 0.5}, "score": 1.0}\n',
                 name="cost $5 $x^2$")
    r = cli("curves", d, "--out", tmp_path / "c.svg")
    assert r.returncode == 0, r.stderr
    assert "cost $5 $x^2$" in (tmp_path / "c.svg").read_text()


@pytest.mark.parametrize("method", [None, [1], 1.5, True])
def test_a_schema_1_leaderboard_with_an_odd_method_is_one_line(tmp_path, method):
    lb = tmp_path / "lb.json"
    lb.write_text(json.dumps({"schema_version": 1, "dataset": "scod-bench", "version": "v1",
                              "entries": [{"kind": "evaluated", "method": method}]}))
    one_line(cli("leaderboard", "--leaderboard", lb), "entries[0].method must be an object")


def test_a_nan_metric_is_refused_by_the_leaderboard_schema(tmp_path):
    doc = json.loads((REPO / "leaderboard" / "leaderboard.json").read_text())
    evaluated = next(e for e in doc["entries"] if e["kind"] == "evaluated")
    evaluated["metrics"]["movable_iou"]["value"] = float("nan")
    (tmp_path / "leaderboard.json").write_text(json.dumps(doc))
    one_line(cli("leaderboard", "--leaderboard", tmp_path / "leaderboard.json"), "non-finite number (nan)")


def test_bidi_controls_in_a_name_are_shown_escaped_on_both_pages(tmp_path):
    import shutil as sh

    sh.copytree(REPO / "leaderboard", tmp_path / "lb")
    doc = json.loads((tmp_path / "lb" / "leaderboard.json").read_text())
    evaluated = next(e for e in doc["entries"] if e["kind"] == "evaluated" and not e.get("ablation"))
    old = evaluated["method"]["short_name"]
    for e in doc["entries"]:
        if e["method"].get("short_name") == old:
            e["method"].update(name="abc\u202edcba", short_name="abc\u202edcba")
    (tmp_path / "lb" / "leaderboard.json").write_text(json.dumps(doc))
    for fmt, names in (("md", ("main", "ablations")), ("html", ("main",))):  # the HTML page holds all entries
        pages = [cli("leaderboard", "--leaderboard", tmp_path / "lb" / "leaderboard.json", "--format", fmt,
                     "--page", page) for page in names]
        assert all(r.returncode == 0 for r in pages), [r.stderr for r in pages]
        text = "".join(r.stdout for r in pages)
        assert "\u202e" not in text and "abc\\u202edcba" in text


def test_evaluate_all_writes_no_report_and_no_entry_when_a_submission_is_refused(truth_preds, generated_root,
                                                                                  tmp_path):
    board = tmp_path / "leaderboard.json"
    submit(_sub(truth_preds, generated_root / "v1" / "mini" / "test-id", "A"), board)
    before = board.read_bytes()
    r = cli("evaluate-all", truth_preds, "--data", generated_root / "v1" / "mini", "--leaderboard", board,
            "--name", "A again", "--training-data", "train", "--json", tmp_path / "report.json")
    one_line(r, "already on")
    assert board.read_bytes() == before and not (tmp_path / "report.json").exists()


def test_compare_and_show_name_a_fifo_for_what_it_is(truth_preds, tmp_path, generated_split):
    fifo = tmp_path / "preds.jsonl"
    os.mkfifo(fifo)
    one_line(cli("compare", fifo, truth_preds, "--data", generated_split), "is a FIFO (named pipe)")
    one_line(cli("show", "--data", generated_split, "--predictions", fifo, "--out", tmp_path / "s.png"),
             "is a FIFO (named pipe)")
    assert not (tmp_path / "s.png").exists()


def test_a_checkpoint_holding_pickled_code_is_refused_in_one_line_without_suggesting_to_load_it(tmp_path,
                                                                                               generated_split):
    import pickle

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {tmp_path / 'MARKER'}",))

    with open(tmp_path / "evil.pt", "wb") as f:
        pickle.dump({"format": "scod-bench-checkpoint-1", "x": Payload()}, f)
    line = one_line(cli("predict", "--checkpoint", tmp_path / "evil.pt", "--data", generated_split, "--out",
                        tmp_path / "p.jsonl", "--quiet"), "is not a plain-weights file")
    assert "weights_only=False" not in line and not (tmp_path / "MARKER").exists()


def test_a_manifest_past_its_cap_is_refused_before_it_is_read(tmp_path, generated_split):
    split = tmp_path / "split"
    shutil.copytree(generated_split, split)
    doc = json.loads((split / "manifest.json").read_text())
    (split / "manifest.json").write_text(json.dumps(dict(doc, padding="x" * (17 << 20))))
    for args in (["verify", split], ["show", "--data", split, "--out", tmp_path / "s.png"]):
        one_line(cli(*args), "more than a manifest's 16,777,216")
