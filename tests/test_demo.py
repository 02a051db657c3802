"""The main job on a reduced configuration: real generation, shipped checkpoints, evaluator, leaderboard, map."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from scod_bench.evaluation.leaderboard import load
from scod_bench.models.shipped import read_index
from scod_bench.tools.demo import DemoConfig, run_demo
from scod_bench.tools.immovable_map import MapConfig

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINTS = ROOT / "baselines" / "checkpoints"
MODELS = tuple(r.model for r in read_index(CHECKPOINTS))
"""The registered model of every shipped checkpoint: the demo runs each."""


def _cfg(out: Path, **kw) -> DemoConfig:
    base = dict(out=out, size="6", splits=("test-id",), test_splits=("test-id",), checkpoints=CHECKPOINTS,
                workers=1, threads=1, show_splits=("test-id",), map_split="test-id",
                map=MapConfig(grid_step=3.0, headings=1, experiments=1), progress=False)
    return DemoConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    first = run_demo(_cfg(out))
    return out, first


def test_demo_writes_splits_predictions_reports_leaderboard_figure_map_and_table(demo_run):
    out, summary = demo_run
    assert json.loads((out / "data/v1/6/test-id/manifest.json").read_text())["size"] == 6
    assert {"naive", "aligned-subtraction", "diff-unet-small-outcome", "flownet-s-small-diff",
            "raft-small-diff"} <= set(MODELS)
    for model in MODELS:
        assert (out / "predictions" / model / "test-id.jsonl").read_text().count("\n") == 6
        report = json.loads((out / "reports" / model / "test-id.json").read_text())
        assert report["dataset"]["split"] == "test-id" and report["predictions"]["swapped"]
        assert f"| {model} | test-id | 6 |" in summary["table"]
    board = load(out / "leaderboard/leaderboard.json")
    assert sum(e["kind"] == "evaluated" for e in board["entries"]) == len(MODELS)
    assert "RAFT-mask small + \\|Δ\\| context (demo)" in (out / "leaderboard/README.md").read_text()  # | escaped
    assert (out / "leaderboard/index.html").read_text().startswith("<!DOCTYPE html>")
    assert (out / f"figures/test-id--{MODELS[-1]}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # the last one drawn
    maps = sorted(p.parent.name for p in (out / "map").glob("*/*/map.png"))
    assert maps == sorted({*MODELS, "oracle"})
    assert (out / "results.md").read_text() == summary["table"]
    assert summary["release"] == {"test-id": "match"}  # a 6-tuple split: the first 6 rows of the pinned mini
    assert set(summary["map"]) == {*MODELS, "oracle"}


def test_demo_rerun_reuses_every_verified_step_and_submits_nothing_new(demo_run):
    out, _ = demo_run
    pred = out / "predictions/raft-small-diff/test-id.jsonl"
    stamp = pred.stat().st_mtime_ns
    again = run_demo(_cfg(out))
    assert all(s["reused"] for s in again["steps"] if s["step"] != "evaluate"), again["steps"]
    assert pred.stat().st_mtime_ns == stamp
    board = load(out / "leaderboard/leaderboard.json")
    assert sum(e["kind"] == "evaluated" for e in board["entries"]) == len(MODELS)


def test_demo_regenerates_a_corrupted_shard_and_redoes_what_depends_on_it(demo_run, tmp_path):
    out, _ = demo_run
    shard = next((out / "data/v1/6/test-id/data").glob("*.parquet"))
    good = shard.read_bytes()
    shard.write_bytes(good[:-10] + bytes(10))
    again = run_demo(_cfg(out))
    steps = {s["step"]: s["reused"] for s in again["steps"]}
    assert steps["generate v1/test-id (6)"] is False
    assert shard.read_bytes() == good  # tuple i is a pure function of (version, split, i)
    assert steps["predict raft-small-diff on test-id"] is True  # same manifest, same predictions


def test_demo_without_the_shipped_checkpoints_names_the_fix(tmp_path):
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "demo", "--out", str(tmp_path / "d"),
                        "--checkpoints", str(tmp_path / "none"), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 2
    assert "--checkpoints" in r.stderr and "baselines/README.md" in r.stderr
    assert not (tmp_path / "d").exists()
