"""FlowNet-S with a 2-channel mask head (Dosovitskiy et al. 2015, FlowNetSimple; written for scod-bench).

Topology of FlowNetS without batch norm: the two images stacked as 6 channels,
10 convolutions (7x7/2, 5x5/2, 5x5/2, 3x3, 3x3/2, 3x3, 3x3/2, 3x3, 3x3/2, 3x3),
4 deconvolutions (4x4/2) with skip connections, a 3x3 prediction conv at each
of 5 scales (1/64 ... 1/4), LeakyReLU(0.1). The 2 predicted channels are mask
logits instead of flow. Width 1.0: 38.7 M parameters; ``width`` scales every
channel count (0.25: about 2.4 M, the CPU variant).

Documented variant ``flownet-s-small-diff`` (``diff_input``): |obs1 - obs2| stacked as 3 more
input channels (9 in all), the change cue diff-unet sees; FlowNet-S itself reads only the 6.

Normalisation (FlowNetPytorch's): RGB in [0, 1] minus the mean (0.45, 0.432, 0.411).
Loss: BCE with logits at the 5 scales with FlowNet's multi-scale weights
(0.005, 0.01, 0.02, 0.08, 0.32 from finest to coarsest), normalised to sum 1;
the final full-resolution logits are the finest prediction upsampled x4 (bilinear).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from scod_bench.core.errors import ConfigError

from . import register_model
from .base import MaskModel, bce_at_scale

MEAN = (0.45, 0.432, 0.411)
SCALE_WEIGHTS = (0.005, 0.01, 0.02, 0.08, 0.32)  # flow2 (1/4) ... flow6 (1/64)


def _conv(cin: int, cout: int, k: int = 3, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, k, stride, (k - 1) // 2, bias=True), nn.LeakyReLU(0.1, inplace=True))


def _deconv(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.ConvTranspose2d(cin, cout, 4, 2, 1, bias=False), nn.LeakyReLU(0.1, inplace=True))


def _predict(cin: int) -> nn.Conv2d:
    return nn.Conv2d(cin, 2, 3, 1, 1, bias=False)


def _up(out: int = 2) -> nn.ConvTranspose2d:
    return nn.ConvTranspose2d(out, out, 4, 2, 1, bias=False)


@register_model("flownet-s")
@register_model("flownet-s-small", preset={"width": 0.25})
@register_model("flownet-s-small-diff", preset={"width": 0.25, "diff_input": True})
class FlowNetSMask(MaskModel):
    """FlowNet-S mask predictor: obs B x 3 x H x W in [0, 1] (H, W divisible by 64) -> list of 6 logit maps
    (1/64, 1/32, 1/16, 1/8, 1/4 and full resolution; the last is B x 2 x H x W)."""

    @dataclass
    class Config:
        width: float = 1.0
        """Channel multiplier (1.0 = the original 38.7 M parameters)."""
        scale_weights: tuple[float, ...] = SCALE_WEIGHTS
        """BCE weight of each prediction scale, finest (1/4) to coarsest (1/64); default FlowNet's."""
        full_res_weight: float = 0.0
        """Extra BCE weight on the full-resolution output (0 in FlowNet; an ablation knob)."""
        diff_input: bool = False
        """Also feed |obs1 - obs2| (3 more input channels): the documented variant, off in FlowNet-S."""

    def __init__(self, cfg: "FlowNetSMask.Config"):
        super().__init__(cfg)
        if len(cfg.scale_weights) != 5 or min(cfg.scale_weights) < 0 or cfg.full_res_weight < 0:
            raise ConfigError(f"scale_weights needs 5 non-negative values (1/4 ... 1/64), got {cfg.scale_weights}; "
                              f"full_res_weight must be >= 0")
        c = lambda n: max(2, int(round(n * cfg.width)))  # noqa: E731
        self.conv1 = _conv(9 if cfg.diff_input else 6, c(64), 7, 2)
        self.conv2 = _conv(c(64), c(128), 5, 2)
        self.conv3 = _conv(c(128), c(256), 5, 2)
        self.conv3_1 = _conv(c(256), c(256))
        self.conv4 = _conv(c(256), c(512), stride=2)
        self.conv4_1 = _conv(c(512), c(512))
        self.conv5 = _conv(c(512), c(512), stride=2)
        self.conv5_1 = _conv(c(512), c(512))
        self.conv6 = _conv(c(512), c(1024), stride=2)
        self.conv6_1 = _conv(c(1024), c(1024))
        self.deconv5 = _deconv(c(1024), c(512))
        self.deconv4 = _deconv(c(512) * 2 + 2, c(256))
        self.deconv3 = _deconv(c(512) + c(256) + 2, c(128))
        self.deconv2 = _deconv(c(256) + c(128) + 2, c(64))
        self.predict6 = _predict(c(1024))
        self.predict5 = _predict(c(512) * 2 + 2)
        self.predict4 = _predict(c(512) + c(256) + 2)
        self.predict3 = _predict(c(256) + c(128) + 2)
        self.predict2 = _predict(c(128) + c(64) + 2)
        self.up6, self.up5, self.up4, self.up3 = _up(), _up(), _up(), _up()
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1), persistent=False)
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
                nn.init.kaiming_normal_(m.weight, 0.1)
                if m.bias is not None:
                    nn.init.zeros_(m.bias)

    def forward(self, obs1: torch.Tensor, obs2: torch.Tensor) -> list[torch.Tensor]:
        h, w = obs1.shape[-2:]
        if h % 64 or w % 64:
            raise ValueError(f"FlowNet-S needs H and W divisible by 64, got {h}x{w}")
        x = torch.cat([obs1 - self.mean, obs2 - self.mean], 1)
        if self.cfg.diff_input:
            x = torch.cat([x, (obs1 - obs2).abs()], 1)
        c2 = self.conv2(self.conv1(x))
        c3 = self.conv3_1(self.conv3(c2))
        c4 = self.conv4_1(self.conv4(c3))
        c5 = self.conv5_1(self.conv5(c4))
        c6 = self.conv6_1(self.conv6(c5))
        p6 = self.predict6(c6)
        x5 = torch.cat([c5, self.deconv5(c6), self.up6(p6)], 1)
        p5 = self.predict5(x5)
        x4 = torch.cat([c4, self.deconv4(x5), self.up5(p5)], 1)
        p4 = self.predict4(x4)
        x3 = torch.cat([c3, self.deconv3(x4), self.up4(p4)], 1)
        p3 = self.predict3(x3)
        x2 = torch.cat([c2, self.deconv2(x3), self.up3(p3)], 1)
        p2 = self.predict2(x2)
        full = F.interpolate(p2, size=(h, w), mode="bilinear", align_corners=False)
        return [p6, p5, p4, p3, p2, full]

    def loss(self, outputs: list[torch.Tensor], masks: torch.Tensor) -> torch.Tensor:
        weights = tuple(self.cfg.scale_weights)
        scales = outputs[:5][::-1]  # p2 ... p6, finest first like SCALE_WEIGHTS
        total = sum(w * bce_at_scale(p, masks) for w, p in zip(weights, scales))
        if self.cfg.full_res_weight:
            total = total + self.cfg.full_res_weight * bce_at_scale(outputs[-1], masks)
        return total / (sum(weights) + self.cfg.full_res_weight)

    @classmethod
    def recipe(cls) -> dict:
        """FlowNetPytorch's: Adam(0.9, 0.999), lr 1e-4, weight decay 4e-4 (not on biases), batch 8."""
        return {"optimizer": "adam", "lr": 1e-4, "weight_decay": 4e-4, "batch_size": 8, "scheduler": "multistep",
                "grad_clip": None}
