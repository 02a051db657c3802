"""Blocked-scale robot changes for procedural *different* tuples (pure data; no simulator import).

A procedural *different* tuple moves or turns the robot (``ProceduralConfig``: base shift
0.15-0.8 m, turn 0.15-1.2 rad or arm pan 0.3-0.9 rad), so its two views share little
(changed-pixel fraction: v1 mini ``train-dr-drift`` median 0.30, 5th percentile 0.11). An
SC-experiment's *different* tuple is the arm stopped by an immovable object in one order
only: v1 mini ``val`` records a shoulder-pan difference of 0.022-0.228 rad (median 0.051),
a base shift of 0.8-10.6 mm and a base turn of 2.1-56 mrad between the two final poses, and
a changed-pixel fraction of 0.03-0.31 at 60 deg (v1 full ``test-gen-fov`` at 90 deg: median
0.04). A model trained on the large changes alone reads the small ones as a moved object.

``BlockedChange`` makes a share of the *different* tuples blocked-scale: the second pose
pans the arm, shifts and turns the base together, each magnitude log-uniform within ranges
covering mini ``val``'s, with random signs and direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scod_bench.core.jsonable import check_fraction, check_positive_ranges, validated_dataclass
from scod_bench.core.seeding import log_uniform


@dataclass(frozen=True)
class BlockedChange:
    """Share of *different* tuples made blocked-scale and the magnitude ranges [low, high] (low > 0)."""

    share: float = 0.5
    """Fraction of *different* tuples drawn blocked-scale (the rest keep ``ProceduralConfig``'s changes)."""
    arm_pan_rad: tuple[float, float] = (0.02, 0.25)
    """Shoulder-pan change (rad), log-uniform in magnitude, random sign."""
    base_pos_m: tuple[float, float] = (0.0005, 0.012)
    """Planar base shift (m), log-uniform in magnitude, uniform in direction."""
    base_yaw_rad: tuple[float, float] = (0.002, 0.06)
    """Base turn (rad), log-uniform in magnitude, random sign."""

    def validate(self) -> None:
        check_fraction("blocked_change share", self.share)
        check_positive_ranges("blocked_change", self, ("arm_pan_rad", "base_pos_m", "base_yaw_rad"))

    def draw(self, rng: np.random.Generator) -> tuple[float, float, float, float]:
        """(dpan rad, dx m, dy m, dyaw rad) for one tuple."""
        pan = float(rng.choice([-1.0, 1.0])) * log_uniform(rng, *self.arm_pan_rad)
        r, a = log_uniform(rng, *self.base_pos_m), rng.uniform(-math.pi, math.pi)
        yaw = float(rng.choice([-1.0, 1.0])) * log_uniform(rng, *self.base_yaw_rad)
        return pan, r * math.cos(a), r * math.sin(a), yaw

    @classmethod
    def from_dict(cls, d: dict) -> "BlockedChange":
        return validated_dataclass(cls, d, "blocked_change")
