"""diff-unet: a small difference-aware U-Net, the simplest learned model that sees the change directly.

For an ordered pair (x, y) the network reads 9 channels — x, y and |x - y| (RGB in [0, 1], the first six
mapped to [-1, 1]) — and predicts one logit map: where x differs. The same weights give both masks,
mask1 = net(obs1, obs2) and mask2 = net(obs2, obs1), so swapping the inputs swaps the outputs exactly
(order-swap consistency 1 by construction). Encoder: ``depth`` levels of two 3x3 conv + GroupNorm + ReLU,
widths ``width`` x (1, 2, 4, ...), 2x2 max-pooling between them; decoder: bilinear upsampling, skip
concatenation, two 3x3 convs per level; a 1x1 head. H and W must be divisible by 2^(depth - 1).

Documented variant ``diff-unet-small-outcome`` (``outcome_head``): the pair is also called as a whole.
The deepest features of both orders are average- and max-pooled, summed over the two orders (so the call
does not depend on the order) and read by a two-layer MLP into outcome probabilities (p_identical,
p_different, p_moved) (``core.tuples.OUTCOMES`` order). The masks it outputs are then
p = p_different + p_moved * sigmoid(m), m the per-pixel map: all ones for *different*, all zeros for
*identical*, the map for *moved* — the labeller's own convention, so the evaluator's coverage rule reads
the call back from the masks. Loss: BCE on p plus cross-entropy on the outcome the target masks encode
(all ones -> different, all zeros -> identical, else moved), weight ``outcome_weight``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from scod_bench.core.errors import ConfigError
from scod_bench.core.tuples import DIFFERENT, IDENTICAL, MOVED, OUTCOMES

from . import register_model
from .base import MaskModel

EPS = 1e-6
"""Mask probabilities are clamped to [EPS, 1 - EPS] before the logit (finite logits and losses); the outcome
head's composition runs in float32 under any autocast, as 1 - EPS rounds to 1 in bfloat16."""


def outcome_of_masks(masks: torch.Tensor) -> torch.Tensor:
    """B int64 outcome indices of B x 2 x H x W {0, 1} target masks: different if all ones, identical if
    all zeros, else moved (the labeller's convention)."""
    flat = masks.flatten(1)
    out = torch.full((masks.shape[0],), MOVED, dtype=torch.long, device=masks.device)
    out[flat.amax(1) < 0.5] = IDENTICAL
    out[flat.amin(1) > 0.5] = DIFFERENT
    return out


def _block(cin: int, cout: int, groups: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.GroupNorm(min(groups, cout), cout), nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False), nn.GroupNorm(min(groups, cout), cout), nn.ReLU(inplace=True))


@register_model("diff-unet")
@register_model("diff-unet-small", preset={"width": 16})
@register_model("diff-unet-small-outcome", preset={"width": 16, "outcome_head": True})
class DiffUNet(MaskModel):
    """obs B x 3 x H x W in [0, 1] -> B x 2 x H x W mask logits (channel 0 for obs1, 1 for obs2); with
    ``outcome_head`` a list [B x 3 outcome logits, B x 2 x H x W composed mask logits]."""

    @dataclass
    class Config:
        width: int = 32
        """Channels of the first level (doubled at every level below)."""
        depth: int = 4
        """Resolution levels, including the full-resolution one."""
        groups: int = 8
        """GroupNorm groups."""
        outcome_head: bool = False
        """Call the pair's outcome with a pooled-feature head and compose the masks from it (module doc)."""
        outcome_weight: float = 1.0
        """Weight of the outcome cross-entropy in the loss (with ``outcome_head``)."""
        outcome_masks: str = "soft"
        """How inference composes the masks from the call: "soft" (p_different + p_moved * sigmoid(m), as in
        training) or "hard" (the most probable outcome decides: all ones, all zeros, or sigmoid(m) itself)."""

    def __init__(self, cfg: "DiffUNet.Config"):
        super().__init__(cfg)
        if cfg.depth < 2 or cfg.width < 4 or cfg.outcome_weight < 0 or cfg.outcome_masks not in ("soft", "hard"):
            raise ConfigError("diff-unet needs depth >= 2, width >= 4, outcome_weight >= 0 and outcome_masks "
                              f"'soft' or 'hard' (got {cfg.outcome_masks!r})")
        widths = [cfg.width * 2 ** i for i in range(cfg.depth)]
        self.down = nn.ModuleList([_block(9, widths[0], cfg.groups)] +
                                  [_block(widths[i - 1], widths[i], cfg.groups) for i in range(1, cfg.depth)])
        self.up = nn.ModuleList([_block(widths[i + 1] + widths[i], widths[i], cfg.groups)
                                 for i in reversed(range(cfg.depth - 1))])
        self.head = nn.Conv2d(widths[0], 1, 1)
        self.outcome = (nn.Sequential(nn.Linear(2 * widths[-1], 64), nn.ReLU(inplace=True),
                                      nn.Linear(64, len(OUTCOMES))) if cfg.outcome_head else None)

    def _features(self, x: torch.Tensor, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B x 1 x H x W logits of where ``x`` differs from ``y``, B x C x h x w deepest features)."""
        # channels-last: oneDNN's convolutions and GroupNorm are faster in it on the CPU (bench/bench_train.py)
        h = torch.cat([x * 2 - 1, y * 2 - 1, (x - y).abs()], 1).contiguous(memory_format=torch.channels_last)
        skips = []
        for i, block in enumerate(self.down):
            if i:
                h = F.max_pool2d(h, 2)
            h = block(h)
            skips.append(h)
        for block, skip in zip(self.up, reversed(skips[:-1])):
            h = F.interpolate(h, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            h = block(torch.cat([h, skip], 1))
        return self.head(h), skips[-1]

    def one_way(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """B x 1 x H x W logits of where ``x`` differs from ``y``."""
        return self._features(x, y)[0]

    def forward(self, obs1: torch.Tensor, obs2: torch.Tensor) -> torch.Tensor | list[torch.Tensor]:
        side = 2 ** (self.cfg.depth - 1)
        if obs1.shape[-1] % side or obs1.shape[-2] % side:
            raise ConfigError(f"diff-unet with depth {self.cfg.depth} needs H and W divisible by {side}")
        b = obs1.shape[0]
        both, deep = self._features(torch.cat([obs1, obs2]), torch.cat([obs2, obs1]))  # one pass, both orders
        maps = torch.cat([both[:b], both[b:]], 1)
        if self.outcome is None:
            return maps
        pooled = torch.cat([deep.mean((2, 3)), deep.amax((2, 3))], 1)
        call = self.outcome(pooled[:b] + pooled[b:])  # B x 3, the same for either order
        with torch.autocast(maps.device.type, enabled=False):  # 1 - EPS is 1 in bfloat16: logit(1) = inf
            call, maps = call.float(), maps.float()
            if self.cfg.outcome_masks == "hard" and not self.training:
                return [call, self._hard_masks(call, maps)]
            p = call.softmax(1)
            masks = p[:, DIFFERENT, None, None, None] + p[:, MOVED, None, None, None] * torch.sigmoid(maps)
            return [call, torch.logit(masks.clamp(EPS, 1 - EPS))]

    @staticmethod
    def _hard_masks(call: torch.Tensor, maps: torch.Tensor) -> torch.Tensor:
        """B x 2 x H x W logits: the map where the call is *moved*, else saturated ones or zeros."""
        sure = torch.logit(torch.tensor(1 - EPS, dtype=maps.dtype, device=maps.device))
        pick = call.argmax(1)[:, None, None, None].expand_as(maps)
        return torch.where(pick == MOVED, maps, torch.where(pick == DIFFERENT, sure, -sure))

    def loss(self, outputs: torch.Tensor | list[torch.Tensor], masks: torch.Tensor) -> torch.Tensor:
        if self.outcome is None:
            return super().loss(outputs, masks)
        call, logits = outputs
        return (F.binary_cross_entropy_with_logits(logits, masks)
                + self.cfg.outcome_weight * F.cross_entropy(call, outcome_of_masks(masks)))

    @classmethod
    def recipe(cls) -> dict:
        """AdamW lr 1e-3, weight decay 1e-4, OneCycle (linear, 5 % warm-up), clip 1, batch 8; plus soft Dice
        (weight 1) for the small objects a third of the moved tuples hold."""
        return {"optimizer": "adamw", "lr": 1e-3, "weight_decay": 1e-4, "batch_size": 8, "scheduler": "onecycle",
                "grad_clip": 1.0, "dice_weight": 1.0}
