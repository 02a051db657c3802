"""Baselines on the CPU: parameters, FLOPs, inference ms/pair and training samples/s at 128x128.

Usage: python bench/bench_models.py [--models ...] [--batch 8] [--repeats 3] [--threads N] [--bf16]

FLOPs are counted by ``torch.utils.flop_counter.FlopCounterMode`` for one
forward pass of one pair (multiply-add = 2 FLOPs). Inference: batch of 8 pairs,
no grad, best of ``repeats`` after a warm-up. Training: forward + the model's
loss + backward + Adam step on a batch, best of ``repeats``. Inputs are random
(the cost does not depend on the pixels). The reference printed first is a
plain 3x3 conv stack (6 -> 64 -> 64 -> 2 channels at full resolution) timed the
same way in the same run, to compare machines. ``--bf16`` adds a column: the same
training step under ``torch.autocast("cpu", torch.bfloat16)`` (oneDNN uses AMX or
AVX-512 BF16 where the CPU has them), timed in the same run as the float32 one.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scod_bench.models import build_model, list_models  # noqa: E402
from scod_bench.models.base import final_logits  # noqa: E402
from scod_bench.models.device import autocast_for  # noqa: E402


class Reference(nn.Module):
    def __init__(self):
        super().__init__()
        self.net = nn.Sequential(nn.Conv2d(6, 64, 3, padding=1), nn.ReLU(), nn.Conv2d(64, 64, 3, padding=1),
                                 nn.ReLU(), nn.Conv2d(64, 2, 3, padding=1))

    def forward(self, a, b):
        return self.net(torch.cat([a, b], 1))

    def loss(self, out, masks):
        return nn.functional.binary_cross_entropy_with_logits(out, masks)


def _best(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def _train_rate(model: nn.Module, a, b, masks, repeats: int, bf16: bool) -> float:
    """Training samples/s: forward + loss + backward + Adam step, best of ``repeats``."""
    model.train()
    opt = torch.optim.Adam(model.parameters(), 1e-4)

    def step():
        with autocast_for("cpu", cpu_bf16=bf16):  # the context training uses (TrainConfig.cpu_bf16)
            loss = model.loss(model(a, b), masks)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return len(a) / _best(step, repeats)


def measure(name: str, model: nn.Module, batch: int, repeats: int, bf16: bool = False) -> dict:
    from torch.utils.flop_counter import FlopCounterMode

    a, b = torch.rand(batch, 3, 128, 128), torch.rand(batch, 3, 128, 128)
    masks = (torch.rand(batch, 2, 128, 128) > 0.5).float()
    model.eval()
    with torch.no_grad(), FlopCounterMode(display=False) as fc:
        model(a[:1], b[:1])
    flops = fc.get_total_flops()
    with torch.no_grad():
        t_inf = _best(lambda: final_logits(model(a, b)), repeats)
    params = sum(p.numel() for p in model.parameters())
    rate = _train_rate(model, a, b, masks, repeats, False) if params else None
    rate16 = _train_rate(model, a, b, masks, repeats, True) if params and bf16 else None
    return {"name": name, "params": params, "gflops": flops / 1e9, "ms_per_pair": 1000 * t_inf / batch,
            "train_samples_per_s": rate, "train_samples_per_s_bf16": rate16}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", default=None)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--bf16", action="store_true", help="also time training under CPU bfloat16 autocast")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, batch {args.batch}, 128x128")
    rows = [measure("reference conv stack", Reference(), args.batch, args.repeats, args.bf16)]
    for name in args.models or list_models():
        torch.manual_seed(0)
        rows.append(measure(name, build_model(name), args.batch, args.repeats, args.bf16))
    extra = f"{'train bf16':>12}" if args.bf16 else ""
    print(f"{'model':<24}{'params':>12}{'GFLOPs/pair':>13}{'ms/pair':>10}{'train samples/s':>17}{extra}")
    for r in rows:
        tr = "-" if r["train_samples_per_s"] is None else f"{r['train_samples_per_s']:.1f}"
        t16 = "-" if r["train_samples_per_s_bf16"] is None else f"{r['train_samples_per_s_bf16']:.1f}"
        print(f"{r['name']:<24}{r['params']:>12,}{r['gflops']:>13.2f}{r['ms_per_pair']:>10.1f}{tr:>17}"
              + (f"{t16:>12}" if args.bf16 else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
