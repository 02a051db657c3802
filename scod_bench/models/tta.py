"""Test-time views: mask probabilities averaged over flipped and order-swapped inputs (needs torch).

A mask model maps (obs1, obs2) to two B x 2 x H x W logit maps. Two transforms of an SC-experiment
keep its labels known exactly:

* ``flip``: both images mirrored left-right; the masks come back mirrored (flipped back here);
* ``swap``: the images given in the other order; the model's masks then belong to (obs2, obs1)
  and are exchanged back.

``TestTimeViews`` averages the sigmoid probabilities of the identity view and the chosen ones
(1, 2 or 4 forward passes), the usual test-time augmentation. The weights are not touched. A
model with the ``swap`` view is order-symmetric by construction, so its order-swap consistency
is 1 and says nothing: ``predict`` refuses ``--swap`` together with it. A checkpoint carries its
views under ``"tta"`` (``scod-bench calibrate --fit views`` picks them on ``val``); ``predict
--tta`` overrides them.
"""

from __future__ import annotations

from dataclasses import dataclass

from scod_bench.core.errors import ConfigError

VIEW_SETS = ("none", "flip", "swap", "flip+swap")
"""The names ``predict --tta`` and ``calibrate --fit views`` know."""


@dataclass(frozen=True)
class TestTimeViews:
    """Which extra views to average with the identity view."""

    flip: bool = False
    """Also run on both images mirrored left-right (W axis)."""
    swap: bool = False
    """Also run on (obs2, obs1), exchanging the two output masks back."""

    __test__ = False  # a library class, not a pytest test case

    @classmethod
    def parse(cls, name: str) -> TestTimeViews:
        if name not in VIEW_SETS:
            raise ConfigError(f"unknown test-time views {name!r}; use one of {', '.join(VIEW_SETS)}")
        return cls(flip="flip" in name, swap="swap" in name)

    @property
    def name(self) -> str:
        return "+".join(n for n, on in (("flip", self.flip), ("swap", self.swap)) if on) or "none"

    @property
    def pass_names(self) -> tuple[str, ...]:
        """The forward passes (of ``PASSES``) this view set averages."""
        return tuple(k for k, on in zip(PASSES, (True, self.flip, self.swap, self.flip and self.swap)) if on)

    @property
    def passes(self) -> int:
        return len(self.pass_names)


PASSES = ("id", "flip", "swap", "flip+swap")
"""The four forward passes a view set draws on: identity, mirrored, swapped, mirrored and swapped."""


def views_of(model) -> TestTimeViews:
    """The model's test-time views (its ``tta``, set from a checkpoint or ``predict --tta``), else none."""
    return getattr(model, "tta", None) or TestTimeViews()


def view_probabilities(model, a, b, keys=PASSES) -> dict[str, object]:
    """The passes named in ``keys`` as B x 2 x H x W float32 probabilities, each brought back to
    (obs1, obs2) order and frame; ``a``, ``b``: B x 3 x H x W images in [0, 1]."""
    import torch

    from .base import final_logits
    from .device import autocast_for

    def probs(x, y):
        with autocast_for(x.device):
            return torch.sigmoid(final_logits(model(x, y)).float())

    def mirror(t):
        return torch.flip(t, dims=[-1])

    def exchange(t):
        return t[:, [1, 0]]

    run = {"id": lambda: probs(a, b), "flip": lambda: mirror(probs(mirror(a), mirror(b))),
           "swap": lambda: exchange(probs(b, a)), "flip+swap": lambda: exchange(mirror(probs(mirror(b), mirror(a))))}
    return {k: run[k]() for k in keys}


def average(passes: dict[str, object], views: TestTimeViews):
    """Mean of the passes that ``views`` uses (``passes`` as from ``view_probabilities``)."""
    return sum(passes[k] for k in views.pass_names) / views.passes


def probabilities(model, a, b, views: TestTimeViews | None = None):
    """B x 2 x H x W float32 mask probabilities of ``model`` on (a, b) (B x 3 x H x W images in
    [0, 1]), averaged over ``views`` (default: the model's ``tta``, else the identity view alone)."""
    views = views or views_of(model)
    return average(view_probabilities(model, a, b, views.pass_names), views)
