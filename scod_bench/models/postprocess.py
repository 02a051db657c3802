"""Mask post-processing fitted on val by ``scod-bench calibrate`` and applied by ``predict`` (numpy, OpenCV)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MaskCleanup:
    """``probability > threshold``, then connected components (8-connectivity) below ``min_area`` px removed."""

    threshold: float = 0.5
    min_area: int = 0

    def apply(self, probs: np.ndarray) -> np.ndarray:
        """(..., H, W) float probabilities -> (..., H, W) bool masks."""
        import cv2

        masks = probs > self.threshold
        if self.min_area <= 1:
            return masks
        flat = masks.reshape(-1, *masks.shape[-2:])
        for k in range(len(flat)):
            n, labels, stats, _ = cv2.connectedComponentsWithStats(flat[k].astype(np.uint8), connectivity=8)
            small = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] < self.min_area) + 1
            if len(small):
                flat[k][np.isin(labels, small)] = False
        return flat.reshape(masks.shape)
