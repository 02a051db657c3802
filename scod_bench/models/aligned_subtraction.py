"""Aligned subtraction: a training-free OpenCV baseline that registers the two views before differencing.

Per pair (RGB in [0, 1], H x W):

1. global translation of obs2 against obs1 by phase correlation of the grey images
   (``cv2.phaseCorrelate`` with a Hann window; sub-pixel, in pixels);
2. from a shift of half a pixel on (and while the shift leaves ``MIN_INTERIOR`` px to compare), obs2 is
   warped back onto obs1 and the band of ``ceil(shift)`` px the warp leaves at the border is ignored. If that
   shrinks the area where max-channel |obs1 - obs2| > ``tau`` below ``explain_ratio`` times the unaligned
   area (both counted inside the band), the view itself moved: beyond ``max_shift`` px it is
   *different*, both masks all ones, else the aligned residual is used. If it does not, the correlation
   peak was a moved object's and the unaligned residual is used;
3. the residual is cleaned by a ``kernel`` x ``kernel`` opening, grown by hysteresis through connected
   pixels above ``low_ratio * tau`` (the low-contrast parts of a moved object), and rid of 8-connected
   components smaller than ``min_area`` px;
4. if the cleaned residual covers more than ``max_residual`` of the image, *different* (all ones);
   otherwise the residual is the mask of both images (empty: *identical*; else *moved*).

The outcome is carried by the masks, as the evaluator's coverage rule reads them. The thresholds are
fitted on ``val`` only (``fit``: a coordinate search over ``GRID`` maximising the mean of the three
headline metrics), like naive subtraction's. No trainable parameters; logits are +/- 10.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from . import register_model
from .base import MaskModel

GRID = {
    "max_shift": (0.5, 0.75, 1.0, 1.5, 2.0, 3.0),
    "tau": (0.03, 0.05, 0.08, 0.12, 0.16, 0.2),
    "min_area": (1, 6, 12, 24, 48),
    "max_residual": (0.05, 0.08, 0.12, 0.16, 0.2, 0.3, 1.0),
    "explain_ratio": (0.6, 0.8, 1.0, 1.25, 2.0),
    "low_ratio": (0.125, 0.25, 0.5, 1.0),
}
MIN_INTERIOR = 32
"""An alignment is tried only if it leaves at least this many px of the image on each axis to compare."""
# One pass over every threshold, then the two that interact most are searched again.
FIT_ORDER = ("max_shift", "explain_ratio", "tau", "low_ratio", "min_area", "max_residual", "max_shift", "tau")


@dataclass(frozen=True)
class PairVerdict:
    """What the baseline saw in one pair: the global shift (px), the residual mask and the outcome."""

    shift: float
    mask: np.ndarray  # H x W bool, the same for both images
    outcome: str  # identical | different | moved


@register_model("aligned-subtraction")
class AlignedSubtraction(MaskModel):
    """obs B x 3 x H x W in [0, 1] -> B x 2 x H x W logits (+10 inside the mask, -10 outside)."""

    @dataclass
    class Config:
        tau: float = 0.08
        """Threshold on the aligned max-channel |obs1 - warp(obs2)| (RGB in [0, 1])."""
        kernel: int = 3
        """Side of the square opening's structuring element (1 = no opening)."""
        min_area: int = 12
        """Connected components of the residual smaller than this (px) are dropped."""
        max_shift: float = 1.0
        """A global shift above this (px, phase correlation) means the view changed: *different*."""
        max_residual: float = 0.2
        """A cleaned residual covering more than this fraction of the image means *different*."""
        low_ratio: float = 0.25
        """Hysteresis: the seeds above ``tau`` grow through connected pixels above ``low_ratio * tau``
        (1 = no growing), which recovers the low-contrast parts of a moved object."""
        explain_ratio: float = 1.0
        """A shift is the view's own motion only if aligning by it leaves less than this times the unaligned
        residual area; otherwise the correlation peak is a moved object's and the images stay unaligned."""

    def __init__(self, cfg: "AlignedSubtraction.Config"):
        super().__init__(cfg)

    def verdict(self, a: np.ndarray, b: np.ndarray) -> PairVerdict:
        """One pair, H x W x 3 float32 in [0, 1] each."""
        import cv2

        cfg = self.cfg
        h, w = a.shape[:2]
        ga = cv2.cvtColor(a, cv2.COLOR_RGB2GRAY).astype(np.float64)
        gb = cv2.cvtColor(b, cv2.COLOR_RGB2GRAY).astype(np.float64)
        window = cv2.createHanningWindow((w, h), cv2.CV_64F)
        (dx, dy), _ = cv2.phaseCorrelate(ga, gb, window)
        shift = float(math.hypot(dx, dy))
        residual = np.abs(a - b).max(2)
        raw = (residual > cfg.tau).astype(np.uint8)
        band = math.ceil(shift)
        if shift >= 0.5 and min(h, w) - 2 * band >= MIN_INTERIOR:  # obs2's content sits at +(dx, dy): move it back
            m = np.float32([[1, 0, -dx], [0, 1, -dy]])
            warped = cv2.warpAffine(b, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            aligned_residual = np.abs(a - warped).max(2)
            inner = (slice(band, h - band), slice(band, w - band))  # where both compare real pixels
            aligned_area = np.count_nonzero(aligned_residual[inner] > cfg.tau)
            if aligned_area < cfg.explain_ratio * np.count_nonzero(raw[inner]):  # the view moved
                if shift > cfg.max_shift:
                    return PairVerdict(shift, np.ones((h, w), bool), "different")
                residual = np.zeros_like(aligned_residual)
                residual[inner] = aligned_residual[inner]
                raw = (residual > cfg.tau).astype(np.uint8)
            else:  # the correlation peak is a moved object's: the view itself stayed
                shift = 0.0
        else:
            shift = 0.0 if shift >= 0.5 else shift  # no credible alignment: compare unaligned
        if cfg.kernel > 1:
            raw = cv2.morphologyEx(raw, cv2.MORPH_OPEN, np.ones((cfg.kernel, cfg.kernel), np.uint8))
        if cfg.low_ratio < 1 and raw.any():  # hysteresis: grow the seeds through weaker differences
            raw = self._grow(raw, residual > cfg.tau * cfg.low_ratio)
        mask = self._drop_small(raw, cfg.min_area)
        if mask.mean() > cfg.max_residual:
            return PairVerdict(shift, np.ones((h, w), bool), "different")
        return PairVerdict(shift, mask, "moved" if mask.any() else "identical")

    @staticmethod
    def _grow(seeds: np.ndarray, weak: np.ndarray) -> np.ndarray:
        """The 8-connected components of ``weak`` (H x W bool) that hold a seed pixel, as uint8 {0, 1}."""
        import cv2

        n, labels = cv2.connectedComponents((weak | seeds.astype(bool)).astype(np.uint8), connectivity=8)
        keep = np.zeros(n, bool)
        keep[np.unique(labels[seeds > 0])] = True
        keep[0] = False
        return keep[labels].astype(np.uint8)

    @staticmethod
    def _drop_small(mask: np.ndarray, min_area: int) -> np.ndarray:
        """H x W uint8 {0, 1} -> bool, without 8-connected components smaller than ``min_area`` px."""
        import cv2

        if min_area <= 1 or not mask.any():
            return mask.astype(bool)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        keep = np.zeros(n, bool)
        keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_area
        return keep[labels]

    def forward(self, obs1: torch.Tensor, obs2: torch.Tensor) -> torch.Tensor:
        a = obs1.permute(0, 2, 3, 1).contiguous().cpu().numpy().astype(np.float32)
        b = obs2.permute(0, 2, 3, 1).contiguous().cpu().numpy().astype(np.float32)
        masks = np.stack([self.verdict(a[i], b[i]).mask for i in range(len(a))])
        logits = torch.where(torch.from_numpy(masks), 10.0, -10.0).to(device=obs1.device, dtype=obs1.dtype)
        return logits.unsqueeze(1).repeat(1, 2, 1, 1)

    def fit(self, score) -> dict:
        """Choose the thresholds from ``GRID`` by coordinate search (order ``FIT_ORDER``), maximising the mean
        of the three headline metrics of ``score(model) -> {metric: value}`` (the evaluator on ``val``)."""
        def objective(m: dict) -> float:
            return sum(m[k] or 0.0 for k in ("movable_iou", "immovable_accuracy", "free_space_accuracy")) / 3

        best_m = score(self)
        best = objective(best_m)
        for name in FIT_ORDER:
            keep = getattr(self.cfg, name)
            for value in GRID[name]:
                if value == keep:
                    continue
                setattr(self.cfg, name, value)
                m = score(self)
                if objective(m) > best:
                    best, best_m, keep = objective(m), m, value
            setattr(self.cfg, name, keep)
        return dict(best_m, **{k: getattr(self.cfg, k) for k in GRID})
