"""COCO compressed RLE for binary masks, as JSON-ready dicts (no simulator, no torch).

A mask is an ``H x W`` array (bool or uint8, 1 = foreground). Its RLE is
``{"size": [H, W], "counts": str}``: pycocotools' compressed counts (column-major
runs, starting with a run of zeros), decoded to ASCII text so it fits in JSON.
Readers also accept COCO's uncompressed form, ``"counts": [int, ...]`` (the same
runs as plain non-negative integers), as pycocotools does.

``counts`` strings from outside are validated here *before* pycocotools sees them:
its C decoder does no bounds checks, so a malformed string could write past the
mask buffer instead of raising.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pycocotools import mask as _coco

from scod_bench.core.errors import ScodError


class RLEError(ScodError):
    """An RLE object that is not a valid COCO compressed RLE of the expected size."""


def encode(mask: np.ndarray) -> dict[str, Any]:
    """``H x W`` binary mask -> ``{"size": [H, W], "counts": str}``."""
    if mask.ndim != 2:
        raise RLEError(f"a mask must be 2-D (H x W), got shape {mask.shape}")
    rle = _coco.encode(np.asfortranarray(mask.astype(np.uint8) != 0, dtype=np.uint8))
    return {"size": [int(rle["size"][0]), int(rle["size"][1])], "counts": rle["counts"].decode("ascii")}


def parse_counts(counts: str) -> list[int]:
    """Run lengths of a compressed ``counts`` string (mirrors pycocotools' ``rleFrString``).

    Raises ``RLEError`` on characters outside the alphabet, a truncated final
    number or a negative run length.
    """
    runs: list[int] = []
    p, n = 0, len(counts)
    while p < n:
        x, k, more = 0, 0, True
        while more:
            if p >= n:
                raise RLEError("counts string ends in the middle of a number (truncated)")
            c = ord(counts[p]) - 48
            if c < 0 or c > 63:
                raise RLEError(f"counts has a character {counts[p]!r} outside the COCO RLE alphabet ('0'..'o')")
            x |= (c & 0x1F) << (5 * k)
            more = bool(c & 0x20)
            p += 1
            k += 1
            if not more and (c & 0x10):
                x |= -1 << (5 * k)
        if len(runs) > 2:
            x += runs[-2]
        if x < 0:
            raise RLEError(f"counts decodes to a negative run length ({x}) at run {len(runs)}")
        runs.append(x)
    return runs


def validate(obj: Any, shape: tuple[int, int] | None = None) -> tuple[int, int]:
    """Check an RLE object; return its ``(H, W)``. ``shape``: the size it must have."""
    if not isinstance(obj, dict):
        raise RLEError(f"an RLE must be an object {{\"size\": [H, W], \"counts\": str}}, got {type(obj).__name__}")
    extra = set(obj) - {"size", "counts"}
    if extra:
        raise RLEError(f"unexpected RLE keys {sorted(extra)} (only 'size' and 'counts')")
    size, counts = obj.get("size"), obj.get("counts")
    if (not isinstance(size, list) or len(size) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)):
        raise RLEError(f"RLE 'size' must be [H, W] with positive integers, got {size!r}")
    if isinstance(counts, list):
        if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in counts):
            raise RLEError("uncompressed RLE 'counts' must be a list of non-negative integers")
        runs = counts
    elif isinstance(counts, str):
        runs = None
    else:
        raise RLEError(f"RLE 'counts' must be a string (compressed COCO RLE) or a list of integers "
                       f"(uncompressed), got {type(counts).__name__}")
    h, w = size
    if shape is not None and (h, w) != tuple(shape):
        raise RLEError(f"RLE size {h}x{w} does not match the image size {shape[0]}x{shape[1]}")
    total = sum(runs if runs is not None else parse_counts(counts))
    if total != h * w:
        raise RLEError(f"RLE runs cover {total} pixels, not H*W = {h * w}")
    return h, w


def decode(obj: dict[str, Any], shape: tuple[int, int] | None = None) -> np.ndarray:
    """Validated RLE -> ``H x W`` bool mask."""
    h, w = validate(obj, shape)
    counts = obj["counts"]
    if isinstance(counts, list):  # column-major runs, alternating background / foreground
        values = np.arange(len(counts)) % 2 == 1
        return np.repeat(values, counts).reshape(w, h).T.copy()
    m = _coco.decode({"size": [h, w], "counts": counts.encode("ascii")})
    return m.astype(bool)
