"""PNG encoding shared by every writer (tuple directories, Parquet rows, MCAP logs)."""

from __future__ import annotations

import cv2
import numpy as np


def encode_png(img: np.ndarray, bilevel: bool = False) -> bytes:
    """PNG bytes of an H x W x 3 RGB uint8 image or an H x W grey/bool image.

    ``bilevel`` writes a 1-bit PNG (input values 0/1 or bool)."""
    if bilevel:
        ok, buf = cv2.imencode(".png", img.astype(np.uint8), [cv2.IMWRITE_PNG_BILEVEL, 1])
    elif img.ndim == 3:
        ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    else:
        ok, buf = cv2.imencode(".png", img.astype(np.uint8))
    if not ok:
        raise ValueError("PNG encoding failed")
    return buf.tobytes()


def decode_rgb(png: bytes) -> np.ndarray:
    """PNG bytes -> H x W x 3 uint8 RGB."""
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def decode_mask(png: bytes) -> np.ndarray:
    """PNG bytes of a (1-bit or grey) mask -> H x W bool."""
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE) > 0
