"""Plain state records exchanged between the session, samplers and labeller (no simulator import)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .layout import ObjectSpec


@dataclass
class Frame:
    """One camera capture: ``rgb`` HxWx3 uint8, ``seg`` HxW int32 per-actor segmentation ids."""

    rgb: np.ndarray
    seg: np.ndarray


@dataclass
class RobotState:
    """Joint positions (rad or m) by joint name, base pose (x, y m; yaw rad)."""

    joints: dict[str, float]
    base: tuple[float, float, float]


@dataclass
class WorldState:
    """Everything the labeller compares: robot state and object poses (p xyz m, q wxyz)."""

    robot: RobotState
    objects: dict[str, tuple[tuple[float, float, float], tuple[float, float, float, float]]]
    settle_steps: int = 0


@dataclass(frozen=True)
class StartState:
    """A start: base pose (x, y, yaw), joint positions by name, and object placements."""

    base: tuple[float, float, float]
    joints: dict[str, float]
    objects: tuple[ObjectSpec, ...]
    situation: str = "unspecified"
    info: dict = field(default_factory=dict)
