"""CPU and GPU numerics of a training or inference step: bfloat16 autocast and subnormal flushing (torch)."""

from __future__ import annotations

import contextlib
from contextlib import contextmanager

import numpy as np


@contextmanager
def flush_denormals(enabled: bool):
    """Flush subnormal floats to zero inside the block (CPU), restoring IEEE behaviour after it.

    Trained RAFT weights drive activations into subnormal floats, which made CPU steps 1.6-1.8x
    slower (measured on raft-small at step 200). The processor flag is global: it must not leak
    into the caller (libraries such as hypothesis refuse to run with it set).
    """
    import torch

    if not enabled:
        yield
        return
    for t in (np.float32, np.float64):  # numpy caches these; computed under the flag they warn
        np.finfo(t).smallest_subnormal
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


def cpu_has_native_bf16() -> bool:
    """Whether oneDNN runs bfloat16 convolutions natively on this CPU (AVX-512 BF16 or AMX).

    Without it, bfloat16 autocast falls back to reference kernels: a raft-small-diff training step ran
    at 0.7 samples/s under it against 8.5 in float32 on an AVX2-only AMD EPYC (2 threads, batch 8,
    ``bench/bench_models.py --bf16``).
    """
    import torch

    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def autocast_for(device, bf16: bool = True, cpu_bf16: bool = False):
    """bfloat16 autocast on a CUDA device when ``bf16``, on the CPU when ``cpu_bf16``; else a no-op context
    (float32)."""
    import torch

    if bf16 and str(device).startswith("cuda"):
        return torch.autocast("cuda", dtype=torch.bfloat16)
    if cpu_bf16 and str(device) == "cpu":
        return torch.autocast("cpu", dtype=torch.bfloat16)
    return contextlib.nullcontext()
