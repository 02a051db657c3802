"""Base class and loss helpers shared by the mask models (needs torch)."""

from __future__ import annotations

from typing import Any, Sequence

import torch
import torch.nn.functional as F
from torch import nn


def final_logits(outputs: torch.Tensor | Sequence[torch.Tensor]) -> torch.Tensor:
    """The full-resolution B x 2 x H x W logits of a model's output (a tensor or a list ending with it)."""
    return outputs if isinstance(outputs, torch.Tensor) else outputs[-1]


def bce_at_scale(logits: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    """BCE with logits against the target resized to the logits' resolution (area average: soft targets)."""
    if logits.shape[-2:] != masks.shape[-2:]:
        masks = F.adaptive_avg_pool2d(masks, logits.shape[-2:])
    return F.binary_cross_entropy_with_logits(logits, masks)


class MaskModel(nn.Module):
    """Base for mask models: ``cfg`` holds the Config; override ``forward`` and, if needed, ``loss``."""

    Config: Any = None

    def __init__(self, cfg: Any):
        super().__init__()
        self.cfg = cfg

    def loss(self, outputs: torch.Tensor | Sequence[torch.Tensor], masks: torch.Tensor) -> torch.Tensor:
        return bce_at_scale(final_logits(outputs), masks)

    @classmethod
    def recipe(cls) -> dict[str, Any]:
        """``TrainConfig`` fields of the model's original training recipe (override per model)."""
        return {}

    @property
    def trainable(self) -> bool:
        return any(p.requires_grad for p in self.parameters())
