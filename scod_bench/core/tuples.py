"""The tuple every generator produces and every writer consumes (no simulator import)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

OUTCOMES = ("identical", "different", "moved")
"""Outcome names, in ClassLabel order."""
IDENTICAL, DIFFERENT, MOVED = (OUTCOMES.index(o) for o in ("identical", "different", "moved"))
"""Their integer class indices (the stored ``outcome`` column, the evaluator's and the models' labels)."""


@dataclass
class SCTuple:
    """One labelled pair of final observations.

    obs1, obs2: H x W x 3 uint8 RGB. mask1, mask2: H x W bool (True = "differs").
    outcome: one of OUTCOMES. meta: JSON-serialisable metadata (seed, actions,
    permutation, start pose, diagnostics, software versions).
    """

    obs1: np.ndarray
    obs2: np.ndarray
    mask1: np.ndarray
    mask2: np.ndarray
    outcome: str
    meta: dict[str, Any] = field(default_factory=dict)
    seg: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False, compare=False)
    """Optional raw per-actor segmentation (H x W int32) of obs1/obs2; not written by the writers."""
    traces: tuple[list, list] | None = field(default=None, repr=False, compare=False)
    """Optional joint trajectories of the two rollouts: [(time s, {joint: rad or m}), ...]."""

    @property
    def ambiguous(self) -> bool:
        return bool(self.meta.get("ambiguous", False))
