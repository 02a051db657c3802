"""Sampling Fetch start states in a home so that all three SC outcomes occur.

Pure 2-D geometry on the layout (no simulator import). Four situations:

* ``immovable`` - a wall or furniture face crosses the arm's sweep a small pan
  angle away from the start, so sweeping that way presses the arm against it;
* ``object`` - open floor, with one or two movable objects (at least
  ``SWEEP_MIN_HEIGHT`` tall) moved into the sweep;
* ``furniture-object`` - the arm raised over a table, counter or cabinet top,
  with one or two objects on the top moved into its sweep;
* ``open`` - no wall, furniture or object within the arm's reach.

The outcome is *not* decided here: the simulator and the labeller decide it.
Angles in radians, distances in metres, world frame z up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scod_bench.catalogue import load_catalogue
from scod_bench.core.errors import SamplingError

from .layout import HomeLayout, Rect
from .state import StartState

SHOULDER_OFFSET = 0.03  # m, shoulder pan axis ahead of the base centre
BASE_RADIUS = 0.36  # m, footprint radius incl. margin
REACH = (0.45, 0.66)  # m from the shoulder axis: the part of the arm that sweeps at object height
SWEEP_MIN_HEIGHT = 0.10  # m, objects moved into the sweep must stand taller than the fingertips
ARM_HALF_WIDTH = 0.07  # m, half width of the wrist and gripper seen from above (measured)
CONTACT_OFFSET = 0.025  # m, centre-line distance to a face at first contact, oblique approach (fitted)
FINGERTIP_REACH = (0.629, 0.647, 0.667)  # m, shoulder axis to the farthest gripper point, lowered pose: min, median, max (measured)
SITUATIONS = ("immovable", "object", "furniture-object", "open")
TOP_REACH = (0.74, 0.90)  # m from the shoulder axis: the gripper's sweep in the raised pose
TOP_TIP_Z0 = 0.604  # m, fingertip height of the raised pose at zero torso lift (measured)
TORSO_RANGE = (0.02, 0.38)  # m, usable torso lift


@dataclass(frozen=True)
class StartConfig:
    """Distribution of start states. Joint ranges are [min, max] (rad or m)."""

    situation_weights: tuple[float, float, float, float] = (0.32, 0.28, 0.14, 0.26)
    """Probabilities of immovable / object / furniture-object / open starts."""
    torso_lift: tuple[float, float] = (0.10, 0.16)
    head_tilt: tuple[float, float] = (0.9, 1.0)
    head_pan: tuple[float, float] = (0.0, 0.0)
    """Head pan range of lowered-arm starts (0: looking straight ahead; randomized splits jitter it)."""
    shoulder_lift: tuple[float, float] = (0.64, 0.68)
    elbow_flex: tuple[float, float] = (0.28, 0.32)
    wrist_flex: tuple[float, float] = (0.48, 0.52)
    shoulder_pan: tuple[float, float] = (-0.15, 0.15)
    top_shoulder_lift: tuple[float, float] = (-0.63, -0.57)
    """Raised pose (furniture tops): shoulder lift, elbow, wrist, head tilt ranges."""
    top_elbow_flex: tuple[float, float] = (0.77, 0.83)
    top_wrist_flex: tuple[float, float] = (0.97, 1.03)
    top_head_tilt: tuple[float, float] = (0.62, 0.72)
    top_clearance: tuple[float, float] = (0.04, 0.07)
    """Fingertip height above the furniture top (m); the torso lift is set to reach it."""
    hit_angle: tuple[float, float] = (0.0, 0.10)
    """|pan angle| from the start at which the arm meets the obstacle or object."""
    open_clearance: float = 0.95
    """Radius around the shoulder kept free of everything in ``open`` starts."""
    max_attempts: int = 400


def _u(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(rng.uniform(r[0], r[1]))


def _unit(a: float) -> np.ndarray:
    return np.array([math.cos(a), math.sin(a)])


def sample_joints(rng: np.random.Generator, cfg: StartConfig) -> dict[str, float]:
    """Arm lowered and extended, head tilted down so the sweep is in view."""
    return {
        "torso_lift_joint": _u(rng, cfg.torso_lift),
        # drawn only when asked for (randomized splits), so the other splits' draws are unchanged
        "head_pan_joint": 0.0 if cfg.head_pan == (0.0, 0.0) else _u(rng, cfg.head_pan),
        "head_tilt_joint": _u(rng, cfg.head_tilt),
        "shoulder_pan_joint": _u(rng, cfg.shoulder_pan),
        "shoulder_lift_joint": _u(rng, cfg.shoulder_lift),
        "upperarm_roll_joint": 0.0,
        "elbow_flex_joint": _u(rng, cfg.elbow_flex),
        "forearm_roll_joint": 0.0,
        "wrist_flex_joint": _u(rng, cfg.wrist_flex),
        "wrist_roll_joint": 0.0,
        "l_gripper_finger_joint": 0.0,
        "r_gripper_finger_joint": 0.0,
    }


def raised_joints(rng: np.random.Generator, cfg: StartConfig, top_height: float, pan: float) -> dict[str, float] | None:
    """Arm raised over a top at ``top_height`` (m); None if the torso cannot reach it."""
    clearance = _u(rng, cfg.top_clearance)
    torso = top_height + clearance - TOP_TIP_Z0
    if not (TORSO_RANGE[0] <= torso <= TORSO_RANGE[1]):
        return None
    return {
        "torso_lift_joint": torso, "head_pan_joint": 0.0, "head_tilt_joint": _u(rng, cfg.top_head_tilt),
        "shoulder_pan_joint": pan, "shoulder_lift_joint": _u(rng, cfg.top_shoulder_lift),
        "upperarm_roll_joint": 0.0, "elbow_flex_joint": _u(rng, cfg.top_elbow_flex), "forearm_roll_joint": 0.0,
        "wrist_flex_joint": _u(rng, cfg.top_wrist_flex), "wrist_roll_joint": 0.0,
        "l_gripper_finger_joint": 0.0, "r_gripper_finger_joint": 0.0,
    }


def base_pose_free(layout: HomeLayout, x: float, y: float, obstacles: list[Rect], objects, margin: float = 0.0) -> bool:
    if layout.room_of(x, y) is None:
        return False
    if any(o.distance_to(x, y) < BASE_RADIUS + margin for o in obstacles):
        return False
    return all(math.hypot(x - o.x, y - o.y) > BASE_RADIUS + o.radius + 0.05 for o in objects if o.support == "floor")


def _sweep_clear(shoulder: np.ndarray, arm_dir: float, obstacles: list[Rect], objects, exclude=(),
                 reach: float = REACH[1] + 0.05) -> bool:
    """The arm's start line (shoulder to ``reach``) touches nothing."""
    for t in np.linspace(0.15, reach, 8):
        p = shoulder + t * _unit(arm_dir)
        if any(o.distance_to(*p) < 0.08 for o in obstacles):
            return False
        if any(math.hypot(p[0] - o.x, p[1] - o.y) < o.radius + 0.08 for o in objects
               if o.support == "floor" and o.name not in exclude):
            return False
    return True


def _base_from_arm(shoulder: np.ndarray, arm_dir: float, pan: float) -> tuple[float, float, float]:
    yaw = arm_dir - pan
    base = shoulder - SHOULDER_OFFSET * _unit(yaw)
    return float(base[0]), float(base[1]), float(math.atan2(math.sin(yaw), math.cos(yaw)))


def _immovable(rng, layout: HomeLayout, cfg: StartConfig, joints) -> StartState | None:
    faces: list[tuple[str, np.ndarray, np.ndarray, float]] = []
    for w in layout.walls:
        faces += [(w.name, m, n, h) for m, n, h in w.rect.faces()]
    for f in layout.furniture:
        if _furniture_type(f.type_id).solid_base:
            faces += [(f.name, m, n, h) for m, n, h in f.rect.faces()[:1] + f.rect.faces()[2:]]
    name, mid, normal, half = faces[int(rng.integers(len(faces)))]
    if half < 0.25:
        return None
    tangent = np.array([-normal[1], normal[0]])
    face_point = mid + tangent * rng.uniform(-half + 0.2, half - 0.2)
    q = face_point + normal * CONTACT_OFFSET  # the arm's centre line meets this plane at theta_h
    d_s = rng.uniform(0.38, 0.48)
    r_h = rng.uniform(FINGERTIP_REACH[0] + 0.005, FINGERTIP_REACH[1])  # the gripper's far end meets the face
    beta = math.acos(d_s / r_h)
    theta_h = _u(rng, cfg.hit_angle) * (1 if rng.uniform() < 0.5 else -1)
    best = None
    for sign in (1, -1):
        u_h = math.atan2(-normal[1], -normal[0]) + sign * beta
        shoulder = q - r_h * _unit(u_h)
        arm_dir = u_h - theta_h
        g0 = shoulder + r_h * _unit(arm_dir)
        gap = float(np.dot(g0 - q, normal))
        if best is None or gap > best[0]:
            best = (gap, shoulder, arm_dir)
    gap, shoulder, arm_dir = best  # type: ignore[misc]
    line = [shoulder + t * _unit(arm_dir) for t in np.linspace(0.3, FINGERTIP_REACH[2], 10)]
    if min(float(np.dot(p - face_point, normal)) for p in line) < CONTACT_OFFSET + 0.01:
        return None  # the arm (fingertips included) must start clear of the face
    base = _base_from_arm(shoulder, arm_dir, joints["shoulder_pan_joint"])
    obstacles = layout.obstacles()
    if not base_pose_free(layout, base[0], base[1], obstacles, layout.objects, 0.02):
        return None
    if not _sweep_clear(shoulder, arm_dir, obstacles, layout.objects, reach=r_h - 0.2):
        return None
    info = {"obstacle": name, "hit_angle": round(theta_h, 4), "hit_radius": round(r_h, 4)}
    return StartState(base, joints, layout.objects, "immovable", info)


def _open_spot(rng, layout: HomeLayout, clearance: float, objects, exclude=()):
    x0, y0, x1, y1 = layout.rooms[int(rng.integers(len(layout.rooms)))]
    x, y = rng.uniform(x0 + 0.4, x1 - 0.4), rng.uniform(y0 + 0.4, y1 - 0.4)
    arm_dir = rng.uniform(-math.pi, math.pi)
    shoulder = np.array([x, y])
    obstacles = layout.obstacles()
    if any(o.distance_to(x, y) < clearance for o in obstacles):
        return None
    others = [o for o in objects if o.support == "floor" and o.name not in exclude]
    if any(math.hypot(x - o.x, y - o.y) < clearance + o.radius for o in others):
        return None
    return shoulder, arm_dir


def _object(rng, layout: HomeLayout, cfg: StartConfig, joints) -> StartState | None:
    floor_objs = [o for o in layout.objects if o.support == "floor" and o.height >= SWEEP_MIN_HEIGHT]
    if not floor_objs:
        return None
    k = 2 if (rng.uniform() < 0.25 and len(floor_objs) > 1) else 1
    chosen = [floor_objs[i] for i in rng.choice(len(floor_objs), size=k, replace=False)]
    names = {o.name for o in chosen}
    spot = _open_spot(rng, layout, REACH[1] + 0.25, layout.objects, exclude=names)
    if spot is None:
        return None
    shoulder, arm_dir = spot
    moved = {}
    sides = [1, -1] if rng.uniform() < 0.5 else [-1, 1]
    for obj, side in zip(chosen, sides):
        r_o = rng.uniform(REACH[0] + obj.radius * 0.5, REACH[1] - obj.radius * 0.3)
        theta = side * (_u(rng, cfg.hit_angle) + obj.radius / r_o + ARM_HALF_WIDTH / r_o)
        p = shoulder + r_o * _unit(arm_dir + theta)
        moved[obj.name] = obj.moved_to(float(p[0]), float(p[1]), 0.0, float(rng.uniform(-math.pi, math.pi)), "floor")
    objects = tuple(moved.get(o.name, o) for o in layout.objects)
    base = _base_from_arm(shoulder, arm_dir, joints["shoulder_pan_joint"])
    if not base_pose_free(layout, base[0], base[1], layout.obstacles(), [o for o in objects if o.name not in names], 0.02):
        return None
    placed = list(moved.values())
    if len(placed) == 2 and math.hypot(placed[0].x - placed[1].x, placed[0].y - placed[1].y) < placed[0].radius + placed[1].radius + 0.05:
        return None
    info = {"objects_in_sweep": sorted(names)}
    return StartState(base, joints, objects, "object", info)


def _furniture_object(rng, layout: HomeLayout, cfg: StartConfig, joints) -> StartState | None:
    tops = [f for f in layout.furniture if f.height + 0.04 - TOP_TIP_Z0 <= TORSO_RANGE[1]
            and _furniture_type(f.type_id).top]
    if not tops:
        return None
    piece = tops[int(rng.integers(len(tops)))]
    faces = piece.rect.faces()
    mid, normal, half = [faces[0], faces[2], faces[3]][int(rng.integers(3))]  # not the back
    if half < 0.3:
        return None
    tangent = np.array([-normal[1], normal[0]])
    q = mid + tangent * rng.uniform(-half + 0.25, half - 0.25)
    d_sf = rng.uniform(0.42, 0.52)  # shoulder to face
    shoulder = q + normal * d_sf
    arm_dir = math.atan2(-normal[1], -normal[0])
    raised = raised_joints(rng, cfg, piece.height, joints["shoulder_pan_joint"])
    if raised is None:
        return None
    candidates = [o for o in layout.objects if o.support == piece.name]
    candidates += [o for o in layout.objects if o.support == "floor" and o.height >= SWEEP_MIN_HEIGHT]
    if not candidates:
        return None
    k = 2 if (rng.uniform() < 0.25 and len(candidates) > 1) else 1
    chosen = [candidates[i] for i in rng.choice(len(candidates), size=k, replace=False)]
    moved = {}
    sides = [1, -1] if rng.uniform() < 0.5 else [-1, 1]
    for obj, side in zip(chosen, sides):
        r_o = rng.uniform(*TOP_REACH)
        theta = side * (_u(rng, cfg.hit_angle) + obj.radius / r_o + ARM_HALF_WIDTH / r_o)
        p = shoulder + r_o * _unit(arm_dir + theta)
        if piece.rect.distance_to(*p) > 0 or _inset(piece.rect, p) < obj.radius + 0.03:
            return None
        moved[obj.name] = obj.moved_to(float(p[0]), float(p[1]), piece.height, float(rng.uniform(-math.pi, math.pi)), piece.name)
    placed = list(moved.values())
    if len(placed) == 2 and math.hypot(placed[0].x - placed[1].x, placed[0].y - placed[1].y) < placed[0].radius + placed[1].radius + 0.05:
        return None
    objects = tuple(moved.get(o.name, o) for o in layout.objects)
    if not _raised_arm_clear(layout, piece.rect, shoulder, arm_dir, [o for o in objects if o.support == piece.name and o.name not in moved]):
        return None
    base = _base_from_arm(shoulder, arm_dir, raised["shoulder_pan_joint"])
    others = [o for o in objects if o.name not in moved]
    if not base_pose_free(layout, base[0], base[1], layout.obstacles(), others, 0.02):
        return None
    info = {"furniture": piece.name, "objects_in_sweep": sorted(moved), "top_height": round(piece.height, 4)}
    return StartState(base, raised, objects, "furniture-object", info)


def _raised_arm_clear(layout: HomeLayout, top: Rect, shoulder: np.ndarray, arm_dir: float, on_top) -> bool:
    """The raised arm's start line (to the fingertips) stays over ``top`` and touches nothing."""
    others = [r for r in layout.obstacles() if r is not top]
    for t in np.linspace(0.3, TOP_REACH[1] + 0.12, 10):
        p = shoulder + t * _unit(arm_dir)
        if any(o.distance_to(*p) < 0.08 for o in others):
            return False
        if t >= TOP_REACH[0] - 0.1 and _inset(top, p) < 0.04:
            return False
        if any(math.hypot(p[0] - o.x, p[1] - o.y) < o.radius + 0.08 for o in on_top):
            return False
    return True


def _inset(rect: Rect, p: np.ndarray) -> float:
    """Distance (m) from a point inside ``rect`` to its nearest edge."""
    c, s = math.cos(rect.yaw), math.sin(rect.yaw)
    dx, dy = p[0] - rect.cx, p[1] - rect.cy
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    return min(rect.hx - abs(lx), rect.hy - abs(ly))


def _furniture_type(type_id: str):
    return load_catalogue().furniture_type(type_id)


def _open(rng, layout: HomeLayout, cfg: StartConfig, joints) -> StartState | None:
    spot = _open_spot(rng, layout, cfg.open_clearance, layout.objects)
    if spot is None:
        return None
    shoulder, arm_dir = spot
    base = _base_from_arm(shoulder, arm_dir, joints["shoulder_pan_joint"])
    if not base_pose_free(layout, base[0], base[1], layout.obstacles(), layout.objects, 0.02):
        return None
    return StartState(base, joints, layout.objects, "open", {})


_SAMPLERS = {"immovable": _immovable, "object": _object, "furniture-object": _furniture_object, "open": _open}


def sample_start(rng: np.random.Generator, layout: HomeLayout, cfg: StartConfig = StartConfig(),
                 situation: str | None = None) -> StartState:
    """A start state; ``situation`` forces one of SITUATIONS, else it is drawn from the weights
    (a drawn situation that has no feasible start in this scene is replaced by another)."""
    if situation is not None and situation not in _SAMPLERS:
        raise SamplingError(f"unknown situation '{situation}'; choose from {SITUATIONS}")
    forced = situation is not None
    weights = np.asarray(cfg.situation_weights, float)
    for _ in range(len(SITUATIONS)):
        if not forced:
            situation = SITUATIONS[int(rng.choice(len(SITUATIONS), p=weights / weights.sum()))]
        for _ in range(cfg.max_attempts):
            joints = sample_joints(rng, cfg)
            start = _SAMPLERS[situation](rng, layout, cfg, joints)
            if start is not None:
                return start
        if forced:
            break
        weights[SITUATIONS.index(situation)] = 0.0  # infeasible in this scene: draw another
        if weights.sum() == 0:
            break
    raise SamplingError(
        f"no '{situation}' start found in {cfg.max_attempts} attempts in scene "
        f"{layout.config.family}/{layout.config.scene_seed}; try another scene seed"
    )
