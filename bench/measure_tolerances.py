"""Measure the quantities the labeller's tolerances are set from (not a test).

For N SC-experiments per start situation it prints, per situation, quantiles of
the max joint difference between the two rollouts, the changed-pixel fraction,
and the ambiguity reasons.

Usage: python bench/measure_tolerances.py [N] [FAMILY] [--dofs DOF ...]
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from scod_bench.generation.experiment import ActionConfig, ExperimentConfig, run_sc_experiment
from scod_bench.sim.layout import SceneConfig, build_layout
from scod_bench.sim.session import SimSession


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("n", nargs="?", type=int, default=30, help="experiments (default 30)")
    ap.add_argument("family", nargs="?", default="apartment", help="scene family (default apartment)")
    ap.add_argument("--dofs", nargs="+", default=list(ActionConfig().dofs), help="commanded DOFs")
    args = ap.parse_args()
    n, family = args.n, args.family
    cfg = ExperimentConfig(actions=ActionConfig(dofs=tuple(args.dofs)))
    session = SimSession(build_layout(SceneConfig(family, 0)), cfg.camera)
    rows = collections.defaultdict(list)
    reasons = collections.Counter()
    outcomes = collections.Counter()
    for seed in range(n):
        layout = build_layout(SceneConfig(family, seed % 5))
        t = run_sc_experiment(session, layout, seed, cfg)
        d = t.meta["diagnostics"]
        sit = t.meta["start_pose"]["situation"]
        rows[(sit, t.outcome)].append((d["max_joint_diff"], d["changed_pixel_fraction"], min(d["mask_pixels"]),
                                       d["base_yaw_diff"]))
        outcomes[(sit, t.outcome, t.ambiguous)] += 1
        for r in t.meta["ambiguous_reasons"]:
            reasons[r.split("(")[0].split(" 0.")[0].strip()] += 1
    for key, vals in sorted(rows.items()):
        a = np.array(vals)
        q = [np.round(np.quantile(a[:, c], [0, 0.5, 0.9, 1.0]), 5).tolist() for c in range(4)]
        print(f"{key}: n={len(a)} joint_diff q0/50/90/100={q[0]} base_yaw_diff={q[3]} "
              f"changed_frac={q[1]} min_mask_px={q[2]}")
    print("outcomes (situation, outcome, ambiguous):", dict(outcomes))
    print("ambiguity reasons:", dict(reasons))


if __name__ == "__main__":
    main()
