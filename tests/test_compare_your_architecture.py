"""docs/compare-your-architecture.md runs as written: its bash blocks, in order, as one script, with the settings
of its block 0 made small (2 tuples a split, 2 training steps, one generation worker: a second one costs more
start-up than it saves on 2 tuples), in a fresh folder."""

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGE = REPO / "docs" / "compare-your-architecture.md"
SMALL = {"SCOD": str(REPO), "DATA": "data/v1/2", "SIZE": "2", "STEPS": "2", "BATCH": "2", "WORKERS": "1"}
"""The settings the suite runs the page with (block 0 assigns each one)."""
STORED = "scod-bench compare --leaderboard"
"""The one command that needs the shipped entries' sizes (mini, full): run apart, see below."""
TESTS = ("test-id", "test-gen", "test-gen-scene", "test-gen-object", "test-gen-fov")


def _blocks() -> list[str]:
    return re.findall(r"^```bash\n(.*?)^```", PAGE.read_text(), flags=re.S | re.M)


def _small_settings(block: str) -> str:
    for name, value in SMALL.items():
        block, n = re.subn(rf"^{name}=\S*", f"{name}={shlex.quote(value)}", block, flags=re.M)
        assert n == 1, f"block 0 of {PAGE.name} no longer sets {name}"
    return block


def _stored_command(script: str) -> tuple[str, str]:
    """(the script with the stored-entries compare recording its exit status, that command's text)."""
    m = re.search(rf"^{STORED}(?:.*\\\n)*.*$", script, flags=re.M)
    assert m, f"{PAGE.name} no longer compares with the stored entries"
    command = m.group(0)
    wrapped = f"if {command} 2>stored.err; then echo 0 >stored.rc; else echo $? >stored.rc; fi"
    return script[:m.start()] + wrapped + script[m.end():], command


@pytest.fixture(scope="module")
def walked(tmp_path_factory):
    """The folder the page's script ran in, and its stored-entries compare command."""
    blocks = _blocks()
    script, stored = _stored_command("\n".join([_small_settings(blocks[0]), *blocks[1:]]))
    work = tmp_path_factory.mktemp("walk")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    r = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=work, env=env, capture_output=True,
                       text=True, timeout=1500)
    assert r.returncode == 0, r.stderr[-3000:]
    return work, stored, r


def test_the_page_generates_and_verifies_every_split_it_uses(walked):
    work, _, r = walked
    for split in ("train-mix", "val", *TESTS):
        assert json.loads((work / SMALL["DATA"] / split / "manifest.json").read_text())["split"] == split
    assert r.stdout.count("matches v1 release") == 2 + len(TESTS)


def test_the_page_trains_the_scaffold_with_selection_on_val(walked):
    work, _, _ = walked
    run = json.loads((work / "my-net" / "runs" / SMALL["SIZE"] / "run.json").read_text())
    assert run["selected"]["step"] == int(SMALL["STEPS"])
    assert (work / "my-net" / "runs" / SMALL["SIZE"] / "model.pt").is_file()


def test_the_page_scores_all_five_test_splits_in_one_command(walked):
    work, _, _ = walked
    report = json.loads((work / "predictions" / "my-net.json").read_text())
    assert sorted(report["splits"]) == sorted(TESTS) and report["missing"] == []


def test_the_page_compares_with_the_shipped_baselines_on_every_test_split(walked):
    work, _, _ = walked
    for split in TESTS:
        doc = json.loads((work / "predictions" / f"compare-{split}.json").read_text())
        assert {c["a"] for c in doc["comparisons"]} == {"my-net"}
        assert {c["b"] for c in doc["comparisons"]} == {"raft-mask", "aligned"}


def test_the_page_submits_every_test_split_to_a_copy_of_the_leaderboard(walked):
    work, _, _ = walked
    board = json.loads((work / "my-board" / "leaderboard.json").read_text())
    mine = {e["dataset"]["split"] for e in board["entries"] if e["method"]["name"] == "My net"}
    assert mine == set(TESTS)
    assert "my-net" in (work / "my-board" / "ablations.md").read_text()
    shipped = json.loads((REPO / "leaderboard" / "leaderboard.json").read_text())
    assert len(board["entries"]) == len(shipped["entries"]) + len(TESTS)


def test_the_stored_entries_compare_refuses_in_one_line_at_a_size_they_do_not_cover(walked):
    work, _, _ = walked
    assert (work / "stored.rc").read_text().strip() == "2"
    lines = (work / "stored.err").read_text().strip().splitlines()
    assert len(lines) == 1 and "no entry named 'RAFT-mask small + |Δ|' on test-id (size 2)" in lines[0], lines
    assert "'My net'" in lines[0]  # the page's own entry is found at that size


def test_the_stored_entries_compare_pairs_with_the_shipped_entries_at_mini_size(walked):
    _, stored, _ = walked
    tokens = shlex.split(stored.replace("\\\n", " "))
    names = tokens[tokens.index("--leaderboard") + 2:tokens.index("--split")]
    shipped = [n for n in names if n != "my-net"]
    assert len(shipped) == 2, names
    r = subprocess.run([sys.executable, "-m", "scod_bench.cli", "compare", "--leaderboard",
                        str(REPO / "leaderboard" / "leaderboard.json"), *shipped, "--split", "test-id", "--size",
                        "mini", "--resamples", "200"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert all(n in r.stdout for n in shipped)
