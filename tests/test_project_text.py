"""The project's own text speaks of the project: figures cite a date, a commit or a command, and the command
line's help renders cleanly."""

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TEXT_SUFFIXES = {".md", ".py", ".json", ".sh", ".toml", ".html", ".txt", ".cfg", ".yaml", ".yml", ""}
# Built from parts so that this file does not match itself.
WORK_PERIOD = re.compile(r"\b(" + "sess" + r"ions?[ -]?\d+|" + "sitt" + r"ings?\b|work[ -]periods?\b)", re.I)


def _tracked_text_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    paths = [REPO / p for p in out.stdout.split("\0") if p]
    return [p for p in paths if p.is_file() and p.suffix in TEXT_SUFFIXES and p.stat().st_size < 5_000_000]


def test_no_tracked_text_file_cites_a_numbered_work_period():
    hits = []
    for path in _tracked_text_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if WORK_PERIOD.search(line):
                hits.append(f"{path.relative_to(REPO)}:{n}: {line.strip()[:120]}")
    assert hits == [], "cite a date, a commit or the command instead:\n" + "\n".join(hits)


def test_the_work_period_pattern_catches_the_phrasings_it_is_for():
    for bad in ["(" + "sess" + "ion 4)", "S" + "ession 5 finished", "the " + "sess" + "ion-2 code",
                "sess" + "ions 2–3", "over two " + "sitt" + "ings"]:
        assert WORK_PERIOD.search(bad), bad
    for fine in ["SimSession(layout)", "one simulator session per process", "commit 5e153fb, 2026-12-15"]:
        assert not WORK_PERIOD.search(fine), fine


def test_readme_is_short_and_starts_with_the_two_commands():
    lines = (REPO / "README.md").read_text().splitlines()
    assert len(lines) <= 250
    head = "\n".join(lines[:20])
    assert "make demo" in head and "make test" in head


def test_help_texts_render_without_doubled_percent_signs():
    cmds = [[]] + [[c] for c in ("experiment", "procedural", "generate", "download", "publish", "evaluate", "submit",
                                 "leaderboard", "compare", "train", "predict", "new-model", "map", "show", "demo", "verify", "pin", "calibrate",
                                 "evaluate-all", "curves",
                                 "examples",
                                 "doctor")]
    for cmd in cmds:
        r = subprocess.run([sys.executable, "-m", "scod_bench.cli", *cmd, "--help"], capture_output=True, text=True,
                           timeout=60)
        assert r.returncode == 0, (cmd, r.stderr)
        assert "%%" not in r.stdout, cmd


def test_every_import_the_docs_show_works():
    docs = [REPO / "README.md", REPO / "DATASHEET.md", *sorted((REPO / "docs").glob("*.md")),
            *sorted((REPO / "baselines").rglob("README.md")), REPO / "leaderboard" / "README.md"]
    lines = set()
    for doc in docs:
        for m in re.finditer(r"^\s*(from scod_bench[\w.]* import [\w, ]+|import scod_bench[\w.]*)\s*$", doc.read_text(),
                             re.M):
            lines.add(m.group(1).strip())
        for m in re.finditer(r"`(scod_bench(?:\.\w+)+)(?:\(|`)", doc.read_text()):
            mod, _, attr = m.group(1).rpartition(".")
            lines.add(f"from {mod} import {attr}")
    assert len(lines) >= 5
    code = "\n".join(sorted(lines)) + "\nprint('ok')\n"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", code + "\n" + r.stderr
