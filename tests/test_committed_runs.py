"""The reference runs in progress kept in the repository (``baselines/runs/<run>/``) follow the convention of
``baselines/runs/README.md``: one state file each, small enough to commit, of the run its record, its config and
its entry name."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[1]
RUNS = REPO / "baselines" / "runs"
STATES = sorted(RUNS.glob("*/checkpoints/step-*.pt"))
STATE_LIMIT = 15 * 1000 ** 2  # bytes: every committed version stays in the history


def test_a_run_in_progress_keeps_one_state_file_of_at_most_15_mb():
    for folder in sorted(RUNS.glob("*/checkpoints")):
        files = sorted(folder.iterdir())
        assert [f.name for f in files if f.suffix == ".pt"] == [files[0].name] and len(files) == 1, folder
        assert files[0].stat().st_size <= STATE_LIMIT, f"{files[0]}: {files[0].stat().st_size:,} bytes"


@pytest.mark.parametrize("state", STATES, ids=[s.parent.parent.name for s in STATES])
def test_a_committed_state_is_of_the_run_its_record_and_config_describe(state):
    run = state.parent.parent
    record = json.loads((run / "run.json").read_text())
    config = json.loads((REPO / "baselines" / "configs" / f"{run.name}.json").read_text())
    kept = torch.load(state, map_location="cpu", weights_only=True)
    assert kept["step"] == int(state.stem.split("-")[1]) < record["train"]["steps"]
    assert kept["model"] == record["model"] == config["model_name"]
    assert {k: record["model_config"][k] for k in config["model"]} == config["model"]
    assert {k: record["train"][k] for k in config["train"]} == config["train"]


@pytest.mark.parametrize("state", STATES, ids=[s.parent.parent.name for s in STATES])
def test_the_runs_readme_names_the_step_of_each_committed_state(state):
    step = int(state.stem.split("-")[1])
    heading = next(ln for ln in (RUNS / "README.md").read_text().splitlines()
                   if ln.startswith(f"## `{state.parent.parent.name}`"))
    assert f"state at step {step:,} committed" in heading
