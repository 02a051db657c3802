"""Mask-model API and baselines: shapes, learning, checkpoints, user models, predict -> evaluate, resume."""

import dataclasses
import hashlib
import json
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from killing import kill_when_exists

from scod_bench.data.torch_dataset import SCODDataset
from scod_bench.evaluation.evaluate import evaluate
from scod_bench.evaluation.predictions import load_schema
from scod_bench.models import build_model, list_models
from scod_bench.models.base import final_logits
from scod_bench.models.checkpoint import load_model, model_checkpoint
from scod_bench.models.predict import write_predictions
from scod_bench.models.train import TrainRequest, train

PARAMS = {"flownet-s": (38.0e6, 39.5e6), "flownet-s-small": (2.2e6, 2.6e6), "raft": (5.0e6, 5.5e6),
          "raft-small": (0.9e6, 1.1e6), "naive": (0, 0), "aligned-subtraction": (0, 0), "diff-unet": (1.8e6, 2.1e6),
          "diff-unet-small": (0.45e6, 0.52e6), "raft-small-diff": (0.9e6, 1.1e6),
          "flownet-s-small-diff": (2.2e6, 2.6e6), "diff-unet-small-outcome": (0.46e6, 0.53e6),
          "raft-small-diff-refine": (0.9e6, 1.1e6)}
USER_MODEL = '''
from dataclasses import dataclass
import torch
from torch import nn
from scod_bench.models.base import MaskModel

class TinyNet(MaskModel):
    @dataclass
    class Config:
        width: int = 4

    def __init__(self, cfg):
        super().__init__(cfg)
        self.net = nn.Sequential(nn.Conv2d(6, cfg.width, 3, padding=1), nn.ReLU(), nn.Conv2d(cfg.width, 2, 1))

    def forward(self, obs1, obs2):
        return self.net(torch.cat([obs1, obs2], 1))
'''


@pytest.fixture(scope="module")
def batch(generated_split):
    ds = SCODDataset(generated_split)
    items = [ds[i] for i in range(len(ds))]
    return (torch.stack([it["obs1"] for it in items]), torch.stack([it["obs2"] for it in items]),
            torch.stack([it["masks"] for it in items]), torch.stack([it["outcome"] for it in items]))


def test_every_baseline_is_registered():
    assert set(PARAMS) <= set(list_models())


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_forward_on_a_128_batch_gives_two_full_resolution_logit_maps(name, batch):
    model = build_model(name).eval()
    lo, hi = PARAMS[name]
    assert lo <= sum(p.numel() for p in model.parameters()) <= hi
    with torch.no_grad():
        out = model(batch[0][:2], batch[1][:2])
    assert final_logits(out).shape == (2, 2, 128, 128)


@pytest.mark.parametrize("name, overrides, lr", [("flownet-s-small", {}, 1e-3), ("raft-small", {"iters": 3}, 1e-3),
                                                ("diff-unet", {"width": 16}, 1e-2),
                                                ("diff-unet-small-outcome", {}, 1e-3)])
def test_a_few_steps_on_a_fixed_batch_reduce_the_loss(name, overrides, lr, batch):
    torch.manual_seed(0)
    model = build_model(name, overrides).train()
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    obs1, obs2, masks, _ = batch
    losses = []
    for _ in range(15):
        loss = model.loss(model(obs1, obs2), masks)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.7 * losses[0], losses


def test_the_outcome_encoded_in_target_masks_is_the_labelled_outcome(batch):
    from scod_bench.models.diff_unet import outcome_of_masks

    _, _, masks, outcome = batch
    assert len(set(outcome.tolist())) == 3 and torch.equal(outcome_of_masks(masks), outcome)


@pytest.mark.parametrize("compose", ["soft", "hard"])
@pytest.mark.parametrize("call, coverage", [("identical", 0.0), ("different", 1.0)])
def test_an_outcome_head_sure_of_identical_or_different_gives_the_labellers_masks(call, coverage, compose, batch):
    from scod_bench.core.tuples import OUTCOMES
    from scod_bench.evaluation.metrics import OutcomeRule

    model = build_model("diff-unet-small-outcome", {"outcome_masks": compose}).eval()
    with torch.no_grad():
        model.outcome[-1].bias.copy_(torch.tensor([30.0 if o == call else -30.0 for o in OUTCOMES]))
        masks = torch.sigmoid(final_logits(model(batch[0], batch[1]))) > 0.5
    assert masks.float().mean().item() == coverage
    cov = masks.float().mean((2, 3))
    assert {OutcomeRule().classify(float(a), float(b)) for a, b in cov} == {OUTCOMES.index(call)}


@pytest.mark.parametrize("compose", ["soft", "hard"])
def test_composed_masks_stay_finite_under_bfloat16_autocast_when_the_call_is_sure(compose, batch):
    from scod_bench.core.tuples import OUTCOMES

    model = build_model("diff-unet-small-outcome", {"outcome_masks": compose}).eval()
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        model.outcome[-1].bias.copy_(torch.tensor([30.0 if o == "different" else -30.0 for o in OUTCOMES]))
        call, logits = model(batch[0], batch[1])
    assert logits.dtype == torch.float32 and torch.isfinite(logits).all()
    assert torch.isfinite(model.loss([call, logits], batch[2])).item()


def test_hard_outcome_masks_are_the_map_itself_where_the_call_is_moved(batch):
    from scod_bench.core.tuples import OUTCOMES

    model = build_model("diff-unet-small-outcome", {"outcome_masks": "hard"}).eval()
    with torch.no_grad():
        model.outcome[-1].bias.copy_(torch.tensor([30.0 if o == "moved" else -30.0 for o in OUTCOMES]))
        _, masks = model(batch[0], batch[1])
        maps = torch.cat([model.one_way(batch[0], batch[1]), model.one_way(batch[1], batch[0])], 1)
    assert torch.allclose(masks, maps, atol=1e-5)


def test_the_outcome_call_is_the_same_in_either_order_and_the_masks_swap(batch):
    torch.manual_seed(0)
    model = build_model("diff-unet-small-outcome").eval()
    with torch.no_grad():
        call_a, masks_a = model(batch[0], batch[1])
        call_b, masks_b = model(batch[1], batch[0])
    assert torch.allclose(call_a, call_b, atol=1e-5) and torch.allclose(masks_a, masks_b.flip(1), atol=1e-4)


def test_checkpoint_round_trips_weights_and_config(tmp_path, batch):
    torch.manual_seed(1)
    model = build_model("raft-small", {"iters": 2}).eval()
    torch.save(model_checkpoint("raft-small", model, 7), tmp_path / "m.pt")
    loaded, name = load_model(None, tmp_path / "m.pt")
    assert name == "raft-small" and loaded.cfg.iters == 2
    with torch.no_grad():
        assert torch.equal(final_logits(model(batch[0], batch[1])), final_logits(loaded.eval()(batch[0], batch[1])))


def test_a_checkpoint_for_another_model_is_refused(tmp_path):
    from scod_bench.core.errors import ConfigError

    torch.save(model_checkpoint("naive", build_model("naive"), 0), tmp_path / "m.pt")
    with pytest.raises(ConfigError, match="is for model 'naive', not --model 'raft'"):
        load_model("raft", tmp_path / "m.pt")


def test_a_model_from_a_user_file_loads_by_path_and_trains(tmp_path, generated_split):
    f = tmp_path / "my_model.py"
    f.write_text(USER_MODEL)
    model = build_model(f"{f}:TinyNet", {"width": 3})
    assert model.cfg.width == 3
    res = train(TrainRequest(f"{f}:TinyNet", generated_split, tmp_path / "run",
                             train_overrides={"steps": 3, "batch_size": 2, "lr": 1e-3}), progress=False)
    assert res["step"] == 3 and (tmp_path / "run" / "model.pt").exists()
    loaded, name = load_model(f"{f}:TinyNet", tmp_path / "run" / "model.pt")  # the user names the file
    assert name == f"{f}:TinyNet"


def test_predictions_validate_against_the_schema_and_the_evaluator_accepts_them(tmp_path, generated_split):
    import jsonschema

    out = tmp_path / "p.jsonl"
    torch.manual_seed(0)
    res = write_predictions(build_model("flownet-s-small"), generated_split, out, swap=True, progress=False)
    assert res["tuples"] == 4
    v = jsonschema.Draft202012Validator(load_schema())
    for line in out.read_text().splitlines():
        v.validate(json.loads(line))
    report = evaluate(out, generated_split)
    assert report["predictions"]["swapped"] and report["metrics"]["accuracy"]["n"] == 4


def test_naive_is_fitted_on_val_and_picks_a_threshold(tmp_path, generated_split):
    res = train(TrainRequest("naive", generated_split, tmp_path / "run", val=generated_split), progress=False)
    assert 0.0 < res["val"]["tau"] <= 0.3
    loaded, _ = load_model("naive", tmp_path / "run" / "model.pt")
    assert float(loaded.tau) == pytest.approx(res["val"]["tau"])


def _config(tmp_path, steps: int = 8):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"model": {"iters": 2}, "train": {"steps": steps, "batch_size": 2, "checkpoint_every": 2,
                                                                "log_every": 1, "threads": 1}}))
    return cfg


def _train_cmd(data, out, cfg, *extra):
    return [sys.executable, "-m", "scod_bench.cli", "train", "--model", "raft-small", "--data", str(data),
            "--config", str(cfg), "--out", str(out), "--quiet", *extra]


def test_init_starts_a_run_from_the_given_weights_and_records_them(tmp_path, generated_split):
    from scod_bench.core.errors import ConfigError

    over = {"steps": 1, "batch_size": 2, "lr": 0.0, "weight_decay": 0.0}
    torch.manual_seed(5)
    start = build_model("diff-unet-small")
    torch.save(model_checkpoint("diff-unet-small", start, 0), tmp_path / "start.pt")
    train(TrainRequest("diff-unet-small", generated_split, tmp_path / "ft", train_overrides=over,
                       init=tmp_path / "start.pt"), progress=False)
    tuned = torch.load(tmp_path / "ft" / "model.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(tuned[k], v) for k, v in start.state_dict().items())  # lr 0: the init weights, not seed 0's
    run = json.loads((tmp_path / "ft" / "run.json").read_text())
    assert run["init"]["sha256"] == hashlib.sha256((tmp_path / "start.pt").read_bytes()).hexdigest()
    with pytest.raises(ConfigError, match="use the same --model"):
        train(TrainRequest("diff-unet", generated_split, tmp_path / "other", train_overrides=over,
                           init=tmp_path / "start.pt"), progress=False)


def test_a_fine_tune_validates_its_starting_weights_at_step_0_and_selects_among_them(tmp_path, generated_split):
    from scod_bench.models.train import validate

    torch.manual_seed(5)
    start = build_model("diff-unet-small")
    torch.save(model_checkpoint("diff-unet-small", start, 0), tmp_path / "start.pt")
    over = {"steps": 1, "batch_size": 2, "lr": 0.0, "weight_decay": 0.0, "val_every": 1, "log_every": 1}
    train(TrainRequest("diff-unet-small", generated_split, tmp_path / "ft", val=generated_split,
                       train_overrides=over, init=tmp_path / "start.pt"), progress=False)
    passes = [json.loads(x) for x in (tmp_path / "ft" / "metrics.jsonl").read_text().splitlines() if '"val"' in x]
    assert [p["step"] for p in passes] == [0, 1]
    assert passes[0]["val"] == validate(start.eval(), generated_split, "cpu", 16)  # the --init weights' own pass
    run = json.loads((tmp_path / "ft" / "run.json").read_text())
    assert run["selected"]["step"] == 0  # lr 0: step 1 ties step 0, and a tie keeps the earlier pass


def test_a_refined_variant_starts_from_the_shared_weights_of_its_base_model_and_predicts_as_it(tmp_path,
                                                                                               generated_split):
    torch.manual_seed(3)
    base = build_model("raft-small-diff", {"iters": 2})
    torch.save(model_checkpoint("raft-small-diff", base, 0), tmp_path / "base.pt")
    over = {"steps": 1, "batch_size": 2, "lr": 0.0, "weight_decay": 0.0}
    train(TrainRequest("raft-small-diff-refine", generated_split, tmp_path / "ft", model_overrides={"iters": 2},
                       train_overrides=over, init=tmp_path / "base.pt"), progress=False)
    run = json.loads((tmp_path / "ft" / "run.json").read_text())
    assert run["init"]["shared_from"] == "raft-small-diff" and run["init"]["fresh"] == ["refine"]
    refined, _ = load_model(None, tmp_path / "ft" / "model.pt")
    ds = SCODDataset(generated_split)
    a, b = ds[0]["obs1"][None], ds[0]["obs2"][None]
    with torch.no_grad():
        assert torch.allclose(final_logits(refined.eval()(a, b)), final_logits(base.eval()(a, b)), atol=1e-5)


def test_fresh_lr_trains_only_the_parts_an_init_did_not_supply_when_lr_is_0(tmp_path, generated_split):
    torch.manual_seed(3)
    base = build_model("raft-small-diff", {"iters": 2})
    torch.save(model_checkpoint("raft-small-diff", base, 0), tmp_path / "base.pt")
    over = {"steps": 2, "batch_size": 2, "lr": 0.0, "fresh_lr": 1e-2, "weight_decay": 0.0}
    train(TrainRequest("raft-small-diff-refine", generated_split, tmp_path / "ft", model_overrides={"iters": 2},
                       train_overrides=over, init=tmp_path / "base.pt"), progress=False)
    after = torch.load(tmp_path / "ft" / "model.pt", weights_only=True)["state_dict"]
    before = base.state_dict()
    assert all(torch.equal(after[k], v) for k, v in before.items())  # every shared weight where it was
    assert after["refine.net.6.weight"].abs().max() > 0  # the refiner's last layer, zero at the start, moved


def test_fresh_lr_without_an_init_that_leaves_parts_fresh_is_refused_before_the_run_folder(tmp_path,
                                                                                          generated_split):
    from scod_bench.core.errors import ConfigError

    with pytest.raises(ConfigError, match="fresh_lr needs --init"):
        train(TrainRequest("raft-small-diff-refine", generated_split, tmp_path / "ft", model_overrides={"iters": 2},
                           train_overrides={"steps": 1, "batch_size": 2, "fresh_lr": 1e-3}), progress=False)
    assert not (tmp_path / "ft").exists()


def test_init_refuses_weights_that_do_not_fit_the_model(tmp_path, generated_split):
    from scod_bench.core.errors import ConfigError

    torch.save(model_checkpoint("raft-small", build_model("raft-small", {"iters": 2}), 0), tmp_path / "base.pt")
    with pytest.raises(ConfigError, match="whose weights include all of the checkpoint's"):
        train(TrainRequest("raft-small-diff-refine", generated_split, tmp_path / "ft", model_overrides={"iters": 2},
                           train_overrides={"steps": 1, "batch_size": 2}, init=tmp_path / "base.pt"), progress=False)


def test_a_killed_training_resumes_from_its_last_checkpoint_to_the_same_weights(tmp_path, generated_split):
    cfg = _config(tmp_path)
    ref = subprocess.run(_train_cmd(generated_split, tmp_path / "ref", cfg), capture_output=True, text=True,
                         timeout=600)
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "killed"
    target = out / "checkpoints" / "step-0000004.pt"
    kill_when_exists(_train_cmd(generated_split, out, cfg), target)
    assert target.exists() and not (out / "model.pt").exists()
    again = subprocess.run(_train_cmd(generated_split, out, cfg), capture_output=True, text=True, timeout=600)
    assert again.returncode == 2 and "pass --resume" in again.stderr
    resumed = subprocess.run(_train_cmd(generated_split, out, cfg, "--resume"), capture_output=True, text=True,
                             timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    steps = [json.loads(x)["step"] for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert steps == list(range(1, 9))
    a = torch.load(tmp_path / "ref" / "model.pt", weights_only=True)["state_dict"]
    b = torch.load(out / "model.pt", weights_only=True)["state_dict"]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_resume_accepts_a_run_whose_config_holds_tuples(tmp_path, generated_split):
    over = {"steps": 1, "batch_size": 2, "checkpoint_every": 1}
    req = TrainRequest("flownet-s-small", generated_split, tmp_path / "run", train_overrides=over)
    train(req, progress=False)  # FlowNet-S's scale_weights is a tuple; run.json stores it as a list
    train(dataclasses.replace(req, resume=True), progress=False)
    assert (tmp_path / "run" / "model.pt").exists()


def test_cpu_bf16_autocast_computes_matmuls_in_bfloat16():
    from scod_bench.models.device import autocast_for

    with autocast_for("cpu", cpu_bf16=True):
        assert torch.mm(torch.ones(2, 2), torch.ones(2, 2)).dtype == torch.bfloat16
    with autocast_for("cpu"):
        assert torch.mm(torch.ones(2, 2), torch.ones(2, 2)).dtype == torch.float32


def test_cpu_bf16_runs_the_step_in_bfloat16_only_on_a_cpu_with_native_bfloat16(tmp_path, generated_split):
    from scod_bench.models.device import cpu_has_native_bf16

    weights, precision = {}, {}
    for flag in (False, True):
        over = {"steps": 2, "batch_size": 2, "cpu_bf16": flag}
        train(TrainRequest("diff-unet-small", generated_split, tmp_path / str(flag), train_overrides=over),
              progress=False)
        weights[flag] = torch.load(tmp_path / str(flag) / "model.pt", weights_only=True)["state_dict"]
        precision[flag] = json.loads((tmp_path / str(flag) / "run.json").read_text())["precision"]
    native = cpu_has_native_bf16()
    assert precision == {False: "float32", True: "bfloat16-autocast" if native else "float32"}
    assert all(v.dtype == torch.float32 for v in weights[True].values() if v.is_floating_point())
    differs = any(not torch.equal(weights[False][k], weights[True][k]) for k in weights[False])
    assert differs == native  # same seed: other math only where bfloat16 actually ran


@pytest.mark.parametrize("path", sorted((Path(__file__).resolve().parents[1] / "baselines" / "configs").glob("*.json")),
                         ids=lambda p: p.stem)
def test_shipped_baseline_configs_are_valid(path):
    from scod_bench.models import list_models, make_config, resolve
    from scod_bench.models.train import config_model, make_train_config, read_config_file

    name = max((n for n in list_models() if path.stem.startswith(n)), key=len)  # <model>[-variant][-cpu].json
    assert config_model(path, name) == name  # a config naming its model names the one its file is named for
    model_over, train_over = read_config_file(path)
    cls, preset = resolve(name)
    make_config(cls, preset, model_over)
    make_train_config(cls, train_over)


@pytest.mark.parametrize("stem", ["raft-small-diff-mix", "flownet-s-small-diff-mix", "diff-unet-small-outcome-mix"])
def test_a_from_scratch_recipe_names_its_model_so_train_needs_no_model_option(stem):
    from scod_bench.models.train import config_model

    path = Path(__file__).resolve().parents[1] / "baselines" / "configs" / f"{stem}.json"
    assert config_model(path, None) == json.loads(path.read_text())["model_name"]


def test_a_model_option_that_contradicts_the_config_is_refused(tmp_path):
    from scod_bench.core.errors import ConfigError
    from scod_bench.models.train import config_model

    path = tmp_path / "recipe.json"
    path.write_text(json.dumps({"model_name": "raft-small-diff", "model": {}, "train": {}}))
    with pytest.raises(ConfigError, match="is a recipe for raft-small-diff"):
        config_model(path, "flownet-s-small")
    with pytest.raises(ConfigError, match="pass --model NAME"):
        config_model(None, None)


def test_training_and_prediction_leave_subnormal_floats_on(tmp_path, generated_split):
    """CPU runs flush subnormals for speed inside train/predict only; the global flag is restored."""
    from scod_bench.models.predict import PredictRequest, predict

    train(TrainRequest("raft-small", generated_split, tmp_path / "run", model_overrides={"iters": 1},
                       train_overrides={"steps": 1, "batch_size": 2}), progress=False)
    assert torch.tensor(1e-40) != 0
    predict(PredictRequest(None, tmp_path / "run" / "model.pt", generated_split, tmp_path / "p.jsonl"),
            progress=False)
    assert torch.tensor(1e-40) != 0


@pytest.mark.parametrize("h, w, levels, radius", [(16, 16, 4, 3), (16, 24, 4, 4), (17, 15, 3, 2)])
def test_the_fixed_correlation_lookup_equals_grid_sample_of_the_pooled_pyramid(h, w, levels, radius):
    from scod_bench.models.raft import FixedCorrelation

    torch.manual_seed(0)
    corr = FixedCorrelation(levels, radius)
    f1, f2 = torch.randn(2, 32, h, w), torch.randn(2, 32, h, w)
    fast, ref = corr(f1, f2), corr.reference(f1, f2)
    assert fast.shape == ref.shape == (2, levels * (2 * radius + 1) ** 2, h, w)
    assert torch.allclose(fast, ref, atol=1e-5)


@pytest.mark.parametrize("small", [True, False])
def test_the_prepared_update_step_computes_raft_s_update_block_and_its_gradients(small):
    """``prepare`` + ``step`` (loop-invariant shares hoisted) is ``UpdateBlock.forward``, gradients included."""
    from scod_bench.models.raft import UpdateBlock

    torch.manual_seed(0)
    hidden, context, planes = (96, 64, 4 * 49) if small else (128, 128, 4 * 81)
    block = UpdateBlock(planes, hidden, context, small)
    h, ctx, corr = torch.randn(2, hidden, 16, 16), torch.randn(2, context, 16, 16), torch.randn(2, planes, 16, 16)
    mask = torch.randn(2, 2, 16, 16)
    outs = {}
    for way in ("forward", "step"):
        block.zero_grad()
        got = block(h, ctx, corr, mask) if way == "forward" else block.step(h, block.prepare(ctx, corr), mask)
        sum(t.square().sum() for t in got if t is not None).backward()
        outs[way] = ([t for t in got if t is not None], [p.grad.clone() for p in block.parameters()])
    for a, b in zip(*(outs[w][0] for w in outs)):
        assert torch.allclose(a, b, atol=1e-5, rtol=1e-4)
    for a, b in zip(*(outs[w][1] for w in outs)):
        assert torch.allclose(a, b, atol=1e-4, rtol=1e-3)


def _selection_run(tmp_path, generated_split, steps: int = 3, **extra):
    over = {"steps": steps, "batch_size": 2, "val_every": 1, "checkpoint_every": 1, "lr": 1e-2, **extra}
    return TrainRequest("diff-unet-small", generated_split, tmp_path / "run", val=generated_split,
                        train_overrides=over)


def test_model_pt_is_the_best_validation_pass_and_last_pt_the_last_step(tmp_path, generated_split):
    result = train(_selection_run(tmp_path, generated_split), progress=False)
    out = tmp_path / "run"
    passes = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines() if '"val"' in x]
    assert [p["step"] for p in passes] == [1, 2, 3]
    for p in passes:
        assert p["score"] == pytest.approx((p["val"]["movable_iou"] or 0) + (p["val"]["balanced_accuracy"] or 0))
    best = max(passes, key=lambda p: (p["score"], -p["step"]))  # ties keep the earlier step
    model, last = (torch.load(out / f, weights_only=True) for f in ("model.pt", "last.pt"))
    assert model["step"] == best["step"] == result["selected_step"] and last["step"] == 3
    assert json.loads((out / "run.json").read_text())["selected"] == {
        "step": best["step"], "select_on": "movable_iou+balanced_accuracy", "score": best["score"]}


def test_a_resumed_run_selects_as_an_uninterrupted_one(tmp_path, generated_split):
    ref = train(_selection_run(tmp_path / "ref", generated_split), progress=False)
    part = _selection_run(tmp_path / "cut", generated_split)
    train(part, progress=False)
    (tmp_path / "cut" / "run" / "model.pt").unlink()
    for p in sorted((tmp_path / "cut" / "run" / "checkpoints").glob("*.pt"))[-1:]:
        p.unlink()  # killed after the step-3 validation, before its checkpoint: resumes from step 2
    resumed = train(dataclasses.replace(part, resume=True), progress=False)
    assert resumed["selected_step"] == ref["selected_step"]
    a, b = (torch.load(d / "run" / "model.pt", weights_only=True)["state_dict"] for d in (tmp_path / "ref",
                                                                                        tmp_path / "cut"))
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_an_unknown_selection_metric_is_refused_with_the_choices():
    from scod_bench.core.errors import ConfigError
    from scod_bench.models.train import make_train_config
    from scod_bench.models.diff_unet import DiffUNet

    with pytest.raises(ConfigError, match="select_on names unknown metric.*'iou'.*movable_iou"):
        make_train_config(DiffUNet, {"select_on": "iou+balanced_accuracy"})


def test_an_interrupted_training_names_its_last_checkpoint_and_the_resume_hint(tmp_path, generated_split):
    import os
    import signal
    import time

    # 120 steps, and the poll waits for any state file (the trainer keeps the last two, so step 2's is gone by
    # step 6): the interrupt lands while it runs even when a loaded machine starves this poll for seconds
    cfg, out = _config(tmp_path, steps=120), tmp_path / "run"
    # a pytest-xdist worker may run with SIGINT ignored, which a child inherits: give the trainer the default
    proc = subprocess.Popen(_train_cmd(generated_split, out, cfg), stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 300
    while not any((out / "checkpoints").glob("step-*.pt")) and proc.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGINT)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    assert "interrupted; last checkpoint: step" in err
    printed = shlex.split(err.split("continue with:\n")[1].splitlines()[0])
    assert printed[:2] == ["scod-bench", "train"] and "--resume" in printed
    resumed = subprocess.run([sys.executable, "-m", "scod_bench.cli", *[c for c in printed[1:] if c != "--quiet"]],
                             capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0 and f"resumed {out} at step" in resumed.stderr, resumed.stderr
