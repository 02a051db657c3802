"""Learning-rate schedules of ``scod-bench train`` (torch, no simulator).

``restarts`` is cosine annealing with warm restarts (SGDR, Loshchilov & Hutter 2017): cycle 0 lasts
``cycle_steps`` optimiser steps and opens with a linear warm-up over its first 5 %, each later cycle is
``cycle_mult`` times as long as the one before and starts again at the peak learning rate, and every
cycle anneals to 0 by its last step. With ``cycle_mult`` 2 the cycle ends fall at 1, 3, 7, 15, ... times
``cycle_steps``: each end has seen about twice the samples of the one before, at a fully annealed
learning rate, so two consecutive ends are the "one doubling of samples" a plateau rule compares. The
factor is a pure function of the step, so a resumed run follows the same curve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

WARMUP = 0.05
"""Share of the first cycle (restarts) or of the run (onecycle) spent warming up linearly."""


@dataclass(frozen=True)
class Restarts:
    """The warm-restart schedule: ``factor(step)`` multiplies the peak learning rate."""

    cycle_steps: int
    """Length of cycle 0 in optimiser steps (>= 1)."""
    cycle_mult: int = 2
    """Each cycle is this many times as long as the one before (>= 1)."""

    def ends(self, up_to: int) -> list[int]:
        """The steps (counted from 0, the step count after the cycle's last step) at which cycles end, <= up_to."""
        out, length, end = [], self.cycle_steps, self.cycle_steps
        while end <= up_to:
            out.append(end)
            length *= self.cycle_mult
            end += length
        return out

    def _cycle(self, step: int) -> tuple[int, int, int]:
        """(cycle index, steps into it, its length) of the optimiser step ``step`` (0-based)."""
        k, start, length = 0, 0, self.cycle_steps
        while step >= start + length:
            start, length, k = start + length, length * self.cycle_mult, k + 1
        return k, step - start, length

    def factor(self, step: int) -> float:
        """LR multiplier for optimiser step ``step`` (0-based): warm-up, then cosine from 1 to 0 in each cycle."""
        k, t, length = self._cycle(step)
        warm = max(1, round(WARMUP * self.cycle_steps))
        if k == 0 and t < warm:
            return (t + 1) / warm
        lo = warm if k == 0 else 0
        # 1 at the cycle's first step after warm-up, (pi / 2n)^2 at its last: the end point is annealed
        return 0.5 * (1.0 + math.cos(math.pi * (t - lo) / (length - lo)))
