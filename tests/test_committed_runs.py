"""The reference runs in progress kept in the repository (``baselines/runs/<run>/``) follow the convention of
``baselines/runs/README.md``: one state file each, small enough to commit, of the run its record, its config and
its entry name. A state over the limit as it is (one with a copy of an earlier best pass) is committed
xz-compressed (``step-NNNNNNN.pt.xz``, which ``--resume`` reads as it is). A run that has ended but is not yet
scored on the full test splits keeps its result, ``model.pt``, in place of a state; once shipped, its weights are
``baselines/checkpoints/<run>.pt``, the pass its record selects."""

from __future__ import annotations

import io
import json
import lzma
from pathlib import Path

import pytest
import torch

from scod_bench.models.train import last_checkpoint_step, state_step

REPO = Path(__file__).resolve().parents[1]
RUNS = REPO / "baselines" / "runs"
STATES = sorted(p for p in RUNS.glob("*/checkpoints/step-*") if state_step(p) is not None)
FINISHED = sorted(p.parent for p in RUNS.glob("*/model.pt"))
"""Runs that have ended, their weights not yet shipped to ``baselines/checkpoints/``."""
SHIPPED = sorted(p for p in (REPO / "baselines" / "checkpoints").glob("*.pt")
                 if (RUNS / p.stem / "run.json").is_file()
                 and "selected" in json.loads((RUNS / p.stem / "run.json").read_text()))
"""Shipped checkpoints named for a run of ``baselines/runs/`` whose record selects a pass."""
STATE_LIMIT = 15 * 1000 ** 2  # bytes: every committed version stays in the history


def _load(state: Path) -> dict:
    data = state.read_bytes()
    return torch.load(io.BytesIO(lzma.decompress(data) if state.suffix == ".xz" else data), map_location="cpu",
                      weights_only=True)


def _heading(run: str) -> str:
    """The heading of ``run``'s section in baselines/runs/README.md."""
    return next(ln for ln in (RUNS / "README.md").read_text().splitlines() if ln.startswith(f"## `{run}`"))


def _holds_the_selected_pass(weights: Path, run: Path) -> dict:
    """The weights at ``weights``, checked to be the model and step that ``run``'s record selects."""
    record = json.loads((run / "run.json").read_text())
    kept = torch.load(weights, map_location="cpu", weights_only=True)
    assert kept["model"] == record["model"] and kept["step"] == record["selected"]["step"]
    return kept


def test_a_run_in_progress_keeps_one_state_file_of_at_most_15_mb():
    for folder in sorted(RUNS.glob("*/checkpoints")):
        files = sorted(folder.iterdir())
        assert len(files) == 1 and files[0] in STATES, folder
        assert files[0].stat().st_size <= STATE_LIMIT, f"{files[0]}: {files[0].stat().st_size:,} bytes"


def test_a_state_is_compressed_only_where_it_is_over_the_limit_as_it_is():
    for state in (s for s in STATES if s.suffix == ".xz"):
        assert len(lzma.decompress(state.read_bytes())) > STATE_LIMIT, f"{state}: commit it as {state.stem}"


@pytest.mark.parametrize("state", STATES, ids=[s.parent.parent.name for s in STATES])
def test_a_committed_state_is_of_the_run_its_record_and_config_describe(state):
    run = state.parent.parent
    record = json.loads((run / "run.json").read_text())
    config = json.loads((REPO / "baselines" / "configs" / f"{run.name}.json").read_text())
    kept = _load(state)
    assert kept["step"] == state_step(state) == last_checkpoint_step(run) < record["train"]["steps"]
    assert kept["model"] == record["model"] == config["model_name"]
    assert {k: record["model_config"][k] for k in config["model"]} == config["model"]
    assert {k: record["train"][k] for k in config["train"]} == config["train"]


@pytest.mark.parametrize("state", STATES, ids=[s.parent.parent.name for s in STATES])
def test_the_runs_readme_names_the_step_of_each_committed_state(state):
    step = state_step(state)
    assert f"state at step {step:,} committed" in _heading(state.parent.parent.name)


@pytest.mark.parametrize("run", FINISHED, ids=[r.name for r in FINISHED])
def test_a_finished_run_not_yet_shipped_keeps_the_weights_its_record_selects_and_no_state(run):
    record = json.loads((run / "run.json").read_text())
    kept = _holds_the_selected_pass(run / "model.pt", run)
    assert not (run / "checkpoints").exists()
    assert (run / "model.pt").stat().st_size <= STATE_LIMIT
    passes = {rec["step"]: rec for rec in map(json.loads, (run / "metrics.jsonl").read_text().splitlines())
              if "val" in rec}
    assert passes[kept["step"]]["score"] == pytest.approx(record["selected"]["score"])
    assert not (REPO / "baselines" / "checkpoints" / f"{run.name}.pt").exists()


@pytest.mark.parametrize("run", FINISHED, ids=[r.name for r in FINISHED])
def test_the_runs_readme_says_a_finished_run_awaits_its_scoring(run):
    heading = _heading(run.name)
    assert "finished" in heading and "not yet scored" in heading


@pytest.mark.parametrize("checkpoint", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_a_shipped_run_result_is_the_pass_its_record_selects_and_leaves_no_weights_in_the_run(checkpoint):
    run = RUNS / checkpoint.stem
    _holds_the_selected_pass(checkpoint, run)
    assert not (run / "model.pt").exists() and not (run / "checkpoints").exists()
