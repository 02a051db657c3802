"""bench/bench_tuple_floor.py: a worker counts the accepted attempt's control steps and captures and prices them."""

import json
import os
import subprocess
import sys
from pathlib import Path

from bench_scripts import BENCH

ROOT = Path(__file__).resolve().parents[1]


def _worker(split: str, first: int, n: int) -> dict:
    out = subprocess.run([sys.executable, str(BENCH / "bench_tuple_floor.py"), "--worker", split, str(first), str(n)],
                         cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_an_sc_experiment_row_is_priced_at_its_accepted_attempt_only():
    r = _worker("test-id", 0, 1)
    assert r["kind"] == "sc-experiment" and r["attempts"] >= 1
    assert r["accepted_captures"] == 2  # one per order
    assert r["accepted_steps"] >= 2 * 20 + 2 * 2  # two orders of 20 commands, each settled at least twice
    assert 0 < r["floor_s"] < r["wall_s"] and r["step_ms"] > 0 and r["render_ms"] > 0
    assert len(r["rows_sha256"]) == 64
