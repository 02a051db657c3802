"""Long training runs: the warm-restart schedule, its plateau rule, and a run resumed from a fresh clone."""

import json
import lzma
import math
import shutil
import subprocess
import sys

import pytest
import torch
from killing import kill_when_exists

from scod_bench.core.errors import ConfigError, ScodError
from scod_bench.models.diff_unet import DiffUNet
from scod_bench.models.schedules import Restarts
from scod_bench.models.train import TrainRequest, make_train_config, train

RESTARTS = {"scheduler": "restarts", "cycle_steps": 2, "cycle_mult": 2, "steps": 6, "batch_size": 2,
            "checkpoint_every": 1, "log_every": 1, "threads": 1, "lr": 1e-2}


def test_restart_cycles_double_and_end_fully_annealed():
    sched = Restarts(cycle_steps=100, cycle_mult=2)
    assert sched.ends(1500) == [100, 300, 700, 1500]
    assert sched.factor(0) == pytest.approx(1 / 5)  # warm-up over the first 5 % of cycle 0
    assert sched.factor(4) == 1.0
    for end in (100, 300, 700):
        assert sched.factor(end - 1) < 1e-3 and sched.factor(end) == 1.0  # annealed, then restarted at the peak
    assert sched.factor(100 + 100) == pytest.approx(0.5, abs=0.01)  # half-way through cycle 1 (200 steps)


def test_a_restarts_run_must_end_on_a_cycle_end():
    with pytest.raises(ConfigError, match="steps 5 is not the end of a restarts cycle.*use 2 or 6"):
        make_train_config(DiffUNet, {**RESTARTS, "steps": 5})
    with pytest.raises(ConfigError, match="plateau_gain needs scheduler 'restarts'"):
        make_train_config(DiffUNet, {"plateau_gain": 0.01})


def test_the_plateau_rule_ends_a_run_at_the_first_cycle_end_that_gains_too_little(tmp_path, generated_split):
    over = {**RESTARTS, "steps": 14, "plateau_gain": 2.0}  # no pass gains 2 IoU: it stops at the second end
    req = TrainRequest("diff-unet-small", generated_split, tmp_path / "run", val=generated_split, train_overrides=over)
    result = train(req, progress=False)
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert result["step"] == 6 and run["stopped"]["step"] == 6 and "under the plateau_gain 2.0" in run["stopped"][
        "reason"]
    passes = [json.loads(x)["step"] for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()
              if '"val"' in x]
    assert passes == [2, 6]  # every cycle end is validated
    assert torch.load(tmp_path / "run" / "last.pt", weights_only=True)["step"] == 6
    again = train(TrainRequest(**{**req.__dict__, "resume": True}), progress=False)
    assert again["step"] == 6  # a resumed run that already reached its plateau trains no further


def _copy_split(src, dst):
    shutil.copytree(src, dst)
    return dst


def _train_cmd(data, out, cfg, *extra):
    return [sys.executable, "-m", "scod_bench.cli", "train", "--model", "diff-unet-small", "--data", str(data),
            "--val", str(data), "--config", str(cfg), "--out", str(out), "--quiet", *extra]


def _losses(run):
    return [(r["step"], r["loss"]) for r in map(json.loads, (run / "metrics.jsonl").read_text().splitlines())
            if "loss" in r]


def _git(*args, cwd):
    subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True,
                   env={"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
                        "GIT_COMMITTER_EMAIL": "t@t", "PATH": "/usr/bin:/bin"})


@pytest.mark.parametrize("compressed", [False, True], ids=["plain", "xz"])
def test_a_run_committed_mid_way_resumes_in_a_fresh_clone_as_if_never_stopped(tmp_path, generated_split, compressed):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"model": {"width": 8}, "train": RESTARTS}))
    here = _copy_split(generated_split, tmp_path / "machine-a" / "data")
    ref = subprocess.run(_train_cmd(here, tmp_path / "ref", cfg), capture_output=True, text=True, timeout=600)
    assert ref.returncode == 0, ref.stderr

    # machine A: the run is killed after step 3; its folder is committed as the convention says (run.json,
    # metrics.jsonl and the one latest state file), best.pt and older states left out
    run = tmp_path / "machine-a" / "runs" / "r"
    kill_when_exists(_train_cmd(here, run, cfg), run / "checkpoints" / "step-0000004.pt")
    repo = tmp_path / "repo"
    kept = repo / "baselines" / "runs" / "r"
    (kept / "checkpoints").mkdir(parents=True)
    last = sorted((run / "checkpoints").glob("step-*.pt"))[-1]
    for f in (run / "run.json", run / "metrics.jsonl"):
        shutil.copy(f, kept / f.name)
    if compressed:  # as a state over the size limit is committed, and --resume reads it so
        (kept / "checkpoints" / f"{last.name}.xz").write_bytes(lzma.compress(last.read_bytes(), preset=9))
    else:
        shutil.copy(last, kept / "checkpoints" / last.name)
    assert not (kept / "best.pt").exists() and int(last.stem.split("-")[1]) >= 3
    _git("init", "-q", cwd=repo)
    _git("add", "-A", "-f", cwd=repo)
    _git("commit", "-q", "-m", "state", cwd=repo)

    # machine B: a fresh clone, the same split copied to another folder
    clone = tmp_path / "machine-b" / "clone"
    _git("clone", "-q", str(repo), str(clone), cwd=tmp_path)
    there = _copy_split(generated_split, tmp_path / "machine-b" / "elsewhere" / "data")
    moved = clone / "baselines" / "runs" / "r"
    resumed = subprocess.run(_train_cmd(there, moved, cfg, "--resume"), capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr

    assert _losses(moved) == _losses(tmp_path / "ref")  # the same steps and the same curve
    a, b = (torch.load(d / "model.pt", weights_only=True) for d in (tmp_path / "ref", moved))
    assert a["step"] == b["step"] and all(torch.equal(a["state_dict"][k], b["state_dict"][k]) for k in a["state_dict"])
    assert json.loads((moved / "run.json").read_text())["data"] == str(there)


def test_resume_refuses_a_split_with_other_contents_and_names_the_field(tmp_path, generated_split):
    over = {**RESTARTS, "steps": 2}
    train(TrainRequest("diff-unet-small", generated_split, tmp_path / "run", train_overrides=over), progress=False)
    other = _copy_split(generated_split, tmp_path / "other")
    manifest = json.loads((other / "manifest.json").read_text())
    manifest["files"] = manifest["files"][:1]
    (other / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(Exception, match="started with another data_id"):
        train(TrainRequest("diff-unet-small", other, tmp_path / "run", train_overrides=over, resume=True),
              progress=False)


def test_resume_of_a_run_recorded_before_split_identities_is_refused_with_the_reason(tmp_path, generated_split):
    over = {**RESTARTS, "steps": 2}
    run = tmp_path / "run"
    train(TrainRequest("diff-unet-small", generated_split, run, train_overrides=over), progress=False)
    record = json.loads((run / "run.json").read_text())
    del record["data_id"], record["val_id"]  # as a run.json written before splits had an identity reads
    (run / "run.json").write_text(json.dumps(record))
    with pytest.raises(ScodError, match=r"recorded before .*\(data_id\).*choose another --out"):
        train(TrainRequest("diff-unet-small", generated_split, run, train_overrides=over, resume=True),
              progress=False)


def test_the_warm_restart_factor_is_what_the_optimiser_applies(tmp_path, generated_split):
    over = {**RESTARTS, "steps": 2, "lr": 1e-3}
    train(TrainRequest("diff-unet-small", generated_split, tmp_path / "run", train_overrides=over), progress=False)
    lrs = [r["lr"] for r in map(json.loads, (tmp_path / "run" / "metrics.jsonl").read_text().splitlines())]
    sched = Restarts(2, 2)
    assert lrs == pytest.approx([1e-3 * sched.factor(1), 1e-3 * sched.factor(2)])  # logged after each step
    assert not math.isnan(lrs[-1])


def test_a_resumed_run_steps_in_the_precision_it_recorded_not_the_one_this_cpu_would_pick(tmp_path, generated_split):
    other = {"float32": "bfloat16-autocast", "bfloat16-autocast": "float32"}
    weights, precision = {}, {}
    for case in ("as recorded here", "recorded on another cpu"):
        run = tmp_path / case.replace(" ", "-")
        req = TrainRequest("diff-unet-small", generated_split, run, train_overrides={**RESTARTS, "cpu_bf16": True})
        train(req, progress=False)
        record = json.loads((run / "run.json").read_text())
        if case == "recorded on another cpu":  # as a run started where the CPU's bfloat16 support differs reads
            (run / "run.json").write_text(json.dumps({**record, "precision": other[record["precision"]]}))
        expected = json.loads((run / "run.json").read_text())["precision"]
        (run / "checkpoints" / "step-0000006.pt").unlink()
        train(TrainRequest(**{**req.__dict__, "resume": True}), progress=False)  # step 6 again, from step 5
        precision[case] = (expected, json.loads((run / "run.json").read_text())["precision"])
        weights[case] = torch.load(run / "model.pt", weights_only=True)["state_dict"]
    assert all(then == now for then, now in precision.values())
    a, b = weights.values()
    assert any(not torch.equal(a[k], b[k]) for k in a)  # step 6 ran in the recorded precision

def test_a_run_recorded_before_a_train_field_existed_resumes_while_that_field_keeps_its_default(tmp_path,
                                                                                                generated_split):
    run = tmp_path / "run"
    req = TrainRequest("diff-unet-small", generated_split, run, train_overrides=RESTARTS)
    train(req, progress=False)
    record = json.loads((run / "run.json").read_text())
    del record["train"]["fresh_lr"]  # as a run.json written before fresh_lr was a field reads
    (run / "run.json").write_text(json.dumps(record))
    with pytest.raises(ScodError, match="started with another train"):  # the other fields still count
        train(TrainRequest(**{**req.__dict__, "resume": True, "train_overrides": {**RESTARTS, "lr": 5e-3}}),
              progress=False)
    (run / "checkpoints" / "step-0000006.pt").unlink()
    train(TrainRequest(**{**req.__dict__, "resume": True}), progress=False)
    assert json.loads((run / "run.json").read_text())["train"]["fresh_lr"] is None


def test_a_fine_tune_whose_best_pass_is_step_0_stores_no_weights_for_it_and_resumes_them_from_init(
        tmp_path, generated_split):
    from scod_bench.models import build_model
    from scod_bench.models.checkpoint import model_checkpoint

    torch.manual_seed(5)
    torch.save(model_checkpoint("diff-unet-small", build_model("diff-unet-small"), 0), tmp_path / "start.pt")
    over = {"steps": 2, "batch_size": 2, "lr": 0.0, "val_every": 1, "checkpoint_every": 1}  # every pass ties step 0
    run = tmp_path / "run"
    req = TrainRequest("diff-unet-small", generated_split, run, val=generated_split, train_overrides=over,
                       init=tmp_path / "start.pt")
    train(req, progress=False)
    path = run / "checkpoints" / "step-0000001.pt"
    state = torch.load(path, weights_only=True)
    assert state["best"]["step"] == 0 and state["best"]["state_dict"] is None and state["best"]["weights_of"] == "init"

    # weights that moved since step 0: the resumed best pass must come from --init, not from the state's own
    state["state_dict"] = {k: v + 1 if v.is_floating_point() else v for k, v in state["state_dict"].items()}
    torch.save(state, path)
    (run / "checkpoints" / "step-0000002.pt").unlink()
    train(TrainRequest(**{**req.__dict__, "resume": True}), progress=False)
    selected = torch.load(run / "model.pt", weights_only=True)
    start = torch.load(tmp_path / "start.pt", weights_only=True)["state_dict"]
    assert json.loads((run / "run.json").read_text())["selected"]["step"] == 0
    assert all(torch.equal(selected["state_dict"][k], v) for k, v in start.items())


def test_a_state_saved_at_its_best_pass_holds_the_weights_once_and_resumes_to_the_same_model(tmp_path,
                                                                                              generated_split):
    over = {**RESTARTS, "checkpoint_every": 1000}  # states at the cycle ends 2 and 6, each validated
    run = tmp_path / "run"
    req = TrainRequest("diff-unet-small", generated_split, run, val=generated_split, train_overrides=over)
    train(req, progress=False)
    state = torch.load(run / "checkpoints" / "step-0000002.pt", weights_only=True)
    assert state["best"]["step"] == 2 and state["best"]["state_dict"] is None  # the first pass is the best so far
    uninterrupted = torch.load(run / "model.pt", weights_only=True)
    losses = _losses(run)

    (run / "checkpoints" / "step-0000006.pt").unlink()
    train(TrainRequest(**{**req.__dict__, "resume": True}), progress=False)
    resumed = torch.load(run / "model.pt", weights_only=True)
    assert _losses(run) == losses and resumed["step"] == uninterrupted["step"]
    assert all(torch.equal(resumed["state_dict"][k], v) for k, v in uninterrupted["state_dict"].items())
