"""Exact SC-experiment labels from simulator state (no simulator import).

Precedence: robot configuration differs -> ``different`` (masks all ones);
else movable objects that moved *and are visible* -> ``moved`` (mask_k = their
segmentation in obs_k); else ``identical`` (masks all zeros). Tuples near a
threshold, or whose pixels disagree with the state, are flagged ambiguous.
Tolerances were set from measurements (see DATASHEET.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from scod_bench.sim.state import Frame, WorldState


@dataclass(frozen=True)
class LabelConfig:
    """Thresholds. Angles rad unless noted, distances m, pixel counts at the capture resolution."""

    joint_tol: float = 0.01
    """Max |q1 - q2| over arm, head and torso joints above which the robot 'differs'."""
    base_pos_tol: float = 0.01
    base_yaw_tol: float = 0.02
    obj_pos_tol: float = 0.01
    """Object displacement between the two rollouts above which it 'moved'."""
    obj_rot_tol_deg: float = 5.0
    ambiguity_band: tuple[float, float] = (0.5, 2.0)
    """A robot ratio value/tolerance inside this band marks the tuple ambiguous; for objects,
    a ratio in (band[0], 1) with visibly changed pixels does (moved, but not labelled so)."""
    pixel_delta: int = 12
    """A pixel 'differs' when any channel differs by more than this (0-255)."""
    min_visible_px: int = 1
    """A moved object counts only if it covers at least this many pixels in obs1 or obs2."""
    min_mask_change_px: int = 12
    """A moved, visible object must change at least this many pixels (mask1 xor mask2)."""
    different_min_changed_frac: float = 0.005
    """A 'different' tuple whose images differ on fewer pixels is ambiguous."""
    identical_max_changed_frac: float = 0.002
    """An 'identical' tuple whose images differ on more pixels is ambiguous."""


@dataclass
class Label:
    outcome: str
    mask1: np.ndarray
    mask2: np.ndarray
    ambiguous: bool
    reasons: list[str] = field(default_factory=list)
    diagnostics: dict[str, Any] = field(default_factory=dict)


def _angle_diff(a: float, b: float) -> float:
    return abs(math.atan2(math.sin(a - b), math.cos(a - b)))


def quat_angle_deg(q1, q2) -> float:
    """Rotation angle (degrees) between two unit quaternions (wxyz)."""
    d = abs(float(np.dot(np.asarray(q1, float), np.asarray(q2, float))))
    return math.degrees(2.0 * math.acos(min(1.0, d)))


def robot_difference(s1: WorldState, s2: WorldState, ignore: tuple[str, ...] = ()) -> dict[str, Any]:
    """Largest joint difference (rad/m, and which joint) and base pose differences."""
    worst, joint = 0.0, ""
    for name, v in s1.robot.joints.items():
        if name in ignore or "gripper" in name:
            continue
        d = abs(v - s2.robot.joints[name])
        if d > worst:
            worst, joint = d, name
    (x1, y1, t1), (x2, y2, t2) = s1.robot.base, s2.robot.base
    return {
        "max_joint_diff": worst, "max_joint": joint,
        "base_pos_diff": math.hypot(x1 - x2, y1 - y2), "base_yaw_diff": _angle_diff(t1, t2),
    }


def robot_ratio(robot: dict[str, Any], cfg: LabelConfig) -> float:
    """Largest robot difference as a multiple of its tolerance (>= 1: the robot 'differs')."""
    return max(robot["max_joint_diff"] / cfg.joint_tol, robot["base_pos_diff"] / cfg.base_pos_tol,
               robot["base_yaw_diff"] / cfg.base_yaw_tol)


def object_ratio(p1, q1, p2, q2, cfg: LabelConfig) -> tuple[float, float, float]:
    """(displacement m, rotation deg, larger of the two as a multiple of its tolerance)."""
    disp = float(np.linalg.norm(np.subtract(p1, p2)))
    rot = quat_angle_deg(q1, q2)
    return disp, rot, max(disp / cfg.obj_pos_tol, rot / cfg.obj_rot_tol_deg)


@dataclass(frozen=True)
class StateVerdict:
    """What the two world states alone imply, before any pixel is rendered."""

    possible: frozenset[str]
    """Outcomes ``label_outcome`` can still return (pixels decide between moved/identical)."""
    robot_ambiguous: bool
    """The robot difference lies in the ambiguity band: the tuple is ambiguous whatever the pixels."""


def state_verdict(s1: WorldState, s2: WorldState, cfg: LabelConfig = LabelConfig()) -> StateVerdict:
    """The outcomes the labeller can give these two states (same rules as ``label_outcome``)."""
    ratio = robot_ratio(robot_difference(s1, s2), cfg)
    lo, hi = cfg.ambiguity_band
    if ratio >= 1.0:
        possible = frozenset({"different"})
    elif any(object_ratio(*s1.objects[n], *s2.objects[n], cfg)[2] >= 1.0 for n in s1.objects):
        possible = frozenset({"moved", "identical"})
    else:
        possible = frozenset({"identical"})
    return StateVerdict(possible, lo < ratio < hi)


def changed_fraction(rgb1: np.ndarray, rgb2: np.ndarray, delta: int) -> float:
    """Fraction of pixels where any channel differs by more than ``delta``, after a 3x3
    morphological opening that drops one-pixel edge slivers (sub-mrad joint jitter)."""
    import cv2

    d = np.abs(rgb1.astype(np.int16) - rgb2.astype(np.int16)).max(axis=-1)
    changed = (d > delta).astype(np.uint8)
    opened = cv2.morphologyEx(changed, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    return float(opened.mean())


def label_outcome(s1: WorldState, s2: WorldState, f1: Frame, f2: Frame, seg_ids: dict[str, int],
                  cfg: LabelConfig = LabelConfig()) -> Label:
    """Label one SC-experiment from the two final world states and frames."""
    shape = f1.rgb.shape[:2]
    lo, hi = cfg.ambiguity_band
    reasons: list[str] = []
    robot = robot_difference(s1, s2)
    ratio = robot_ratio(robot, cfg)
    frac = changed_fraction(f1.rgb, f2.rgb, cfg.pixel_delta)
    per_object, moved_visible = {}, []
    for name, (p1, q1) in s1.objects.items():
        p2, q2 = s2.objects[name]
        disp, rot, obj_ratio = object_ratio(p1, q1, p2, q2, cfg)
        sid = seg_ids[name]
        m1, m2 = f1.seg == sid, f2.seg == sid
        if obj_ratio > lo or m1.any() or m2.any():
            per_object[name] = {
                "displacement_m": round(disp, 5), "rotation_deg": round(rot, 3),
                "pixels1": int(m1.sum()), "pixels2": int(m2.sum()), "xor_pixels": int((m1 ^ m2).sum()),
            }
        visible = max(m1.sum(), m2.sum()) >= cfg.min_visible_px
        pixels_changed = int((m1 ^ m2).sum()) >= cfg.min_mask_change_px
        if lo < obj_ratio < 1.0 and pixels_changed:
            reasons.append(f"object {name} moved visibly but below the tolerance ({disp:.4f} m, {rot:.2f} deg)")
        if obj_ratio >= 1.0 and visible:
            moved_visible.append(name)
            if not pixels_changed:
                reasons.append(f"object {name} moved but its pixels barely changed")
    diag = {**{k: (round(v, 6) if isinstance(v, float) else v) for k, v in robot.items()},
            "robot_ratio": round(ratio, 4), "changed_pixel_fraction": round(frac, 6),
            "objects": per_object, "moved_objects": moved_visible,
            "settle_steps": [s1.settle_steps, s2.settle_steps]}
    if lo < ratio < hi:
        reasons.append(f"robot difference near the tolerance (ratio {ratio:.2f})")
    if ratio >= 1.0:
        outcome = "different"
        m1 = np.ones(shape, bool)
        m2 = np.ones(shape, bool)
        if frac < cfg.different_min_changed_frac:
            reasons.append(f"robot state differs but only {frac:.4f} of pixels changed")
    elif moved_visible:
        outcome = "moved"
        ids = [seg_ids[n] for n in moved_visible]
        m1, m2 = np.isin(f1.seg, ids), np.isin(f2.seg, ids)
    else:
        outcome = "identical"
        m1 = np.zeros(shape, bool)
        m2 = np.zeros(shape, bool)
        if frac > cfg.identical_max_changed_frac:
            reasons.append(f"state identical but {frac:.4f} of pixels changed")
    diag["mask_pixels"] = [int(m1.sum()), int(m2.sum())]
    return Label(outcome, m1, m2, bool(reasons), reasons, diag)
