"""Immovable-object and free-space map (``scod-bench map``; the paper's fig:scp_map, made quantitative).

Fetch is placed at every free position of a grid over a home (``headings`` base
yaws each), plays ``experiments`` SC-experiments there, and a predictor (the
exact labeller with ``--oracle``, or a mask model through the evaluator's
outcome rule) classifies each; P(different) per pose is the fraction
classified *different*. Ground truth per pose comes from geometry alone: does
a wall or a furniture piece that reaches the floor lie within the region swept
by the arm during the pose's experiments (pan excursions of both orders, the
arm's centre line from 0.3 m to the farthest gripper point, within the
measured first-contact distance ``CONTACT_OFFSET`` of a face)? The map is scored with AUROC and accuracy
(P(different) > 0.5) against that truth.

Files written to the output directory: ``map.csv`` and ``map.json`` (one row per
pose: x, y (m), yaw (rad), n, counts per outcome, p_different, truth),
``map.png`` (top-down plan, one dot per position coloured by its mean
P(different) over headings).
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from scod_bench.core.atomic import write_atomic
from scod_bench.core.errors import SamplingError
from scod_bench.core.seeding import derive_seed
from scod_bench.core.tuples import OUTCOMES, SCTuple
from scod_bench.sim.layout import HomeLayout
from scod_bench.sim.start import (
    CONTACT_OFFSET,
    FINGERTIP_REACH,
    SHOULDER_OFFSET,
    StartConfig,
    _furniture_type,
    _sweep_clear,
    base_pose_free,
    sample_joints,
)
from scod_bench.sim.state import StartState

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class MapConfig:
    """Where and how often to play SC-experiments."""

    grid_step: float = 0.5
    """Grid spacing (m); positions are cell centres inside rooms."""
    headings: int = 8
    """Base yaws per position: k * 2 pi / headings. A pan sweep meets a wall only at an oblique angle
    (straight ahead it keeps its distance), so several headings per position are needed."""
    experiments: int = 3
    """SC-experiments per pose."""
    seed: int = 0
    base_margin: float = 0.02
    """Extra clearance (m) between the base footprint and walls/furniture."""


@dataclass
class MapPoint:
    x: float
    y: float
    yaw: float
    counts: dict[str, int] = field(default_factory=lambda: {o: 0 for o in OUTCOMES})
    truth: bool = False
    """An immovable object lies in the swept region."""
    failed: int = 0
    """Experiments that could not be played (no valid action sequence)."""

    @property
    def n(self) -> int:
        return sum(self.counts.values())

    @property
    def p_different(self) -> float | None:
        return self.counts["different"] / self.n if self.n else None


def _unit(a: float) -> np.ndarray:
    return np.array([math.cos(a), math.sin(a)])


def immovable_rects(layout: HomeLayout):
    """Walls and furniture that reach the floor (a table on legs does not block a low sweep)."""
    return [w.rect for w in layout.walls] + [f.rect for f in layout.furniture if _furniture_type(f.type_id).solid_base]


def candidate_poses(layout: HomeLayout, cfg: MapConfig) -> list[Pose]:
    """Grid poses whose base footprint is free and whose arm starts clear of everything."""
    poses = []
    obstacles = layout.obstacles()
    for (x0, y0, x1, y1) in layout.rooms:
        xs = np.arange(x0 + cfg.grid_step / 2, x1, cfg.grid_step)
        ys = np.arange(y0 + cfg.grid_step / 2, y1, cfg.grid_step)
        for x in xs:
            for y in ys:
                if not base_pose_free(layout, float(x), float(y), obstacles, layout.objects, cfg.base_margin):
                    continue
                for k in range(cfg.headings):
                    yaw = 2 * math.pi * k / cfg.headings
                    shoulder = np.array([x, y]) + SHOULDER_OFFSET * _unit(yaw)
                    if _sweep_clear(shoulder, yaw, obstacles, layout.objects, reach=FINGERTIP_REACH[2] + 0.03):
                        poses.append((round(float(x), 4), round(float(y), 4), round(yaw, 6)))
    return poses


def pan_excursion(actions: Sequence[Sequence[float]], permutation: Sequence[int], dof: int = 0) -> tuple[float, float]:
    """(min, max) of the pan offset from the start over both orders' partial sums (rad), 0 included."""
    a = np.asarray(actions, float)[:, dof]
    sums = np.concatenate([[0.0], np.cumsum(a), np.cumsum(a[list(permutation)])])
    return float(sums.min()), float(sums.max())


def swept_hits_immovable(layout: HomeLayout, pose: Pose, pan_ranges: Sequence[tuple[float, float]],
                         start_pan: float = 0.0, step: float = 0.01) -> bool:
    """Does the arm's swept region over ``pan_ranges`` (offsets from ``start_pan``) meet an immovable object?"""
    rects = immovable_rects(layout)
    x, y, yaw = pose
    shoulder = np.array([x, y]) + SHOULDER_OFFSET * _unit(yaw)
    radii = np.linspace(0.3, FINGERTIP_REACH[2], 10)
    for lo, hi in pan_ranges:
        for pan in np.arange(lo, hi + step / 2, step):
            for r in radii:
                p = shoulder + r * _unit(yaw + start_pan + pan)
                if any(rect.distance_to(*p) < CONTACT_OFFSET for rect in rects):
                    return True
    return False


def map_start(layout: HomeLayout, pose: Pose, seed: int) -> StartState:
    """The lowered-arm start of the SC-experiments at ``pose`` (pan 0: the arm points along the heading)."""
    joints = sample_joints(np.random.default_rng(seed), StartConfig())
    joints["shoulder_pan_joint"] = 0.0
    return StartState(pose, joints, layout.objects, "map", {})


Classifier = Callable[[SCTuple], str]


def oracle(t: SCTuple) -> str:
    """The exact labeller's outcome."""
    return t.outcome


class ModelClassifier:
    """Outcome of a mask model on (obs1, obs2) through the evaluator's mask rule."""

    def __init__(self, model):
        from scod_bench.evaluation.metrics import OutcomeRule

        self.model = model.eval()
        self.rule = OutcomeRule()

    def __call__(self, t: SCTuple) -> str:
        import torch

        from scod_bench.evaluation.metrics import coverage
        from scod_bench.models.predict import predict_masks

        a = torch.from_numpy(t.obs1).permute(2, 0, 1).float().div(255).unsqueeze(0)
        b = torch.from_numpy(t.obs2).permute(2, 0, 1).float().div(255).unsqueeze(0)
        with torch.no_grad():
            m = predict_masks(self.model, a, b)[0]
        return OUTCOMES[self.rule.classify(coverage(m[0]), coverage(m[1]))]


def run_map(session, layout: HomeLayout, cfg: MapConfig, classify: Classifier, exp_cfg=None,
            poses: Sequence[Pose] | None = None, progress: bool = True) -> list[MapPoint]:
    """Play ``cfg.experiments`` SC-experiments at each pose (the grid's, or ``poses``) and classify them."""
    return run_maps(session, layout, cfg, {"map": classify}, exp_cfg, poses, progress)["map"]


def run_maps(session, layout: HomeLayout, cfg: MapConfig, classifiers: Mapping[str, Classifier], exp_cfg=None,
             poses: Sequence[Pose] | None = None, progress: bool = True) -> dict[str, list[MapPoint]]:
    """One map per classifier from the same experiments: {name: points}.

    The scene is rebuilt before each pose, so a pose's results do not depend on the poses before it.
    """
    import sys

    from tqdm import tqdm

    from scod_bench.generation.experiment import ExperimentConfig, run_sc_experiment

    exp_cfg = exp_cfg or ExperimentConfig()
    poses = list(poses) if poses is not None else candidate_poses(layout, cfg)
    name = f"{layout.config.family}/{layout.config.scene_seed}"
    maps: dict[str, list[MapPoint]] = {c: [] for c in classifiers}
    bar = tqdm(total=len(poses) * cfg.experiments, unit="exp", desc=f"map {name}", disable=not progress,
               file=sys.stderr)
    for i, pose in enumerate(poses):
        session.load(layout, fresh=True)
        points = {c: MapPoint(*pose) for c in classifiers}
        ranges = []
        start = map_start(layout, pose, derive_seed("map", name, cfg.seed, i))
        for k in range(cfg.experiments):
            bar.update(1)
            try:
                t = run_sc_experiment(session, layout, derive_seed("map", name, cfg.seed, i, k), exp_cfg, start=start)
            except SamplingError:
                for p in points.values():
                    p.failed += 1
                continue
            for c, classify in classifiers.items():
                points[c].counts[classify(t)] += 1
            ranges.append(pan_excursion(t.meta["actions"], t.meta["permutation"]))
        truth = swept_hits_immovable(layout, pose, ranges)
        for c, p in points.items():
            p.truth = truth
            maps[c].append(p)
    bar.close()
    return maps


def auroc(scores: Sequence[float], labels: Sequence[bool]) -> float | None:
    """Area under the ROC curve (Mann-Whitney, ties count half); None when one class is absent."""
    s, y = np.asarray(scores, float), np.asarray(labels, bool)
    pos, neg = s[y], s[~y]
    if len(pos) == 0 or len(neg) == 0:
        return None
    greater = (pos[:, None] > neg[None, :]).sum()
    ties = (pos[:, None] == neg[None, :]).sum()
    return float((greater + 0.5 * ties) / (len(pos) * len(neg)))


def score_map(points: Sequence[MapPoint]) -> dict:
    """AUROC and accuracy (P(different) > 0.5) of P(different) against the geometric truth."""
    pts = [p for p in points if p.n]
    scores = [p.p_different for p in pts]
    truth = [p.truth for p in pts]
    acc = float(np.mean([(s > 0.5) == t for s, t in zip(scores, truth)])) if pts else None
    return {"poses": len(pts), "immovable_in_reach": int(sum(truth)), "auroc": auroc(scores, truth), "accuracy": acc}


def rows(points: Sequence[MapPoint]) -> list[dict]:
    return [{"x": p.x, "y": p.y, "yaw": p.yaw, "n": p.n, **p.counts, "failed": p.failed,
             "p_different": p.p_different, "truth_immovable_in_reach": p.truth} for p in points]


def position_means(points: Sequence[MapPoint]) -> list[tuple[float, float, float]]:
    """(x, y, mean P(different) over the headings played there): the values the plan plots."""
    by_xy: dict[tuple[float, float], list[float]] = {}
    for p in points:
        if p.n:
            by_xy.setdefault((p.x, p.y), []).append(p.p_different)
    return [(x, y, float(np.mean(v))) for (x, y), v in sorted(by_xy.items())]


def plot_map(layout: HomeLayout, points: Sequence[MapPoint], title: str) -> bytes:
    """Top-down PNG: rooms, walls, furniture (solid / on legs), movable objects, one dot per position."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    fig, ax = plt.subplots(figsize=(7, 6), dpi=110)
    for (x0, y0, x1, y1) in layout.rooms:
        ax.add_patch(Polygon([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], closed=True, fc="#f4f1ea", ec="none"))
    for w in layout.walls:
        ax.add_patch(Polygon(w.rect.corners(), closed=True, fc="#444444", ec="none"))
    for f in layout.furniture:
        solid = _furniture_type(f.type_id).solid_base
        ax.add_patch(Polygon(f.rect.corners(), closed=True, fc="#8d6e63" if solid else "#d7ccc8", ec="#5d4037"))
    for o in layout.objects:
        ax.add_patch(Circle((o.x, o.y), max(o.radius, 0.03), fc="#42a5f5", ec="#0d47a1", lw=0.5))
    means = position_means(points)
    if means:
        xs, ys, vs = zip(*means)
        sc = ax.scatter(xs, ys, c=vs, cmap="Greys", vmin=0.0, vmax=1.0, s=60, edgecolors="#c62828", linewidths=0.6,
                        zorder=3)
        fig.colorbar(sc, ax=ax, label="P(different), mean over headings", fraction=0.046, pad=0.04)
    from matplotlib.lines import Line2D

    ax.legend(handles=[Line2D([], [], color="#444444", lw=6, label="wall"),
                       Line2D([], [], color="#8d6e63", lw=6, label="furniture (solid base)"),
                       Line2D([], [], color="#d7ccc8", lw=6, label="furniture (on legs)"),
                       Line2D([], [], marker="o", color="w", markerfacecolor="#42a5f5", ms=8, label="movable object"),
                       Line2D([], [], marker="o", color="w", markerfacecolor="#888888", markeredgecolor="#c62828",
                              ms=8, label="robot position")], loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3,
              fontsize=7, frameon=False)
    x0, y0, x1, y1 = layout.extent
    ax.set_xlim(x0 - 0.2, x1 + 0.2)
    ax.set_ylim(y0 - 0.2, y1 + 0.2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def write_map(out: Path, layout: HomeLayout, points: Sequence[MapPoint], meta: dict) -> dict:
    """map.csv, map.json and map.png in ``out`` (each written atomically); returns the score."""
    out.mkdir(parents=True, exist_ok=True)
    score = score_map(points)
    table = rows(points)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(table[0]) if table else ["x", "y", "yaw"])
    writer.writeheader()
    writer.writerows(table)
    write_atomic(out / "map.csv", buf.getvalue())
    doc = {**meta, "score": score, "poses": table}
    write_atomic(out / "map.json", json.dumps(doc, indent=1) + "\n")
    auc = "n/a" if score["auroc"] is None else f"{score['auroc']:.2f}"
    title = (f"{meta.get('scene', '')}: P(different) by position ({meta.get('predictor', '')})"
             f"\nAUROC {auc} vs swept-reach truth")
    write_atomic(out / "map.png", plot_map(layout, points, title))
    return score


def config_meta(cfg: MapConfig) -> dict:
    return asdict(cfg)
