"""Base drift between the two final views of a procedural tuple (pure data; no simulator import).

An SC-experiment plays one action sequence in two orders; the arm's reaction pushes Fetch's
mobile base a little, differently in each order, so the two final views of a *free-space*
tuple are not pixel-identical: the labeller records ``base_pos_diff`` and ``base_yaw_diff``
(v1 mini ``val``, identical tuples: median 0.52 mm and 1.5 mrad, largest 3.57 mm and
9.55 mrad; about 0.65 px of image shift per 4 mrad at 45 deg and 128 px), and every edge
of the image flickers by a pixel. A procedural *identical* tuple shows one frame twice, so a
model trained on procedural tuples alone never sees that drift labelled as free space.

``BaseDrift`` re-renders the second view of *identical* and *moved* procedural tuples from a
base pose shifted by a drift drawn log-uniformly in magnitude (uniform direction and sign),
within ranges chosen to cover what v1 mini ``val`` records. *Different* tuples move the robot
far beyond it and are left as they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scod_bench.core.errors import ConfigError
from scod_bench.core.jsonable import validated_dataclass
from scod_bench.core.seeding import log_uniform


@dataclass(frozen=True)
class BaseDrift:
    """Magnitude ranges [low, high] (low > 0) of the drift applied to the second view's base pose."""

    base_pos_m: tuple[float, float] = (0.0001, 0.0035)
    """Planar shift of the base (m), log-uniform in magnitude, uniform in direction."""
    base_yaw_rad: tuple[float, float] = (0.0002, 0.0095)
    """Base rotation (rad), log-uniform in magnitude, random sign."""

    def validate(self) -> None:
        for name, limit in (("base_pos_m", 0.01), ("base_yaw_rad", 0.02)):  # the labeller's tolerances
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi < limit:
                raise ConfigError(f"base_drift {name} {lo, hi}: need 0 < low <= high < {limit} "
                                  "(the labeller's tolerance for the same robot pose)")

    def draw(self, rng: np.random.Generator) -> tuple[float, float, float]:
        """(dx m, dy m, dyaw rad) for one tuple."""
        r = log_uniform(rng, *self.base_pos_m)
        a = rng.uniform(-math.pi, math.pi)
        yaw = log_uniform(rng, *self.base_yaw_rad)
        return r * math.cos(a), r * math.sin(a), float(rng.choice([-1.0, 1.0])) * yaw

    @classmethod
    def from_dict(cls, d: dict) -> "BaseDrift":
        return validated_dataclass(cls, d, "base_drift")
