"""Throughput of ``scod-bench train`` itself: this tree against a baseline commit, timed in the same run.

Usage: python bench/bench_train.py --data TRAIN_DIR [--baseline REF] [--configs CFG ...] [--steps 40]
                                   [--warmup 10] [--rounds 2] [--baseline-precision float32|config]
                                   [--curves STEPS] [--json OUT]

Each config (default: the three learned baselines' recipes in baselines/configs/) is trained for
``--steps`` steps by the real trainer, data loading and augmentation included, once with the code of
``--baseline`` (checked out into a temporary git worktree) and once with this tree, alternating for
``--rounds`` rounds. samples/s is read from each run's metrics.jsonl over the steps after
``--warmup`` (logged every 5 steps; checkpoints and validation off). The baseline's ``cpu_bf16``
is forced off by default (``--baseline-precision float32``): on a CPU without native bfloat16 the
shipped recipe's bfloat16 step falls back to reference kernels, and this tree trains it in float32
(``--baseline-precision config`` times the recipe exactly as written). The reference printed first is
bench_models.py's plain conv stack trained the same way in the same run (GFLOP/s of a convolution-bound
step on this machine).

Each config's line ends with where its step's time goes (this tree, one profiled step on random
inputs of the recipe's batch): the share in convolutions (forward and backward) and the GFLOP/s the
step reaches (forward FLOPs x 3), next to the reference's: a step that spends most of its time in
convolutions running near the reference's rate is bound by the convolutions' arithmetic.

``--curves N`` also trains each config N steps three times: the baseline code and this tree with
seed 0, and this tree with seed 1, and prints the mean absolute difference of the logged losses
(10-step means) between the two codes next to the one between the two seeds (seed noise).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = [ROOT / "baselines" / "configs" / f"{n}.json"
           for n in ("raft-small-diff-mix", "diff-unet-small-outcome-mix", "flownet-s-small-diff-mix")]
LOG_EVERY = 5


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, required=True, help="train split directory (e.g. a mini train-mix)")
    p.add_argument("--baseline", default="3344e4f", help="git commit or ref of the code to compare with")
    p.add_argument("--configs", type=Path, nargs="+", default=CONFIGS)
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--warmup", type=int, default=10, help="steps left out of the rate (default 10)")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--baseline-precision", choices=("float32", "config"), default="float32")
    p.add_argument("--curves", type=int, default=0, metavar="STEPS", help="also compare loss curves")
    p.add_argument("--json", type=Path, default=None, help="write the results here too")
    return p.parse_args(argv)


def bench_config(path: Path, out: Path, known: set[str] | None, overrides: dict) -> Path:
    """A copy of the recipe ``path`` for timing: ``overrides`` applied, fields ``known`` does not hold
    dropped (an older trainer), no checkpoint or validation inside the timed steps."""
    doc = json.loads(path.read_text())
    train = {**doc.get("train", {}), "log_every": LOG_EVERY, "val_every": 0, "checkpoint_every": 10 ** 6,
             "max_train_tuples": None, **overrides}
    if known is not None:
        train = {k: v for k, v in train.items() if k in known}
    out.write_text(json.dumps({**doc, "train": train}))
    return out


def trainer_fields(tree: Path) -> set[str]:
    """The TrainConfig fields of the trainer in ``tree``."""
    code = "import dataclasses, json; from scod_bench.models.train import TrainConfig; " \
           "print(json.dumps([f.name for f in dataclasses.fields(TrainConfig)]))"
    res = subprocess.run([sys.executable, "-c", code], env=_env(tree), capture_output=True, text=True, check=True)
    return set(json.loads(res.stdout))


def _env(tree: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(tree)}


def run_train(tree: Path, config: Path, data: Path, out: Path, steps: int) -> list[dict]:
    """Train with the code of ``tree``; the metrics.jsonl lines."""
    cmd = [sys.executable, "-m", "scod_bench.cli", "train", "--config", str(config), "--data", str(data),
           "--out", str(out), "--steps", str(steps), "--quiet"]
    res = subprocess.run(cmd, env=_env(tree), cwd=tree, capture_output=True, text=True)
    if res.returncode:
        raise RuntimeError(f"train failed under {tree}: {res.stderr.strip()[-400:]}")
    return [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines() if x.strip()]


def rate(lines: list[dict], batch: int, warmup: int) -> float:
    """samples/s between the first logged step >= ``warmup`` and the last."""
    logged = [x for x in lines if "elapsed_s" in x and x["step"] >= warmup]
    a, b = logged[0], logged[-1]
    return batch * (b["step"] - a["step"]) / (b["elapsed_s"] - a["elapsed_s"])


def reference_gflops() -> float:
    """bench_models.py's conv stack: training GFLOP/s (forward FLOPs x 3) at batch 8, this process."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    sys.path.insert(0, str(ROOT / "bench"))
    from bench_models import Reference, _train_rate

    torch.set_num_threads(2)
    model, a, b = Reference(), torch.rand(8, 3, 128, 128), torch.rand(8, 3, 128, 128)
    masks = (torch.rand(8, 2, 128, 128) > 0.5).float()
    with torch.no_grad(), FlopCounterMode(display=False) as fc:
        model(a[:1], b[:1])
    return 3 * fc.get_total_flops() * _train_rate(model, a, b, masks, 3, False) / 1e9


def machine() -> str:
    import torch

    from scod_bench.models.device import cpu_has_native_bf16

    cpu = platform.processor() or platform.machine()
    try:
        cpu = next(x.split(":", 1)[1].strip() for x in Path("/proc/cpuinfo").read_text().splitlines()
                   if x.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return (f"{cpu}, {os.cpu_count()} CPUs, torch {torch.__version__}, native bfloat16: "
            f"{'yes' if cpu_has_native_bf16() else 'no'}")


CONV_OPS = ("aten::mkldnn_convolution", "aten::convolution_backward", "aten::_slow_conv2d_forward",
            "aten::_slow_conv2d_backward", "aten::mkldnn_convolution_backward")


def step_profile(cfg: Path) -> dict:
    """One training step of ``cfg``'s model (this tree, float32, random inputs): convolution share of the
    self CPU time and GFLOP/s (forward FLOPs x 3 per sample over the step's wall time)."""
    import time

    import torch
    from torch.profiler import ProfilerActivity, profile
    from torch.utils.flop_counter import FlopCounterMode

    from scod_bench.models import build_model, make_config, resolve
    from scod_bench.models.device import flush_denormals
    from scod_bench.models.train import make_optimizer, make_train_config

    doc = json.loads(cfg.read_text())
    cls, preset = resolve(doc["model_name"])
    tcfg = make_train_config(cls, {**doc["train"], "cpu_bf16": False})
    torch.manual_seed(0)
    model = cls(make_config(cls, preset, doc.get("model", {})))
    opt, sched = make_optimizer(model, tcfg)
    b = tcfg.batch_size
    a, o2, masks = torch.rand(b, 3, 128, 128), torch.rand(b, 3, 128, 128), (torch.rand(b, 2, 128, 128) > .5).float()
    with torch.no_grad(), FlopCounterMode(display=False) as fc:
        model(a[:1], o2[:1])

    def step():
        loss = model.loss(model(a, o2), masks)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    with flush_denormals(True):
        step()
        t = time.perf_counter()
        step()
        wall = time.perf_counter() - t
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            step()
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    conv = sum(e.self_cpu_time_total for e in events if e.key in CONV_OPS)
    return {"conv_share": conv / total, "gflops": 3 * fc.get_total_flops() * b / wall / 1e9}


def loss_curve(lines: list[dict]) -> list[float]:
    return [x["loss"] for x in lines if "loss" in x]


def mean_abs_gap(a: list[float], b: list[float], span: int = 2) -> float:
    """Mean |a - b| of ``span``-line means (10 steps at LOG_EVERY 5)."""
    means = [[statistics.fmean(c[i:i + span]) for i in range(0, min(len(a), len(b)) - span + 1, span)] for c in (a, b)]
    return statistics.fmean(abs(x - y) for x, y in zip(*means))


def main(argv=None) -> int:
    args = parse_args(argv)
    results = {"machine": machine(), "baseline": args.baseline, "steps": args.steps, "warmup": args.warmup,
               "rounds": args.rounds, "baseline_precision": args.baseline_precision, "configs": {}}
    print(results["machine"])
    with tempfile.TemporaryDirectory(prefix="scod-bench-train-") as tmp:
        tmp = Path(tmp)
        old_tree = tmp / "baseline"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(old_tree), args.baseline],
                       check=True, capture_output=True)
        try:
            results["reference_gflops"] = reference_gflops()
            print(f"reference conv stack: {results['reference_gflops']:.0f} GFLOP/s training, same run")
            old_known = trainer_fields(old_tree)
            for cfg in args.configs:
                results["configs"][cfg.stem] = one_config(cfg, args, tmp, old_tree, old_known)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old_tree)],
                           capture_output=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n")
    return 0


def one_config(cfg: Path, args, tmp: Path, old_tree: Path, old_known: set[str]) -> dict:
    batch = json.loads(cfg.read_text())["train"].get("batch_size", 8)
    old_over = {"cpu_bf16": False} if args.baseline_precision == "float32" else {}
    old_cfg = bench_config(cfg, tmp / f"{cfg.stem}-old.json", old_known, old_over)
    new_cfg = bench_config(cfg, tmp / f"{cfg.stem}-new.json", None, {})
    rates: dict[str, list[float]] = {"baseline": [], "this tree": []}
    for r in range(args.rounds):
        for side, tree, c in (("baseline", old_tree, old_cfg), ("this tree", ROOT, new_cfg)):
            lines = run_train(tree, c, args.data, tmp / f"{cfg.stem}-{side}-{r}".replace(" ", "-"), args.steps)
            rates[side].append(rate(lines, batch, args.warmup))
    old, new = (statistics.median(rates[k]) for k in ("baseline", "this tree"))
    prof = step_profile(cfg)
    row = {"baseline_samples_per_s": rates["baseline"], "samples_per_s": rates["this tree"], "ratio": new / old,
           "profile": prof}
    print(f"{cfg.stem:<32} baseline {old:6.1f}  this tree {new:6.1f} samples/s  ratio {new / old:.2f}x "
          f"(medians of {args.rounds}); step {100 * prof['conv_share']:.0f} % convolutions, "
          f"{prof['gflops']:.0f} GFLOP/s")
    if args.curves:
        row["curves"] = curves(cfg, args, tmp, old_tree, old_known)
        print(f"{'':<32} loss over {args.curves} steps: |baseline - this tree| {row['curves']['code_gap']:.4f}, "
              f"|seed 0 - seed 1| {row['curves']['seed_gap']:.4f}")
    return row


def curves(cfg: Path, args, tmp: Path, old_tree: Path, old_known: set[str]) -> dict:
    runs, precision = {}, {"cpu_bf16": False} if args.baseline_precision == "float32" else {}
    for name, tree, known, seed in (("baseline", old_tree, old_known, 0), ("this tree", ROOT, None, 0),
                                    ("this tree seed 1", ROOT, None, 1)):
        c = bench_config(cfg, tmp / f"{cfg.stem}-curve-{seed}-{name[:4]}.json", known,
                         {"seed": seed, **precision})  # both codes in the same precision
        runs[name] = loss_curve(run_train(tree, c, args.data, tmp / f"{cfg.stem}-curve-{name}".replace(" ", "-"),
                                          args.curves))
    return {"losses": runs, "code_gap": mean_abs_gap(runs["baseline"], runs["this tree"]),
            "seed_gap": mean_abs_gap(runs["this tree"], runs["this tree seed 1"])}


if __name__ == "__main__":
    sys.exit(main())
