"""baselines/gpu/train_full.sh runs end to end (on the CPU here, a few steps) and refuses what it cannot use."""

import json
import os
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "baselines" / "gpu" / "train_full.sh"


def _run(*args, **env):
    full = {**os.environ, "PY": sys.executable, **{k: str(v) for k, v in env.items()}}
    return subprocess.run(["bash", str(SCRIPT), *map(str, args)], capture_output=True, text=True, timeout=900,
                          env=full, cwd=SCRIPT.parents[2])


def test_a_short_cpu_run_trains_full_raft_scores_it_and_reports_both_rates(tmp_path, generated_split):
    r = _run(generated_split, generated_split, tmp_path / "out", DEVICE="cpu", STEPS=1, BATCH=1, CPU_STEPS=1,
             CPU_BATCH=2)
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["device"] == "cpu" and summary["steps"] == 1
    assert summary["samples_per_s"] > 0 and summary["cpu_samples_per_s"] > 0
    assert set(summary["metrics"]) == {"movable_iou", "immovable_accuracy", "free_space_accuracy"}
    ckpt = json.loads((tmp_path / "out" / "gpu" / "run.json").read_text())
    assert ckpt["model"] == "raft" and ckpt["model_config"]["small"] is False


def test_a_directory_that_is_not_a_split_is_refused(tmp_path, generated_split):
    r = _run(tmp_path, generated_split, tmp_path / "out", DEVICE="cpu")
    assert r.returncode == 2 and "not a split directory" in r.stderr
