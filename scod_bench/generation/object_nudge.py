"""SC-scale object moves for procedural *moved* tuples (pure data; no simulator import).

A procedural *moved* tuple displaces 1-3 visible objects by 0.06-0.30 m and turns them by
0.3-pi rad (``ProceduralConfig``), so the moved objects change many pixels (v1 mini
``train-dr-blocked``: median displacement 0.17 m, rotation 104 deg). An SC-experiment's arm
mostly nudges what it touches: v1 mini ``val`` records a median displacement of 0.053 m (5th
percentile 0.013 m) and rotation of 9.5 deg; full ``test-gen-scene`` 0.048 m and 7.6 deg. A
model that never saw a nudge labelled *moved* reads one as free space (the edge ring it leaves
looks like base drift).

``ObjectNudge`` makes a share of the *moved* tuples SC-scale: their objects move by a distance
and turn by an angle drawn within the ranges below instead (uniformly, or uniformly in log scale
for more of the smallest nudges: ``train-dr-nudge-small``), and a nudge moves ``objects`` of them;
the labeller still decides that they moved (beyond its 0.01 m / 5 deg tolerance, changing at least
12 pixels).
"""

from __future__ import annotations

from dataclasses import dataclass

from scod_bench.core.errors import ConfigError
from scod_bench.core.jsonable import check_fraction, check_positive_ranges, validated_dataclass

SCALES = ("uniform", "log")


@dataclass(frozen=True)
class ObjectNudge:
    """Share of *moved* tuples nudged and the ranges [low, high] of the nudge."""

    share: float = 0.5
    """Fraction of *moved* tuples nudged (the rest keep ``ProceduralConfig``'s moves)."""
    distance_m: tuple[float, float] = (0.01, 0.08)
    """Displacement of each moved object (m), drawn as ``scale`` says, in a uniform direction."""
    rotation_rad: tuple[float, float] = (0.01, 0.35)
    """Turn of each moved object about the vertical (rad), drawn as ``scale`` says, random sign."""
    scale: str = "uniform"
    """How distance and turn are drawn in their ranges: "uniform", or "log" (uniform in log scale)."""
    objects: tuple[int, int] = (1, 3)
    """How many of the visible objects a nudge moves, [min, max], uniform (as the large moves)."""

    def validate(self) -> None:
        check_fraction("object_nudge share", self.share)
        check_positive_ranges("object_nudge", self, ("distance_m", "rotation_rad"))
        if self.scale not in SCALES:
            raise ConfigError(f"object_nudge scale '{self.scale}': choose from {SCALES}")
        lo, hi = self.objects
        if not 1 <= lo <= hi:
            raise ConfigError(f"object_nudge objects {lo, hi}: need 1 <= min <= max")

    @classmethod
    def from_dict(cls, d: dict) -> "ObjectNudge":
        return validated_dataclass(cls, d, "object_nudge")
