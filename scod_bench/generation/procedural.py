"""Procedural training tuples (paper Sec. 2.3), labelled exactly.

From a start with a few objects in view (obs1):

* ``identical`` - the same observation twice, masks all zeros (with a ``BaseDrift``: the second
  view rendered from the base pose drifted as an SC-experiment's two orders leave it);
* ``different`` - the robot is moved or turned (base or arm), masks all ones (with a
  ``BlockedChange``: a share of them changed only as much as a blocked SC-experiment leaves it);
* ``moved`` - 1-3 visible movable objects are displaced and rotated, then the
  scene settles; masks are the segmentation of every object that really moved
  (decided by the same labeller as SC-experiments); with a ``BaseDrift`` the base drifts too,
  with an ``ObjectNudge`` a share of them only nudge their objects as an SC-experiment's arm does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from scod_bench.core.errors import SamplingError
from scod_bench.core.seeding import log_uniform, rng_for
from scod_bench.core.tuples import OUTCOMES, SCTuple
from scod_bench.core.versions import software_versions
from scod_bench.sim.layout import HomeLayout, ObjectSpec
from scod_bench.sim.session import SimSession
from scod_bench.sim.start import REACH, base_pose_free, sample_start
from scod_bench.sim.state import StartState

from .base_drift import BaseDrift
from .blocked_change import BlockedChange
from .object_nudge import ObjectNudge
from .experiment import GENERATOR_VERSION, ExperimentConfig, scene_meta
from .label import changed_fraction, label_outcome


@dataclass(frozen=True)
class ProceduralConfig:
    """Ranges are [min, max]; distances m, angles rad."""

    objects_in_view: tuple[int, int] = (1, 4)
    view_distance: tuple[float, float] = (0.55, 1.3)
    """Distance from the shoulder at which objects are scattered in front of the robot."""
    view_angle: float = 0.35
    """|bearing| of scattered objects relative to the arm direction."""
    move_distance: tuple[float, float] = (0.06, 0.30)
    move_rotation: tuple[float, float] = (0.3, math.pi)
    move_scale: str = "uniform"
    """How move distance and rotation are drawn: "uniform", or "log" (uniform in log scale)."""
    move_objects: tuple[int, int] = (1, 3)
    """How many visible objects a moved tuple moves, [min, max]."""
    base_shift: tuple[float, float] = (0.15, 0.8)
    base_turn: tuple[float, float] = (0.15, 1.2)
    arm_pan: tuple[float, float] = (0.3, 0.9)
    max_attempts: int = 20
    start_clearance: float = 0.5
    """Free radius (m) around the shoulder at the start; smaller than SC ``open`` starts
    (0.95 m) because nothing is swept here, so small cluttered rooms still qualify."""


def _scatter(rng, layout: HomeLayout, start: StartState, pcfg: ProceduralConfig) -> tuple[ObjectSpec, ...]:
    """Move 1-4 floor objects into the camera's view in front of the arm."""
    floor = [o for o in layout.objects if o.support == "floor"]
    k = min(len(floor), int(rng.integers(pcfg.objects_in_view[0], pcfg.objects_in_view[1] + 1)))
    chosen = [floor[i] for i in rng.choice(len(floor), size=k, replace=False)] if k else []
    x, y, yaw = start.base
    arm = yaw + start.joints["shoulder_pan_joint"]
    placed: dict[str, ObjectSpec] = {}
    obstacles = layout.obstacles()
    for obj in chosen:
        for _ in range(15):
            d = rng.uniform(*pcfg.view_distance)
            b = arm + rng.uniform(-pcfg.view_angle, pcfg.view_angle)
            px, py = x + d * math.cos(b), y + d * math.sin(b)
            if d < REACH[1] + obj.radius and abs(b - arm) < 0.25:
                continue  # keep the arm's own footprint free
            if any(o.distance_to(px, py) < obj.radius + 0.03 for o in obstacles):
                continue
            if any(math.hypot(px - p.x, py - p.y) < obj.radius + p.radius + 0.03 for p in placed.values()):
                continue
            placed[obj.name] = obj.moved_to(px, py, 0.0, float(rng.uniform(-math.pi, math.pi)), "floor")
            break
    return tuple(placed.get(o.name, o) for o in layout.objects)


def _moved_robot(rng, layout: HomeLayout, start: StartState, pcfg: ProceduralConfig) -> StartState:
    obstacles = layout.obstacles()
    for _ in range(pcfg.max_attempts):
        x, y, yaw = start.base
        joints = dict(start.joints)
        mode = int(rng.integers(3))
        if mode == 0:  # drive
            d, a = rng.uniform(*pcfg.base_shift), rng.uniform(-math.pi, math.pi)
            x, y = x + d * math.cos(a), y + d * math.sin(a)
        elif mode == 1:  # turn
            yaw += rng.choice([-1, 1]) * rng.uniform(*pcfg.base_turn)
        else:  # swing the arm
            pan = joints["shoulder_pan_joint"] + rng.choice([-1, 1]) * rng.uniform(*pcfg.arm_pan)
            joints["shoulder_pan_joint"] = float(np.clip(pan, -1.5, 1.5))
        if base_pose_free(layout, x, y, obstacles, start.objects, 0.02):
            return replace(start, base=(x, y, yaw), joints=joints, info={"robot_change": ["drive", "turn", "arm"][mode]})
    raise SamplingError("could not move the robot to a free pose; try another seed")


def _blocked_robot(rng, layout: HomeLayout, start: StartState, change: BlockedChange, pcfg: ProceduralConfig) -> StartState:
    """``start`` with the arm panned and the base shifted and turned by one draw of ``change``."""
    obstacles = layout.obstacles()
    for _ in range(pcfg.max_attempts):
        dpan, dx, dy, dyaw = change.draw(rng)
        x, y, yaw = start.base
        joints = dict(start.joints)
        joints["shoulder_pan_joint"] = float(np.clip(joints["shoulder_pan_joint"] + dpan, -1.5, 1.5))
        if base_pose_free(layout, x + dx, y + dy, obstacles, start.objects, 0.02):
            info = {"robot_change": "blocked", "blocked_change": [round(v, 7) for v in (dpan, dx, dy, dyaw)]}
            return replace(start, base=(x + dx, y + dy, yaw + dyaw), joints=joints, info=info)
    raise SamplingError("could not apply a blocked-scale change at a free pose; try another seed")


def _draw(rng, bounds: tuple[float, float], scale: str) -> float:
    """One draw from [low, high]: uniform, or uniform in log scale (``scale == "log"``); one ``rng`` call."""
    return log_uniform(rng, *bounds) if scale == "log" else rng.uniform(*bounds)


def _moved_objects(rng, start: StartState, visible: list[str], pcfg: ProceduralConfig, layout: HomeLayout):
    k = min(len(visible), int(rng.integers(pcfg.move_objects[0], pcfg.move_objects[1] + 1)))
    names = [visible[i] for i in rng.choice(len(visible), size=k, replace=False)]
    obstacles = layout.obstacles()
    out = []
    for o in start.objects:
        if o.name not in names:
            out.append(o)
            continue
        for _ in range(10):
            d, a = _draw(rng, pcfg.move_distance, pcfg.move_scale), rng.uniform(-math.pi, math.pi)
            px, py = o.x + d * math.cos(a), o.y + d * math.sin(a)
            if all(ob.distance_to(px, py) > o.radius + 0.02 for ob in obstacles):
                break
        rot = rng.choice([-1, 1]) * _draw(rng, pcfg.move_rotation, pcfg.move_scale)
        out.append(o.moved_to(px, py, o.z, o.yaw + rot, o.support))
    return replace(start, objects=tuple(out), info={"displaced": sorted(names)})


def _drifted(start: StartState, drift: BaseDrift, rng) -> StartState:
    """``start`` with its base pose shifted by one draw of ``drift``; the draw is kept in ``info``."""
    dx, dy, dyaw = drift.draw(rng)
    x, y, yaw = start.base
    info = {**start.info, "base_drift": [round(dx, 7), round(dy, 7), round(dyaw, 7)]}
    return replace(start, base=(x + dx, y + dy, yaw + dyaw), info=info)


def run_procedural_tuple(session: SimSession, layout: HomeLayout, seed: int, cfg: ExperimentConfig = ExperimentConfig(),
                         pcfg: ProceduralConfig = ProceduralConfig(), outcome: str | None = None,
                         drift: BaseDrift | None = None, blocked: BlockedChange | None = None,
                         nudge: ObjectNudge | None = None) -> SCTuple:
    """One procedural training tuple; ``outcome`` forces the kind, else it is drawn uniformly.

    ``drift``: render the second view of identical and moved tuples from a drifted base pose
    (drawn from its own stream, so every other choice is the one made without it). ``blocked``: make
    that share of different tuples blocked-scale; ``nudge``: that share of moved tuples SC-scale (each
    decision from its own stream too)."""
    session.load(layout)
    rng = rng_for("procedural", seed)
    drift_rng = rng_for("base-drift", seed) if drift is not None else None  # each change its own stream
    blocked_rng = rng_for("blocked-change", seed) if blocked is not None else None
    nudge_rng = rng_for("object-nudge", seed) if nudge is not None else None
    if outcome is None:
        outcome = OUTCOMES[int(rng.integers(3))]
    if outcome not in OUTCOMES:
        raise SamplingError(f"unknown outcome '{outcome}'; choose from {OUTCOMES}")
    for attempt in range(pcfg.max_attempts):
        start = sample_start(rng, layout, replace(cfg.start, open_clearance=pcfg.start_clearance), "open")
        start = replace(start, objects=_scatter(rng, layout, start, pcfg), situation="procedural")
        session.set_start(start, cfg.settle)
        s1, f1 = session.world_state(), session.capture()
        seg_ids = session.segmentation_ids()
        visible = [n for n, sid in seg_ids.items() if int((f1.seg == sid).sum()) >= 30]
        if outcome == "identical" and drift is None:
            s2, f2, second = s1, f1, start
        elif outcome == "identical":
            second = _drifted(start, drift, drift_rng)
            session.set_start(second, cfg.settle)
            s2, f2 = session.world_state(), session.capture()
        elif outcome == "different":
            if blocked is not None and blocked_rng.uniform() < blocked.share:
                second = _blocked_robot(blocked_rng, layout, start, blocked, pcfg)
            else:
                second = _moved_robot(rng, layout, start, pcfg)
            session.set_start(second, cfg.settle)
            s2, f2 = session.world_state(), session.capture()
        else:
            if not visible:
                continue
            nudged = nudge is not None and nudge_rng.uniform() < nudge.share
            moves = replace(pcfg, move_distance=nudge.distance_m, move_rotation=nudge.rotation_rad,
                            move_scale=nudge.scale, move_objects=nudge.objects) if nudged else pcfg
            second = _moved_objects(rng, start, visible, moves, layout)
            if drift is not None:
                second = _drifted(second, drift, drift_rng)
            session.set_start(second, cfg.settle)
            s2, f2 = session.world_state(), session.capture()
        frac = changed_fraction(f1.rgb, f2.rgb, cfg.label.pixel_delta)
        if outcome == "different":
            if frac < cfg.label.different_min_changed_frac:
                continue
            m1 = m2 = np.ones(f1.rgb.shape[:2], bool)
            lab_diag, reasons = {"changed_pixel_fraction": round(frac, 6)}, []
            if blocked is not None:  # which change made it (kept out of older splits' bytes)
                lab_diag.update({k: second.info[k] for k in ("robot_change", "blocked_change") if k in second.info})
        else:
            lab = label_outcome(s1, s2, f1, f2, seg_ids, cfg.label)
            if lab.outcome != outcome:
                continue
            m1, m2, lab_diag, reasons = lab.mask1, lab.mask2, lab.diagnostics, lab.reasons
            if nudge is not None and outcome == "moved":  # which move made it (kept out of older splits' bytes)
                lab_diag = {**lab_diag, "object_move": "nudge" if nudged else "large"}
        meta = {
            "kind": "procedural", "seed": int(seed), "outcome": outcome, "attempts": attempt + 1,
            "ambiguous": bool(reasons), "ambiguous_reasons": reasons, **scene_meta(layout),
            "fov_deg": cfg.camera.fov_deg, "resolution": cfg.camera.resolution,
            "start_pose": {"base": [round(v, 6) for v in start.base],
                           "joints": {k: round(v, 6) for k, v in start.joints.items()}},
            "second_pose": {"base": [round(v, 6) for v in second.base], **second.info},
            "diagnostics": lab_diag, "generator_version": GENERATOR_VERSION, "software": software_versions(), "renderer": session.renderer,
        }
        return SCTuple(f1.rgb, f2.rgb.copy(), m1, m2, outcome, meta)
    raise SamplingError(f"no '{outcome}' procedural tuple after {pcfg.max_attempts} attempts (seed {seed})")
