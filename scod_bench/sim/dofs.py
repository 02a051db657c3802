"""Degrees of freedom an SC-experiment can command, and how they map to Fetch's action vector.

Fetch's ``pd_joint_delta_pos`` action (13 floats in [-1, 1]) is laid out as
arm (7 joint deltas, 0.1 rad per unit), gripper (1 absolute target), body
(head pan, head tilt, torso: deltas, 0.1 rad or m per unit) and base (forward
velocity 1 m/s per unit, yaw rate 3.14 rad/s per unit). Arm and body deltas are
relative to the *measured* joint position, so a blocked joint stays blocked:
that is what makes the order of commands matter when the robot hits something.
"""

from __future__ import annotations

from dataclasses import dataclass

from scod_bench.core.errors import ConfigError

CONTROL_MODE = "pd_joint_delta_pos"
ACTION_DIM = 13
CONTROL_DT = 0.1  # s per action
GRIPPER_INDEX = 7
GRIPPER_RANGE = (-0.01, 0.05)  # m, the mimic controller's normalisation range


@dataclass(frozen=True)
class DofSpec:
    """One commandable DOF: its action index, units per action unit, and the joint it moves."""

    name: str
    index: int
    per_unit: float  # joint delta (rad or m) produced by an action of 1.0 held for CONTROL_DT
    joint: str  # active joint whose position it changes (limits apply to it)


_ARM = ["shoulder_pan_joint", "shoulder_lift_joint", "upperarm_roll_joint", "elbow_flex_joint",
        "forearm_roll_joint", "wrist_flex_joint", "wrist_roll_joint"]
_BODY = ["head_pan_joint", "head_tilt_joint", "torso_lift_joint"]

DOFS: dict[str, DofSpec] = {n: DofSpec(n, i, 0.1, n) for i, n in enumerate(_ARM)}
DOFS.update({n: DofSpec(n, 8 + i, 0.1, n) for i, n in enumerate(_BODY)})
DOFS["base_rotation"] = DofSpec("base_rotation", 12, 3.14 * CONTROL_DT, "root_z_rotation_joint")

DEFAULT_DOFS = ("shoulder_pan_joint",)

LAG_ALLOWANCE = 0.02
"""Lead (rad or m) of a commanded joint's target over its measured position that is kept
from one command to the next; larger leads (a blocked joint) are dropped. The arm's PD lag
is about 0.02 x speed (rad/s), i.e. <= 0.014 rad at the largest command (0.07 rad / 0.1 s)."""

HELD_DOFS: dict[str, DofSpec] = {n: d for n, d in DOFS.items() if n != "base_rotation"}
"""Joints held at their start position whenever they are not commanded."""


def resolve_dofs(names: tuple[str, ...] | list[str]) -> tuple[DofSpec, ...]:
    """DofSpecs for ``names``; raises ConfigError naming the valid choices."""
    if not names:
        raise ConfigError("no DOF given; choose from: " + ", ".join(DOFS))
    out = []
    for n in names:
        if n not in DOFS:
            raise ConfigError(f"unknown DOF '{n}'; choose from: " + ", ".join(DOFS))
        out.append(DOFS[n])
    if len({d.name for d in out}) != len(out):
        raise ConfigError(f"DOF listed twice in {list(names)}")
    return tuple(out)


def gripper_action(finger_pos: float) -> float:
    """The normalised gripper action that holds the fingers at ``finger_pos`` (m)."""
    lo, hi = GRIPPER_RANGE
    return 2.0 * (finger_pos - lo) / (hi - lo) - 1.0
