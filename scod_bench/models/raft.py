"""RAFT with the two mask logits as its recurrent state (Teed & Deng 2020; written for scod-bench).

Parts, as in RAFT: a feature encoder (instance norm) for both images and a
context encoder (batch norm / none) for obs1, at 1/8 resolution; an all-pairs
correlation volume with a 4-level average-pooled pyramid; a convolutional GRU
update block; upsampling to full resolution (convex 3x3 combination learnt per
pixel in the full model, bilinear in the small one). Two changes make it a
mask predictor: the recurrent estimate is the 2-channel mask logit map (not
flow), and the correlation is looked up at the *fixed* identity coordinates
(radius r around each pixel, every level), so it is computed once per pair.

Full (the paper's): 256-d features, hidden 128 + context 128, radius 4,
SepConvGRU, convex upsampling (about 5.3 M parameters). Small: 128-d
features, hidden 96 + context 64, radius 3, ConvGRU, bilinear (about 1 M).
Normalisation: RGB in [0, 1] mapped to [-1, 1]. Loss: BCE with logits of every
iteration's full-resolution output, weighted gamma^(N - i - 1), gamma = 0.8.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from . import register_model
from .base import MaskModel, bce_at_scale
from .refine import MaskRefiner


def _norm(kind: str, c: int, groups: int = 8) -> nn.Module:
    if kind == "instance":
        return nn.InstanceNorm2d(c)
    if kind == "batch":
        return nn.BatchNorm2d(c)
    if kind == "group":
        return nn.GroupNorm(groups, c)
    return nn.Identity()


class ResidualBlock(nn.Module):
    def __init__(self, cin: int, cout: int, norm: str, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1)
        self.n1, self.n2 = _norm(norm, cout), _norm(norm, cout)
        self.down = None if stride == 1 else nn.Sequential(nn.Conv2d(cin, cout, 1, stride), _norm(norm, cout))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.n1(self.conv1(x)))
        y = F.relu(self.n2(self.conv2(y)))
        return F.relu((x if self.down is None else self.down(x)) + y)


class BottleneckBlock(nn.Module):
    def __init__(self, cin: int, cout: int, norm: str, stride: int = 1):
        super().__init__()
        mid = cout // 4
        self.conv1 = nn.Conv2d(cin, mid, 1)
        self.conv2 = nn.Conv2d(mid, mid, 3, stride, 1)
        self.conv3 = nn.Conv2d(mid, cout, 1)
        self.n1, self.n2, self.n3 = _norm(norm, mid), _norm(norm, mid), _norm(norm, cout)
        self.down = None if stride == 1 else nn.Sequential(nn.Conv2d(cin, cout, 1, stride), _norm(norm, cout))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.n1(self.conv1(x)))
        y = F.relu(self.n2(self.conv2(y)))
        y = F.relu(self.n3(self.conv3(y)))
        return F.relu((x if self.down is None else self.down(x)) + y)


class Encoder(nn.Module):
    """Image -> features at 1/8 resolution: 7x7/2 stem, three stages (strides 1, 2, 2), 1x1 projection."""

    def __init__(self, out_dim: int, norm: str, small: bool, in_channels: int = 3):
        super().__init__()
        block = BottleneckBlock if small else ResidualBlock
        widths = (32, 64, 96) if small else (64, 96, 128)
        self.stem = nn.Sequential(nn.Conv2d(in_channels, widths[0], 7, 2, 3), _norm(norm, widths[0]), nn.ReLU(inplace=True))
        layers, cin = [], widths[0]
        for w, stride in zip(widths, (1, 2, 2)):
            layers += [block(cin, w, norm, stride), block(w, w, norm, 1)]
            cin = w
        self.layers = nn.Sequential(*layers)
        self.proj = nn.Conv2d(cin, out_dim, 1)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(self.layers(self.stem(x)))


class FixedCorrelation(nn.Module):
    """All-pairs correlation of two B x D x h x w feature maps, looked up at the identity coordinates:
    -> B x (levels * (2r+1)^2) x h x w, channels ordered (level, dy, dx).

    Level l average-pools the correlation volume l times (2x2, stride 2) and samples it bilinearly
    (zeros outside) at (y / 2^l + dy, x / 2^l + dx), dy, dx in [-r, r]. Pooling and bilinear sampling
    at fixed points are both linear and separable in y and x, so each level is two small matrix
    products, ``A_l[y, dy, u]`` over the volume's rows and ``A_l[x, dx, v]`` over its columns
    (``lookup_matrix``); the result equals ``grid_sample`` of the pooled volume (``reference``) up to
    float rounding, at a fraction of its cost and that of its backward pass.
    """

    def __init__(self, levels: int = 4, radius: int = 4):
        super().__init__()
        self.levels, self.radius = levels, radius

    def lookup_matrix(self, n: int, level: int, device=None) -> torch.Tensor:
        """n x (2r+1) x n float32: row i, offset k -> weights over the n full-resolution cells of one axis
        (pooling ``level`` times, then linear interpolation at i / 2^level + k - r, zero outside)."""
        pool = torch.eye(n, dtype=torch.float64)
        for _ in range(level):  # avg_pool2d(2, 2) along one axis: floor(m / 2) outputs
            m = pool.shape[0] // 2
            pool = 0.5 * (pool[0:2 * m:2] + pool[1:2 * m:2])
        cells = pool.shape[0]
        pos = (torch.arange(n, dtype=torch.float64)[:, None] / 2 ** level
               + torch.arange(-self.radius, self.radius + 1, dtype=torch.float64)[None, :])
        hat = (1 - (pos[..., None] - torch.arange(cells, dtype=torch.float64)).abs()).clamp_min(0)
        return (hat @ pool).to(device=device, dtype=torch.float32)

    def forward(self, f1: torch.Tensor, f2: torch.Tensor) -> torch.Tensor:
        b, d, h, w = f1.shape
        corr = torch.einsum("bdi,bdj->bij", f1.flatten(2), f2.flatten(2)) / d ** 0.5
        corr = corr.float().reshape(b, h, w, h, w)  # (query y, x; target u, v)
        out = []
        for level in range(self.levels):
            ay, ax = self.lookup_matrix(h, level, f1.device), self.lookup_matrix(w, level, f1.device)
            rows = torch.einsum("byxuv,yku->byxkv", corr, ay)
            out.append(torch.einsum("byxkv,xlv->bklyx", rows, ax).reshape(b, -1, h, w))
        return torch.cat(out, 1).to(f1.dtype)

    def reference(self, f1: torch.Tensor, f2: torch.Tensor) -> torch.Tensor:
        """The same lookup by ``grid_sample`` on an explicitly pooled pyramid (RAFT's formulation; slow)."""
        b, d, h, w = f1.shape
        corr = torch.einsum("bdi,bdj->bij", f1.flatten(2), f2.flatten(2)) / d ** 0.5
        corr = corr.reshape(b * h * w, 1, h, w)
        ys, xs = torch.meshgrid(torch.arange(h, device=f1.device, dtype=f1.dtype),
                                torch.arange(w, device=f1.device, dtype=f1.dtype), indexing="ij")
        r = torch.arange(-self.radius, self.radius + 1, device=f1.device, dtype=f1.dtype)
        dy, dx = torch.meshgrid(r, r, indexing="ij")
        out = []
        for level in range(self.levels):
            lh, lw = corr.shape[-2:]
            cx = xs.reshape(-1, 1, 1) / 2 ** level + dx  # (h*w, 2r+1, 2r+1), pixel units of this level
            cy = ys.reshape(-1, 1, 1) / 2 ** level + dy
            grid = torch.stack([2 * cx / max(lw - 1, 1) - 1, 2 * cy / max(lh - 1, 1) - 1], -1)
            grid = grid.repeat(b, 1, 1, 1)
            sampled = F.grid_sample(corr, grid, mode="bilinear", padding_mode="zeros", align_corners=True)
            out.append(sampled.reshape(b, h, w, -1).permute(0, 3, 1, 2))
            if level + 1 < self.levels:
                corr = F.avg_pool2d(corr, 2, stride=2)
        return torch.cat(out, 1).contiguous()


class ConvGRU(nn.Module):
    def __init__(self, hidden: int, inp: int, kernel: tuple[int, int] = (3, 3)):
        super().__init__()
        pad = (kernel[0] // 2, kernel[1] // 2)
        self.convz = nn.Conv2d(hidden + inp, hidden, kernel, padding=pad)
        self.convr = nn.Conv2d(hidden + inp, hidden, kernel, padding=pad)
        self.convq = nn.Conv2d(hidden + inp, hidden, kernel, padding=pad)

    def forward(self, h: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        hx = torch.cat([h, x], 1)
        z, r = torch.sigmoid(self.convz(hx)), torch.sigmoid(self.convr(hx))
        q = torch.tanh(self.convq(torch.cat([r * h, x], 1)))
        return (1 - z) * h + z * q

    def prepare(self, static: torch.Tensor) -> "GRUPlan":
        """The loop-invariant part of ``forward(h, cat([static, dynamic]))``: the three gate convolutions
        are linear in their input channels (zero padding included), so the ``static`` channels' share
        (with the biases) is computed once, and z and r become one convolution over (h, dynamic)."""
        hid, cs = self.convz.out_channels, static.shape[1]
        w = torch.cat([self.convz.weight, self.convr.weight, self.convq.weight], 0)
        bias = torch.cat([self.convz.bias, self.convr.bias, self.convq.bias], 0)
        pre = F.conv2d(static, w[:, hid:hid + cs], bias, padding=self.convz.padding)
        dyn = torch.cat([w[:, :hid], w[:, hid + cs:]], 1)  # weights over (h, dynamic)
        return GRUPlan(pre[:, :2 * hid], pre[:, 2 * hid:], dyn[:2 * hid], dyn[2 * hid:], self.convz.padding)

    @staticmethod
    def step(h: torch.Tensor, dynamic: torch.Tensor, plan: "GRUPlan") -> torch.Tensor:
        """``forward(h, cat([static, dynamic]))`` for the ``static`` that ``plan`` was prepared with."""
        zr = torch.sigmoid(F.conv2d(torch.cat([h, dynamic], 1), plan.w_zr, padding=plan.padding) + plan.zr)
        z, r = zr.chunk(2, 1)
        q = torch.tanh(F.conv2d(torch.cat([r * h, dynamic], 1), plan.w_q, padding=plan.padding) + plan.q)
        return h + z * (q - h)


@dataclass
class GRUPlan:
    """A ``ConvGRU``'s loop-invariant terms: static-input shares of the z|r and q gates (with biases),
    B x 2h x H x W and B x h x H x W, and the gate weights over (hidden, dynamic input)."""

    zr: torch.Tensor
    q: torch.Tensor
    w_zr: torch.Tensor
    w_q: torch.Tensor
    padding: tuple[int, int]


class SepConvGRU(nn.Module):
    """A 1x5 GRU followed by a 5x1 GRU (RAFT's full update block)."""

    def __init__(self, hidden: int, inp: int):
        super().__init__()
        self.horizontal = ConvGRU(hidden, inp, (1, 5))
        self.vertical = ConvGRU(hidden, inp, (5, 1))

    def forward(self, h: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        return self.vertical(self.horizontal(h, x), x)

    def prepare(self, static: torch.Tensor) -> tuple[GRUPlan, GRUPlan]:
        return self.horizontal.prepare(static), self.vertical.prepare(static)

    @staticmethod
    def step(h: torch.Tensor, dynamic: torch.Tensor, plan: tuple[GRUPlan, GRUPlan]) -> torch.Tensor:
        return ConvGRU.step(ConvGRU.step(h, dynamic, plan[0]), dynamic, plan[1])


class MotionEncoder(nn.Module):
    """Correlation features + current mask logits -> motion features (RAFT's, with 2 mask channels for flow)."""

    def __init__(self, corr_planes: int, small: bool):
        super().__init__()
        if small:
            self.convc = nn.Sequential(nn.Conv2d(corr_planes, 96, 1), nn.ReLU(inplace=True))
            cc, f1, f2, out = 96, 64, 32, 80
        else:
            self.convc = nn.Sequential(nn.Conv2d(corr_planes, 256, 1), nn.ReLU(inplace=True),
                                       nn.Conv2d(256, 192, 3, padding=1), nn.ReLU(inplace=True))
            cc, f1, f2, out = 192, 128, 64, 126
        self.convm = nn.Sequential(nn.Conv2d(2, f1, 7, padding=3), nn.ReLU(inplace=True),
                                   nn.Conv2d(f1, f2, 3, padding=1), nn.ReLU(inplace=True))
        self.conv = nn.Sequential(nn.Conv2d(cc + f2, out, 3, padding=1), nn.ReLU(inplace=True))
        self.out_dim = out + 2

    def forward(self, corr: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.conv(torch.cat([self.convc(corr), self.convm(mask)], 1)), mask], 1)

    def prepare(self, corr: torch.Tensor) -> torch.Tensor:
        """The correlation's share of ``conv``'s pre-activation (bias included): the lookup is at fixed
        coordinates, so ``convc(corr)`` is the same at every iteration."""
        conv = self.conv[0]
        c = self.convc(corr)
        return F.conv2d(c, conv.weight[:, :c.shape[1]], conv.bias, padding=conv.padding)

    def step(self, corr_share: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """``forward(corr, mask)`` given ``prepare(corr)``."""
        conv = self.conv[0]
        m = self.convm(mask)
        y = corr_share + F.conv2d(m, conv.weight[:, conv.in_channels - m.shape[1]:], padding=conv.padding)
        return torch.cat([F.relu(y), mask], 1)


class UpdateBlock(nn.Module):
    """GRU step: (hidden, context, corr, mask) -> (hidden, mask delta, upsampling weights or None)."""

    def __init__(self, corr_planes: int, hidden: int, context: int, small: bool):
        super().__init__()
        self.motion = MotionEncoder(corr_planes, small)
        self.gru = (ConvGRU if small else SepConvGRU)(hidden, self.motion.out_dim + context)
        head = 128 if small else 256
        self.head = nn.Sequential(nn.Conv2d(hidden, head, 3, padding=1), nn.ReLU(inplace=True),
                                  nn.Conv2d(head, 2, 3, padding=1))
        self.upmask = None if small else nn.Sequential(nn.Conv2d(hidden, 256, 3, padding=1), nn.ReLU(inplace=True),
                                                       nn.Conv2d(256, 64 * 9, 1))

    def forward(self, h, ctx, corr, mask):
        """One step as RAFT writes it (the reference for ``prepare`` + ``step``)."""
        h = self.gru(h, torch.cat([ctx, self.motion(corr, mask)], 1))
        up = None if self.upmask is None else 0.25 * self.upmask(h)
        return h, self.head(h), up

    def prepare(self, ctx: torch.Tensor, corr: torch.Tensor):
        """What every iteration shares: the correlation's and the context's shares of the motion and
        gate convolutions (``MotionEncoder.prepare``, ``ConvGRU.prepare``)."""
        return self.motion.prepare(corr), self.gru.prepare(ctx)

    def step(self, h, plan, mask):
        """``forward(h, ctx, corr, mask)`` for the ``ctx`` and ``corr`` that ``plan`` was prepared with:
        the same function, about a quarter fewer multiply-adds per iteration."""
        corr_share, gru_plan = plan
        h = self.gru.step(h, self.motion.step(corr_share, mask), gru_plan)
        up = None if self.upmask is None else 0.25 * self.upmask(h)
        return h, self.head(h), up


def _nhwc(x: torch.Tensor) -> torch.Tensor:
    return x.contiguous(memory_format=torch.channels_last)


def convex_upsample(x: torch.Tensor, weights: torch.Tensor, factor: int = 8) -> torch.Tensor:
    """B x C x h x w -> B x C x 8h x 8w: each output pixel a softmax-weighted 3x3 neighbourhood of its cell."""
    b, c, h, w = x.shape
    wts = torch.softmax(weights.view(b, 1, 9, factor, factor, h, w), dim=2)
    patches = F.unfold(x, 3, padding=1).view(b, c, 9, 1, 1, h, w)
    up = (wts * patches).sum(2)  # b, c, f, f, h, w
    return up.permute(0, 1, 4, 2, 5, 3).reshape(b, c, factor * h, factor * w)


@register_model("raft")
@register_model("raft-small", preset={"small": True})
@register_model("raft-small-diff", preset={"small": True, "diff_context": True})
@register_model("raft-small-diff-refine", preset={"small": True, "diff_context": True, "refine_width": 24})
class RAFTMask(MaskModel):
    """RAFT-mask: obs B x 3 x H x W in [0, 1] (H, W divisible by 8, >= 128 for 4 levels) -> list of
    ``iters`` full-resolution B x 2 x H x W logit maps (the last is the prediction), one more with
    ``refine_width`` (the last map refined at full resolution, ``refine.MaskRefiner``)."""

    @dataclass
    class Config:
        small: bool = False
        """RAFT-small widths (about 1 M parameters) instead of the full model (about 5.3 M)."""
        iters: int = 12
        """GRU iterations (training and inference)."""
        gamma: float = 0.8
        """Loss weight decay over iterations: weight gamma^(iters - i - 1)."""
        corr_levels: int = 4
        corr_radius: int | None = None
        """Lookup radius (default 3 small, 4 full)."""
        diff_context: bool = False
        """A variant, not the paper's: the context encoder reads (obs1, obs2, |obs1 - obs2|) instead of obs1
        alone, giving the GRU the change cue diff-unet sees directly."""
        refine_width: int = 0
        """A variant, not the paper's: channels of a full-resolution refinement of the last iteration's logits
        (``refine.MaskRefiner``: upsampled probabilities + obs1, obs2, |obs1 - obs2| at 128², a 17-px receptive
        field), for objects under two cells of the 1/8 grid; 0: none."""

    def __init__(self, cfg: "RAFTMask.Config"):
        super().__init__(cfg)
        small = cfg.small
        self.hidden, self.context = (96, 64) if small else (128, 128)
        radius = cfg.corr_radius if cfg.corr_radius is not None else (3 if small else 4)
        self.fnet = Encoder(128 if small else 256, "instance", small)
        self.cnet = Encoder(self.hidden + self.context, "none" if small else "batch", small,
                            in_channels=9 if cfg.diff_context else 3)
        self.corr = FixedCorrelation(cfg.corr_levels, radius)
        self.update = UpdateBlock(cfg.corr_levels * (2 * radius + 1) ** 2, self.hidden, self.context, small)
        self.refine = MaskRefiner(cfg.refine_width) if cfg.refine_width else None

    def forward(self, obs1: torch.Tensor, obs2: torch.Tensor) -> list[torch.Tensor]:
        h, w = obs1.shape[-2:]
        if h % 8 or w % 8 or min(h, w) < 8 * 2 ** (self.cfg.corr_levels - 1):
            raise ValueError(f"RAFT needs H, W divisible by 8 and >= {8 * 2 ** (self.cfg.corr_levels - 1)}, "
                             f"got {h}x{w}")
        x1, x2 = 2 * obs1 - 1, 2 * obs2 - 1
        f = self.fnet(torch.cat([x1, x2], 0))
        f1, f2 = f.chunk(2, 0)
        corr = self.corr(f1, f2)
        context_in = torch.cat([x1, x2, (obs1 - obs2).abs()], 1) if self.cfg.diff_context else x1
        net, ctx = torch.split(self.cnet(context_in), [self.hidden, self.context], 1)
        # the recurrent loop in channels-last (NHWC): oneDNN's native layout, no reorder per convolution
        net, ctx, corr = (_nhwc(t) for t in (torch.tanh(net), torch.relu(ctx), corr))
        mask = _nhwc(torch.zeros(obs1.shape[0], 2, h // 8, w // 8, device=obs1.device, dtype=obs1.dtype))
        outputs = []
        plan = self.update.prepare(ctx, corr)
        for _ in range(self.cfg.iters):
            net, delta, up = self.update.step(net, plan, mask)
            mask = mask + delta
            outputs.append(F.interpolate(mask, size=(h, w), mode="bilinear", align_corners=True) if up is None
                           else convex_upsample(mask, up))
        if self.refine is not None:
            outputs.append(self.refine(outputs[-1].contiguous(), obs1, obs2))
        return outputs

    def loss(self, outputs: list[torch.Tensor], masks: torch.Tensor) -> torch.Tensor:
        n = len(outputs)
        weights = [self.cfg.gamma ** (n - i - 1) for i in range(n)]
        return sum(wt * bce_at_scale(o, masks) for wt, o in zip(weights, outputs)) / sum(weights)

    @classmethod
    def recipe(cls) -> dict:
        """RAFT's: AdamW lr 4e-4, weight decay 1e-4, eps 1e-8, OneCycle (linear, 5 % warm-up), clip 1, batch 10."""
        return {"optimizer": "adamw", "lr": 4e-4, "weight_decay": 1e-4, "eps": 1e-8, "batch_size": 10,
                "scheduler": "onecycle", "grad_clip": 1.0}
