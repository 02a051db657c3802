"""Training-time augmentation and the small-object loss term of the generalizing recipes (torch, no simulator).

Every transform acts on a batch ``obs1, obs2`` (B x 3 x H x W float32 RGB in [0, 1]) and ``masks``
(B x 2 x H x W float32 {0, 1}, channel 0 for obs1) and keeps the pair consistent: the two images
of an SC-experiment see the same scene under the same light, so a photometric change or a zoom is
drawn once per pair and applied to both (only the sensor noise is drawn per image). Random draws come
from a generator seeded by (seed, step), so a resumed run sees the same augmented batches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class Augment:
    """Which augmentations a recipe uses (the ``TrainConfig`` fields of the same names)."""

    photometric: float = 0.0
    """Strength s in [0, 1]: brightness +/-0.3s, contrast x(1 +/- 0.4s), saturation x(1 +/- 0.6s), hue shift
    +/-0.06s (of a turn), gamma exp(+/-0.4s), Gaussian noise sigma up to 0.02s; 0 disables."""
    hflip: bool = False
    """Mirror the pair and its masks left-right with probability 1/2."""
    swap_order: bool = False
    """Swap (obs1, obs2) and the two mask channels with probability 1/2 (teaches order-swap consistency)."""
    zoom_out: float = 0.0
    """Shrink the pair by a factor drawn in [1 / (1 + zoom_out), 1] (reflect-padded back to H x W), so objects
    appear at the smaller sizes a wider field of view gives; 0 disables."""
    zoom_prob: float = 0.5
    """Probability of a zoom-out per pair."""

    @property
    def active(self) -> bool:
        return self.photometric > 0 or self.hflip or self.swap_order or self.zoom_out > 0

    def __call__(self, obs1: torch.Tensor, obs2: torch.Tensor, masks: torch.Tensor, seed: int, step: int):
        """The augmented (obs1, obs2, masks), same shapes and dtypes; inputs are not modified."""
        if not self.active:
            return obs1, obs2, masks
        g = torch.Generator().manual_seed(_mix(seed, step))
        b = obs1.shape[0]
        if self.swap_order:
            s = torch.rand(b, generator=g) < 0.5
            obs1, obs2 = torch.where(s[:, None, None, None], obs2, obs1), torch.where(s[:, None, None, None], obs1, obs2)
            masks = torch.where(s[:, None, None, None], masks.flip(1), masks)
        if self.hflip:
            f = (torch.rand(b, generator=g) < 0.5)[:, None, None, None]
            obs1, obs2, masks = (torch.where(f, x.flip(-1), x) for x in (obs1, obs2, masks))
        if self.zoom_out > 0:
            obs1, obs2, masks = _zoom_out(obs1, obs2, masks, self.zoom_out, self.zoom_prob, g)
        if self.photometric > 0:
            obs1, obs2 = photometric(obs1, obs2, self.photometric, g)
        return obs1, obs2, masks


def _mix(seed: int, step: int) -> int:
    return (seed * 1_000_003 + step * 7_919 + 0x5C0D) % (2 ** 63 - 1)


def _uniform(g: torch.Generator, b: int, half_width: float) -> torch.Tensor:
    return (torch.rand(b, generator=g) * 2 - 1) * half_width


def photometric(obs1: torch.Tensor, obs2: torch.Tensor, s: float, g: torch.Generator):
    """The same random brightness/contrast/saturation/hue/gamma per pair, independent noise per image."""
    b = obs1.shape[0]
    bright = _uniform(g, b, 0.3 * s)[:, None, None, None]
    contrast = (1 + _uniform(g, b, 0.4 * s))[:, None, None, None]
    sat = (1 + _uniform(g, b, 0.6 * s))[:, None, None, None]
    hue = _uniform(g, b, 0.06 * s)
    gamma = torch.exp(_uniform(g, b, 0.4 * s))[:, None, None, None]
    sigma = (torch.rand(b, generator=g) * 0.02 * s)[:, None, None, None]
    rot = _hue_matrices(hue)

    def apply(x: torch.Tensor) -> torch.Tensor:
        grey = x.mean(1, keepdim=True)
        x = grey + (x - grey) * sat
        x = torch.einsum("bij,bjhw->bihw", rot, x)
        mean = x.mean((1, 2, 3), keepdim=True)
        x = (x - mean) * contrast + mean + bright
        x = x.clamp(0, 1) ** gamma
        noise = torch.randn(x.shape, generator=g) * sigma
        return (x + noise).clamp(0, 1)

    return apply(obs1), apply(obs2)


def _hue_matrices(turns: torch.Tensor) -> torch.Tensor:
    """B x 3 x 3 rotations of RGB about the grey axis by ``turns`` of a full turn."""
    a = turns * 2 * math.pi
    c, s = torch.cos(a), torch.sin(a)
    k = 1 / 3
    r = math.sqrt(k)
    m = torch.empty(len(turns), 3, 3)
    m[:, 0, 0] = c + (1 - c) * k
    m[:, 0, 1] = k * (1 - c) - r * s
    m[:, 0, 2] = k * (1 - c) + r * s
    m[:, 1, 0] = k * (1 - c) + r * s
    m[:, 1, 1] = c + k * (1 - c)
    m[:, 1, 2] = k * (1 - c) - r * s
    m[:, 2, 0] = k * (1 - c) - r * s
    m[:, 2, 1] = k * (1 - c) + r * s
    m[:, 2, 2] = c + k * (1 - c)
    return m


def _zoom_out(obs1, obs2, masks, zoom: float, prob: float, g: torch.Generator):
    b, _, h, w = obs1.shape
    out = [t.clone() for t in (obs1, obs2, masks)]
    do = torch.rand(b, generator=g) < prob
    factors = 1 / (1 + torch.rand(b, generator=g) * zoom)
    for i in torch.nonzero(do).flatten().tolist():
        sh, sw = max(8, round(h * float(factors[i]))), max(8, round(w * float(factors[i])))
        top, left = (h - sh) // 2, (w - sw) // 2
        pad = (left, w - sw - left, top, h - sh - top)
        for k, t in enumerate((obs1, obs2, masks)):
            mode = "nearest" if k == 2 else "area"
            small = F.interpolate(t[i:i + 1], size=(sh, sw), mode=mode)
            out[k][i] = F.pad(small, pad, mode="reflect")[0]
    return out[0], out[1], out[2]


def soft_dice_loss(logits: torch.Tensor, masks: torch.Tensor, smooth: float = 1.0) -> torch.Tensor:
    """Mean over samples and channels of 1 - soft Dice (B x C x H x W logits and {0, 1} targets).

    Unlike per-pixel BCE, every mask weighs the same whatever its area, so a 30-pixel object counts as
    much as a 3,000-pixel one; ``smooth`` keeps empty masks (identical tuples) well defined."""
    p = torch.sigmoid(logits)
    inter = (p * masks).sum((2, 3))
    total = p.sum((2, 3)) + masks.sum((2, 3))
    return (1 - (2 * inter + smooth) / (total + smooth)).mean()


def presence_loss(logits: torch.Tensor, masks: torch.Tensor, topk: int = 4) -> torch.Tensor:
    """Image-level BCE of each mask's ``topk`` largest logits against "this target mask is non-empty".

    ``logits``: B x C x H x W, ``masks``: B x C x H x W in {0, 1}; mean over samples, channels and the k
    logits. It is the evaluator's outcome rule in loss form: a pair is read as *identical* only when its
    masks cover under 3.3 px of a 128^2 image, so on an empty target the k most confident pixels are pushed
    below 0.5 (a 100-px spurious blob costs per-pixel BCE under 1 % of the image, and its soft-Dice
    gradient vanishes as the blob grows), and on a non-empty one they are pushed above it."""
    b, c = logits.shape[:2]
    top = logits.reshape(b, c, -1).topk(topk, dim=2).values
    present = (masks.reshape(b, c, -1).amax(2) > 0.5).to(top.dtype)
    return F.binary_cross_entropy_with_logits(top, present[:, :, None].expand_as(top))
