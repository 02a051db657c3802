"""Deterministic seed derivation: every random choice flows from integers and ids."""

from __future__ import annotations

import math
import zlib

import numpy as np


def stable_hash(text: str) -> int:
    """A process-independent 32-bit hash of a string (unlike Python's ``hash``)."""
    return zlib.crc32(text.encode("utf-8")) & 0xFFFFFFFF


def rng_for(*parts: int | str) -> np.random.Generator:
    """A numpy Generator seeded from a tuple of ints and strings."""
    words = [p if isinstance(p, int) else stable_hash(p) for p in parts]
    if any(w < 0 for w in words):
        raise ValueError(f"seed parts must be non-negative, got {parts}")
    return np.random.default_rng(np.random.SeedSequence(words))


def derive_seed(*parts: int | str) -> int:
    """A 63-bit integer seed derived from ``parts`` (e.g. version, split, index)."""
    return int(rng_for(*parts).integers(0, 2**63 - 1))


def log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    """A draw from [lo, hi] (0 < lo <= hi) uniform in log scale; one ``rng.uniform`` call."""
    return math.exp(rng.uniform(math.log(lo), math.log(hi)))
