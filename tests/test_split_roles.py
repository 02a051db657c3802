"""A split's role is data in its spec: adding a test split is one spec file, and the leaderboard's tables, the
demo, evaluate-all and the scaffold's README all find it (checked in a temporary copy of splits/)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from scod_bench.core.errors import ConfigError
from scod_bench.core.split_roles import split_roles

REPO = Path(__file__).resolve().parents[1]

PROBE = """
import json, sys
from scod_bench.core.split_roles import TEST_SPLITS, MAIN_TEST_SPLITS
from scod_bench.evaluation.evaluate_all import missing_test_splits
from scod_bench.evaluation.leaderboard import load, render
from scod_bench.models.template import write_template
from scod_bench.tools.demo import DemoConfig
board, out = sys.argv[1], sys.argv[2]
write_template("probe-net", out)
print(json.dumps({"tests": TEST_SPLITS, "main": MAIN_TEST_SPLITS, "demo": DemoConfig().test_splits,
                  "demo_splits": DemoConfig().splits, "missing": missing_test_splits(["test-id"]),
                  "page": render(load(board), fmt="md", path=board, page="main"),
                  "scaffold": open(out + "/README.md").read()}))
"""


def _splits_with_extra(tmp_path: Path) -> Path:
    """A copy of splits/ plus v1/test-extra.json: test-id's spec under another name, a main-table test split."""
    root = tmp_path / "splits"
    shutil.copytree(REPO / "splits", root)
    spec = json.loads((root / "v1" / "test-id.json").read_text())
    spec.update(name="test-extra", table_order=5, main_table=True)
    (root / "v1" / "test-extra.json").write_text(json.dumps(spec, indent=2) + "\n")
    return root


def _board_with_an_extra_entry(tmp_path: Path) -> Path:
    """The shipped leaderboard plus one entry on test-extra (a full test-id entry, its split renamed)."""
    board = tmp_path / "board"
    shutil.copytree(REPO / "leaderboard", board)
    doc = json.loads((board / "leaderboard.json").read_text())
    base = next(e for e in doc["entries"] if e["dataset"]["split"] == "test-id" and e["dataset"]["size_name"] == "full"
                and e.get("release") and not e.get("ablation"))
    doc["entries"].append(dict(base, dataset=dict(base["dataset"], split="test-extra")))
    (board / "leaderboard.json").write_text(json.dumps(doc, indent=1))
    return board / "leaderboard.json"


def test_a_new_test_spec_reaches_the_tables_the_demo_evaluate_all_and_the_scaffold(tmp_path):
    env = dict(os.environ, SCOD_SPLITS_DIR=str(_splits_with_extra(tmp_path)))
    r = subprocess.run([sys.executable, "-c", PROBE, str(_board_with_an_extra_entry(tmp_path)), str(tmp_path / "s")],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    assert got["tests"][-1] == "test-extra" and got["main"][-1] == "test-extra"
    assert got["demo"] == got["tests"] and "test-extra" in got["demo_splits"]
    assert "test-extra" in got["missing"]
    header = next(ln for ln in got["page"].splitlines() if ln.startswith("|") and "test-id" in ln)
    assert "test-extra" in header
    assert "test-extra" in got["scaffold"]


def test_a_spec_without_a_role_is_refused_naming_the_file_and_the_roles(tmp_path, monkeypatch):
    root = _splits_with_extra(tmp_path)
    spec = json.loads((root / "v1" / "test-extra.json").read_text())
    del spec["role"]
    (root / "v1" / "test-extra.json").write_text(json.dumps(spec))
    monkeypatch.setenv("SCOD_SPLITS_DIR", str(root))
    split_roles.cache_clear()
    try:
        with pytest.raises(ConfigError, match=r"test-extra.json: \"role\" is None; set it to one of training"):
            split_roles("v1")
    finally:
        split_roles.cache_clear()
