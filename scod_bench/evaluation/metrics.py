"""Metric functions of the evaluation protocol (pure NumPy; no simulator, no torch).

Outcomes are integer class indices in ``tuples.OUTCOMES`` order
(``tuples.IDENTICAL``, ``DIFFERENT``, ``MOVED``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scod_bench.core.tuples import DIFFERENT, IDENTICAL, MOVED, OUTCOMES


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Jaccard index of two binary masks of the same shape; two empty masks give 1.0 (as DAVIS J)."""
    if a.shape != b.shape:
        raise ValueError(f"mask shapes differ: {a.shape} vs {b.shape}")
    a, b = a.astype(bool, copy=False), b.astype(bool, copy=False)
    union = np.count_nonzero(a | b)
    if union == 0:
        return 1.0
    return np.count_nonzero(a & b) / union


def coverage(mask: np.ndarray) -> float:
    """Fraction of pixels set, in [0, 1]."""
    return float(np.count_nonzero(mask)) / mask.size


@dataclass(frozen=True)
class OutcomeRule:
    """Outcome of a pair of predicted masks from their mean coverage ``c`` (fraction of pixels).

    ``c < identical_below`` -> identical; ``c > different_above`` -> different; else moved.
    Chosen from the v1 ground truth (``bench/mask_coverage.py``): identical masks
    have c = 0, different masks c = 1, and moved masks lie well inside the band.
    """

    identical_below: float = 0.0002
    """3.3 px of 128^2. The labeller's floor for *moved* (mask1 xor mask2 >= 12 px) puts every moved
    tuple at c >= 0.00037 at 128^2; the smallest v1 mini moved tuple has c = 0.0007."""
    different_above: float = 0.5
    """Half the image; the largest v1 mini moved tuple has c = 0.13."""

    def classify(self, cov1: float, cov2: float) -> int:
        c = 0.5 * (cov1 + cov2)
        if c < self.identical_below:
            return IDENTICAL
        if c > self.different_above:
            return DIFFERENT
        return MOVED


def confusion(truth: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """3 x 3 int64 counts, rows = truth, columns = prediction."""
    m = np.zeros((len(OUTCOMES), len(OUTCOMES)), dtype=np.int64)
    np.add.at(m, (truth.astype(np.int64), pred.astype(np.int64)), 1)
    return m


def class_recalls(conf: np.ndarray) -> list[float | None]:
    """Per true class: fraction predicted as that class (None for an absent class)."""
    return [float(conf[c, c] / conf[c].sum()) if conf[c].sum() else None for c in range(conf.shape[0])]


def balanced_accuracy(conf: np.ndarray) -> float | None:
    """Mean recall over the true classes present."""
    r = [v for v in class_recalls(conf) if v is not None]
    return float(np.mean(r)) if r else None


@dataclass(frozen=True)
class BootstrapConfig:
    """Stratified percentile bootstrap: tuples are resampled with replacement within each true outcome
    (the test splits are stratified by outcome, so class sizes stay as designed)."""

    resamples: int = 2000
    seed: int = 0
    level: float = 0.95


class StratifiedBootstrap:
    """Resample indices once per true class; any per-tuple statistic reuses the same draws."""

    def __init__(self, truth: np.ndarray, cfg: BootstrapConfig = BootstrapConfig()):
        self.cfg = cfg
        rng = np.random.default_rng(cfg.seed)
        self.draws: list[np.ndarray] = []
        for c in range(len(OUTCOMES)):
            members = np.flatnonzero(truth == c)
            if len(members):
                self.draws.append(members[rng.integers(0, len(members), size=(cfg.resamples, len(members)))])

    def means(self, values: np.ndarray, defined: np.ndarray) -> np.ndarray:
        """Bootstrap distribution of the mean of ``values`` over the tuples where ``defined`` (length-n
        arrays); resamples in which no tuple is defined are left out (empty array if none has one)."""
        vals = np.where(defined, values, 0.0)
        sums = sum(vals[d].sum(axis=1) for d in self.draws)
        counts = sum(defined[d].sum(axis=1) for d in self.draws)
        ok = counts > 0
        return sums[ok] / counts[ok] if np.any(ok) else np.empty(0)

    def mean_ci(self, values: np.ndarray, defined: np.ndarray) -> tuple[float, float] | None:
        """CI of the mean of ``values`` over the tuples where ``defined`` (both length-n arrays)."""
        means = self.means(values, defined)
        return self._interval(means) if len(means) else None

    def balanced_accuracy_means(self, correct: np.ndarray) -> np.ndarray:
        """Bootstrap distribution of the mean per-class recall (``correct``: length-n 0/1 floats)."""
        if not self.draws:
            return np.empty(0)
        return np.mean([correct[d].mean(axis=1) for d in self.draws], axis=0)

    def balanced_accuracy_ci(self, correct: np.ndarray) -> tuple[float, float] | None:
        means = self.balanced_accuracy_means(correct)
        return self._interval(means) if len(means) else None

    def interval(self, stats: np.ndarray) -> tuple[float, float]:
        """Percentile interval of a bootstrap distribution at ``cfg.level``."""
        return self._interval(stats)

    def _interval(self, stats: np.ndarray) -> tuple[float, float]:
        a = (1.0 - self.cfg.level) / 2.0
        lo, hi = np.quantile(stats, [a, 1.0 - a])
        return float(lo), float(hi)
