"""A light full-resolution refinement of mask logits (torch, no simulator).

A mask head that lives on a coarse grid (RAFT-mask's 1/8 grid: 16 x 16 cells at 128²) cannot draw an
object of 1 % of the image (about 13 x 13 px, under two cells) however well it has found it. ``MaskRefiner``
reads the upsampled logits' probabilities together with the full-resolution evidence, obs1, obs2 and
|obs1 - obs2| (B x 11 x H x W in all), through four 3 x 3 convolutions with dilations 1, 2, 4, 1 (a 17-px
receptive field), and adds the result to the logits. Its last convolution starts at zero, so a refined
model starts as the model it refines (an ``--init`` from that model's checkpoint predicts as it did).
"""

from __future__ import annotations

import torch
from torch import nn


class MaskRefiner(nn.Module):
    """(logits B x 2 x H x W, obs1, obs2 B x 3 x H x W in [0, 1]) -> refined logits B x 2 x H x W."""

    def __init__(self, width: int):
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(11, width, 3, padding=1), nn.ReLU(inplace=True),
            nn.Conv2d(width, width, 3, padding=2, dilation=2), nn.ReLU(inplace=True),
            nn.Conv2d(width, width, 3, padding=4, dilation=4), nn.ReLU(inplace=True),
            nn.Conv2d(width, 2, 3, padding=1))
        nn.init.zeros_(self.net[-1].weight)
        nn.init.zeros_(self.net[-1].bias)

    def forward(self, logits: torch.Tensor, obs1: torch.Tensor, obs2: torch.Tensor) -> torch.Tensor:
        evidence = torch.cat([torch.sigmoid(logits), 2 * obs1 - 1, 2 * obs2 - 1, (obs1 - obs2).abs()], 1)
        return logits + self.net(evidence.to(logits.dtype))
