"""Throughput of SC-experiments and procedural tuples next to the raw SAPIEN floor.

The floor is the same number of physics control steps (10 substeps each) and
camera renders in the same scene with no scod-bench logic: an SC-experiment
needs 2 x (20 commands + settle steps) control steps and 2 renders. All numbers
are measured in this run on this machine.

Usage: python bench/bench_experiment.py [N] [--resolution 128|256]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from scod_bench.generation.experiment import ExperimentConfig, run_sc_experiment
from scod_bench.generation.procedural import run_procedural_tuple
from scod_bench.sim.layout import SceneConfig, build_layout
from scod_bench.sim.session import CameraConfig, SimSession, check_renderer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("n", nargs="?", type=int, default=40, help="tuples per measurement (default 40)")
    ap.add_argument("--resolution", type=int, default=128)
    args = ap.parse_args()
    cfg = ExperimentConfig(camera=CameraConfig(45.0, args.resolution))
    layout = build_layout(SceneConfig("apartment", 0))
    device = check_renderer()
    t0 = time.perf_counter()
    session = SimSession(layout, cfg.camera)
    startup = time.perf_counter() - t0
    run_sc_experiment(session, layout, 10_000, cfg)  # warm-up

    t0 = time.perf_counter()
    steps = 0
    for i in range(args.n):
        t = run_sc_experiment(session, layout, i, cfg)
        steps += 2 * cfg.actions.length + sum(t.meta["diagnostics"]["settle_steps"])
    sc_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in range(args.n):
        run_procedural_tuple(session, layout, i, cfg)
    proc_s = time.perf_counter() - t0

    hold = session.action()
    t0 = time.perf_counter()
    for _ in range(steps):
        session.env.apply_action(hold)
    phys_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(2 * args.n):
        session.capture()
    render_s = time.perf_counter() - t0
    floor = phys_s + render_s

    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"Vulkan device: {device}, {args.resolution}x{args.resolution} px")
    print(f"session start-up (scene build + shader compile): {startup:.1f} s")
    print(f"SC-experiments:      {args.n / sc_s:7.2f} /s  ({sc_s / args.n * 1000:.0f} ms each, {steps / args.n:.1f} control steps each)")
    print(f"procedural tuples:   {args.n / proc_s:7.2f} /s  ({proc_s / args.n * 1000:.0f} ms each)")
    print(f"raw SAPIEN floor:    {args.n / floor:7.2f} SC-experiments/s  "
          f"({steps} control steps {phys_s:.2f} s + {2 * args.n} renders {render_s:.2f} s)")
    print(f"pipeline overhead over the floor: {sc_s / floor:.2f}x")
    session.close()


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
