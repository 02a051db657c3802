"""Naive subtraction (paper App. D): threshold the per-pixel max-channel |obs1 - obs2|, then clean up.

mask = opening(max_c |obs1 - obs2| > tau) with an OpenCV k x k square opening
(drops isolated pixels), the same mask for both images. Its known weakness:
both masks are the union of where the object was and where it is, so a moved
object's IoU is bounded by overlap/union of its two footprints; and any robot
motion or lighting change is "different". ``tau`` is chosen on ``val`` by
``fit`` (grid search maximising the mean of the three headline metrics).
No trainable parameters; the logits are +/- 10.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from . import register_model
from .base import MaskModel

TAU_GRID = tuple(round(0.01 * k, 2) for k in range(1, 31))  # 0.01 ... 0.30 (RGB in [0, 1])


@register_model("naive")
class NaiveSubtraction(MaskModel):
    """obs B x 3 x H x W in [0, 1] -> B x 2 x H x W logits (+10 where the opened difference mask is set)."""

    @dataclass
    class Config:
        tau: float = 0.05
        """Threshold on max-channel |obs1 - obs2| (RGB in [0, 1])."""
        kernel: int = 3
        """Side of the square structuring element of the opening (1 = no clean-up)."""

    def __init__(self, cfg: "NaiveSubtraction.Config"):
        super().__init__(cfg)
        self.register_buffer("tau", torch.tensor(float(cfg.tau)))

    def difference_mask(self, obs1: torch.Tensor, obs2: torch.Tensor, tau: float | None = None) -> np.ndarray:
        """B x H x W bool after thresholding and opening."""
        import cv2

        t = float(self.tau) if tau is None else tau
        raw = ((obs1 - obs2).abs().amax(1) > t).cpu().numpy().astype(np.uint8)
        if self.cfg.kernel <= 1:
            return raw.astype(bool)
        k = np.ones((self.cfg.kernel, self.cfg.kernel), np.uint8)
        return np.stack([cv2.morphologyEx(m, cv2.MORPH_OPEN, k) for m in raw]).astype(bool)

    def forward(self, obs1: torch.Tensor, obs2: torch.Tensor) -> torch.Tensor:
        m = torch.from_numpy(self.difference_mask(obs1, obs2)).to(obs1.device)
        logits = torch.where(m, 10.0, -10.0).to(obs1.dtype)
        return logits.unsqueeze(1).repeat(1, 2, 1, 1)

    def fit(self, score) -> dict:
        """Choose ``tau`` from ``TAU_GRID`` maximising the mean of the three headline metrics of
        ``score(model) -> {metric: value}`` (the evaluator on ``val``); returns the best metrics."""
        best: tuple[float, float, dict] | None = None
        for tau in TAU_GRID:
            self.set_tau(tau)
            m = score(self)
            s = sum(m[k] or 0.0 for k in ("movable_iou", "immovable_accuracy", "free_space_accuracy")) / 3
            if best is None or s > best[0]:
                best = (s, tau, dict(m, tau=tau))
        self.set_tau(best[1])
        return best[2]

    def set_tau(self, tau: float) -> None:
        self.tau.fill_(float(tau))
        self.cfg.tau = float(tau)
