"""What skipping untouchable SC-experiment attempts would save, whether its check is sound, and why
generation does not do it: the rows it makes are not the release's.

Usage: python bench/attempt_skipping.py [--split test-id] [--first 0] [--rows 40] [--rows-changed]

An attempt whose target outcome needs a contact (``moved``: with a movable object; ``different``: with
anything) cannot reach it when a pan-only sequence keeps its arm clear of every such thing: both orders play
in free space and the verdict is ``identical``. ``untouchable`` decides that from the shapes PhysX holds once
the start has settled, with the pan range of both orders (the geometry below: each link turned by the pan
sweeps an arc of its start angles widened by the range, between its nearest and farthest radius; heights are
ignored, a conservative bound).

Default: make the rows with every attempt played (``generation.rows.generate_tuple``) and ask the check at
the point where generation could skip. A row's last attempt is the one it keeps; it must never be one the
check would skip (exit status 1 if any is). Prints, per target outcome, the experiments played and those the
check would skip: every one of them was rejected, the time a skip would save.

``--rows-changed``: make the same rows again with the skip in force (the attempt rejected before either order
plays) and count the rows that differ from the played-in-full ones. They do: PhysX keeps contact caches
across state restores, so an attempt left unplayed changes the history the next attempt of the same scene
starts from, and with it the last bits of a pushed object's pose (v1 ``val`` rows 8, 20, 26 and 47 of 60).
"""

from __future__ import annotations

import argparse
import collections
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SWEEP_MARGIN = 0.08
"""m between a link's swept region and anything's box: contact offset (0.02), held joints' sway, slack."""
FLOOR_CLEARANCE = 0.01
"""The gripper's lowest point must be this high (m) for a pan to be free of the floor."""
CONTACT_OUTCOMES = {"moved": "movable", "different": "anything"}


# --- the geometry -------------------------------------------------------------------------------------

PAN_JOINT = "shoulder_pan_joint"


INNER_RADIUS = 0.05
"""m: a link whose bounding box comes this close to the pan axis counts as a disc (every angle) of its reach."""
PAN_SLACK = 0.05
"""rad added on each side of the commanded pan range: tracking lag and overshoot (the lag is 0.014 rad at most)."""


@dataclass(frozen=True)
class PanClearance:
    """Whether a pan over an angle range can touch the movable objects, or anything, from the current state."""

    movable: bool
    """No movable object can be touched."""
    anything: bool
    """Nothing but the robot itself and the floor can be touched: no wall, furniture or object."""
    gripper_height: float
    """Lowest point of the wrist, gripper and fingers above the floor plane (z = 0), m."""


@dataclass(frozen=True)
class _Wedge:
    """A link away from the axis: the angles (rad, world) and radii (m) its hull spans at the start."""

    lo: float
    hi: float
    near: float
    far: float


_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


def shape_points(body) -> np.ndarray:
    """World points (n, 3) whose convex hull holds every collision shape of ``body`` (a PhysX rigid
    component): a convex mesh's scaled vertices, a primitive's bounding-box corners.

    Computed from the shapes, not with ``compute_global_aabb_tight()``: for a static body turned 90 degrees,
    SAPIEN 3.0.3 returns a box that is neither the turned nor the unturned one (a bed 1.96 x 1.22 m came out
    1.96 x 2.16 m, shifted by 0.4 m). Raises ValueError for a shape it cannot bound (a plane, a triangle mesh)."""
    pts = []
    for shape in body.collision_shapes:
        m = (body.entity_pose * shape.local_pose).to_transformation_matrix()
        kind = type(shape).__name__
        if kind == "PhysxCollisionShapeConvexMesh":
            local = np.asarray(shape.get_vertices(), float) * np.asarray(shape.scale, float)
        elif kind == "PhysxCollisionShapeSphere":
            local = _CORNERS * shape.radius
        elif kind in ("PhysxCollisionShapeCapsule", "PhysxCollisionShapeCylinder"):
            r = shape.radius
            local = _CORNERS * [shape.half_length + (r if kind.endswith("Capsule") else 0.0), r, r]
        elif kind == "PhysxCollisionShapeBox":
            local = _CORNERS * np.asarray(shape.half_size, float)
        else:
            raise ValueError(f"cannot bound a {kind}")
        pts.append(local @ m[:3, :3].T + m[:3, 3])
    return np.concatenate(pts) if pts else np.empty((0, 3))


def box_gap(axis: np.ndarray, points: np.ndarray) -> float:
    """Horizontal distance (m) from the point ``axis`` (x, y) to the bounding box of ``points`` (0 inside)."""
    lo, hi = points[:, :2].min(0), points[:, :2].max(0)
    dx = max(lo[0] - axis[0], 0.0, axis[0] - hi[0])
    dy = max(lo[1] - axis[1], 0.0, axis[1] - hi[1])
    return math.hypot(dx, dy)


def turned_links(articulation, joint_name: str = PAN_JOINT) -> list:
    """The links downstream of ``joint_name`` (its child and every descendant), PhysX link objects."""
    joints = articulation.get_joints()
    pan = next(j for j in joints if j.name.endswith(joint_name))
    children: dict[str, list] = {}
    for j in joints:
        if j.parent_link is not None:
            children.setdefault(j.parent_link.name, []).append(j.child_link)
    out, todo = [], [pan.child_link]
    while todo:
        link = todo.pop()
        out.append(link)
        todo += children.get(link.name, [])
    return out


def _angles(axis: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return np.arctan2(xy[:, 1] - axis[1], xy[:, 0] - axis[0])


def _span(axis: np.ndarray, xy: np.ndarray) -> tuple[float, float] | None:
    """[lo, hi] (rad, hi - lo < pi) of the angles of ``xy`` seen from ``axis``, or None if they span pi or more."""
    a = _angles(axis, xy)
    ref = a[0]
    rel = (a - ref + np.pi) % (2 * np.pi) - np.pi
    if rel.max() - rel.min() >= np.pi:
        return None
    return float(ref + rel.min()), float(ref + rel.max())


def _arcs_overlap(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Do the arcs [a0, a1] and [b0, b1] (each shorter than 2 pi) share an angle?"""
    return any(a[0] <= b[1] + k and b[0] + k <= a[1] for k in (-2 * np.pi, 0.0, 2 * np.pi))


def _grown_box(points: np.ndarray, margin: float) -> np.ndarray:
    """The 4 corners (4, 2) of the horizontal bounding box of ``points``, grown by ``margin`` on every side."""
    lo, hi = points[:, :2].min(0) - margin, points[:, :2].max(0) + margin
    return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])


def pan_clearance(articulation, static_bodies: list, movable_bodies: list, gripper_links: tuple[str, ...],
                  pan_range: tuple[float, float], margin: float) -> PanClearance:
    """What a pan of ``articulation`` by an angle in ``pan_range`` (rad, relative to now; ``PAN_SLACK`` is
    added) can touch among the PhysX rigid components given, keeping ``margin`` (m) from each one's box.

    Every turned link is bounded by the hull of its shape points: one that comes within ``INNER_RADIUS`` of
    the axis sweeps the whole disc of its reach; any other sweeps the arc of its start angles widened by the
    pan range, between its nearest and farthest radius. A box grown by ``margin`` that lies outside all of
    those cannot be touched. ``gripper_links``: name suffixes of the links whose lowest point counts."""
    pan = next(j for j in articulation.get_joints() if j.name.endswith(PAN_JOINT))
    axis = np.asarray(pan.get_global_pose().p, float)[:2]
    d0, d1 = pan_range[0] - PAN_SLACK, pan_range[1] + PAN_SLACK
    links = turned_links(articulation)
    points = [shape_points(link) for link in links]
    disc, wedges = 0.0, []
    for p in points:
        if not len(p):
            continue
        far = float(np.hypot(*(p[:, :2] - axis).T).max())
        near = box_gap(axis, p)
        span = _span(axis, p[:, :2]) if near >= INNER_RADIUS else None
        if span is None:
            disc = max(disc, far)
        else:
            wedges.append(_Wedge(span[0] + d0, span[1] + d1, near, far))
    low = min(float(p[:, 2].min()) for link, p in zip(links, points) if link.name.endswith(gripper_links) and len(p))

    def clear(body) -> bool:
        p = shape_points(body)
        if not len(p):
            return True
        box = _grown_box(p, margin)
        gap = box_gap(axis, box)
        if gap <= disc:
            return False
        span = _span(axis, box) if gap > 0 else None
        for w in wedges:
            if gap > w.far:
                continue
            if span is None or w.hi - w.lo >= 2 * np.pi or _arcs_overlap((w.lo, w.hi), span):
                return False
        return True

    movable = all(clear(b) for b in movable_bodies)
    return PanClearance(movable, movable and all(clear(b) for b in static_bodies), low)


# --- the check ----------------------------------------------------------------------------------------

def pan_range(actions: np.ndarray, perm: np.ndarray | None = None) -> tuple[float, float]:
    """[lo, hi] (rad) of the pan's commanded offset from its start over both orders (0 included); without
    ``perm``, the bound over every order: the sums of the negative and of the positive deltas."""
    if perm is None:
        d = actions[:, 0]
        return float(d[d < 0].sum()), float(d[d > 0].sum())
    sums = np.concatenate([[0.0], np.cumsum(actions[:, 0]), np.cumsum(actions[perm, 0])])
    return float(sums.min()), float(sums.max())


def untouchable(session, dofs, outcome: str, pan: tuple[float, float]) -> str | None:
    """Why a pan-only sequence over ``pan`` (rad from the settled start) cannot reach ``outcome``; None if it might."""
    from scod_bench.sim.session import GRIPPER_LINKS, SettleConfig

    need = CONTACT_OUTCOMES.get(outcome)
    if need is None or tuple(d.name for d in dofs) != ("shoulder_pan_joint",) or not session._at_rest(SettleConfig()):
        return None
    home = session.env.home
    statics = [a._bodies[0] for a in (*home["walls"], *home["furniture"])]
    movable = [a._bodies[0] for a in session.object_actors().values()]
    try:
        c = pan_clearance(session.robot._objs[0], statics, movable, GRIPPER_LINKS, pan, SWEEP_MARGIN)
    except ValueError:  # a collision shape it cannot bound
        return None
    if c.gripper_height < FLOOR_CLEARANCE or not (c.movable if need == "movable" else c.anything):
        return None
    return (f"'{outcome}' needs a contact, and a pan over [{pan[0]:.2f}, {pan[1]:.2f}] rad comes within "
            f"{SWEEP_MARGIN} m of {'no movable object' if need == 'movable' else 'nothing'}")


class _AtFirstPlay:
    """Wraps ``generation.experiment.play``: on each attempt's first order, asks ``untouchable`` (with the
    bound over every order) for the target; records the answer, and with ``skip`` rejects the attempt."""

    def __init__(self, play, session, target: str, skip: bool):
        self.play, self.session, self.target, self.skip = play, session, target, skip
        self.answers: list[str | None] = []
        self.first = True

    def __call__(self, session, dofs, sequence, settle, trace=None):
        from scod_bench.core.errors import OutcomeRejected

        if self.first:
            reason = untouchable(session, dofs, self.target, pan_range(np.asarray(sequence, float)))
            self.answers.append(reason)
            if self.skip and reason is not None:
                raise OutcomeRejected(reason)
        self.first = not self.first
        return self.play(session, dofs, sequence, settle, trace)


def make_rows(split: str, first: int, rows: int, skip: bool, version: str = "v1") -> tuple[dict, list[dict]]:
    """Rows ``first`` .. ``first + rows - 1`` of ``split`` with each attempt's check answered (and, with
    ``skip``, obeyed): ({"targets": {outcome: counts}, "kept_skipped_ids": [...], "seconds"}, rows)."""
    from scod_bench.generation import experiment
    from scod_bench.generation import rows as row_module
    from scod_bench.generation.dataset_writer import row_from_tuple
    from scod_bench.generation.splits import load_spec, plan_tuple

    spec = load_spec(split, version)
    if spec.kind != "sc-experiment":
        raise SystemExit(f"{split} is a {spec.kind} split: only SC-experiment splits draw attempts this way")
    session = row_module._session_for(spec)
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    kept_skipped, made = [], []
    play = experiment.play
    t0 = time.perf_counter()
    try:
        for i in range(first, first + rows):
            plan = plan_tuple(spec, i)
            experiment.play = wrapped = _AtFirstPlay(play, session, plan.target, skip)
            t = row_module.generate_tuple(session, spec, plan)
            made.append(row_from_tuple(t))
            c = counts[plan.target]
            c["experiments"] += len(wrapped.answers)
            c["would_skip"] += sum(r is not None for r in wrapped.answers)
            if wrapped.answers and wrapped.answers[-1] is not None:
                c["kept_skipped"] += 1
                kept_skipped.append(f"{t.meta['id']}: {wrapped.answers[-1]}")
    finally:
        experiment.play = play
    return ({"targets": {k: dict(v) for k, v in counts.items()}, "kept_skipped_ids": kept_skipped,
             "seconds": time.perf_counter() - t0}, made)


def audit(split: str, first: int, rows: int) -> dict:
    """Every attempt played; the check's answers counted (see ``make_rows``)."""
    return make_rows(split, first, rows, skip=False)[0]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="test-id")
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--rows", type=int, default=40)
    ap.add_argument("--rows-changed", action="store_true",
                    help="also make the rows with the skip in force and count those that differ")
    args = ap.parse_args()
    r, played = make_rows(args.split, args.first, args.rows, skip=False)
    total = collections.Counter()
    for target, c in sorted(r["targets"].items()):
        total.update(c)
        print(f"{args.split} target {target:<10} experiments {c.get('experiments', 0):5d}  "
              f"would skip {c.get('would_skip', 0):5d}  kept attempts it would skip {c.get('kept_skipped', 0)}")
    share = total["would_skip"] / max(1, total["experiments"])
    print(f"{args.split} rows {args.first}..{args.first + args.rows - 1}: {total['experiments']} experiments, "
          f"{total['would_skip']} would be skipped ({share:.1%}), kept attempts it would skip: "
          f"{total['kept_skipped']} ({r['seconds']:.0f} s)", flush=True)
    for line in r["kept_skipped_ids"]:
        print("  KEPT BUT SKIPPABLE:", line)
    if args.rows_changed:
        s, skipped = make_rows(args.split, args.first, args.rows, skip=True)
        changed = [a["id"] for a, b in zip(played, skipped) if a != b]
        print(f"{args.split} with the skip in force: {s['seconds']:.0f} s against {r['seconds']:.0f} s played in "
              f"full; rows that differ: {len(changed)} of {args.rows} {changed}")
    return 1 if r["kept_skipped_ids"] else 0


if __name__ == "__main__":
    sys.exit(main())
