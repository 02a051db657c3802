"""Metric functions: IoU properties, the outcome rule, confusion, bootstrap CIs."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from scod_bench.evaluation.metrics import (
    DIFFERENT,
    IDENTICAL,
    MOVED,
    BootstrapConfig,
    OutcomeRule,
    StratifiedBootstrap,
    balanced_accuracy,
    confusion,
    iou,
)

pairs = st.tuples(st.integers(1, 16), st.integers(1, 16)).flatmap(
    lambda hw: st.tuples(arrays(np.bool_, hw), arrays(np.bool_, hw)))


@given(pairs)
@settings(max_examples=300, deadline=None)
def test_iou_is_symmetric_and_in_unit_interval(ab):
    a, b = ab
    v = iou(a, b)
    assert 0.0 <= v <= 1.0
    assert v == iou(b, a)


@given(st.tuples(st.integers(1, 16), st.integers(1, 16)).flatmap(lambda hw: arrays(np.bool_, hw)))
@settings(max_examples=200, deadline=None)
def test_iou_of_a_mask_with_itself_is_one(a):
    assert iou(a, a) == 1.0


@given(pairs)
@settings(max_examples=200, deadline=None)
def test_iou_is_zero_exactly_when_masks_are_disjoint_and_not_both_empty(ab):
    a, b = ab
    if a.any() or b.any():
        assert (iou(a, b) == 0.0) == (not (a & b).any())


def test_iou_of_two_empty_masks_is_one():
    z = np.zeros((128, 128), bool)
    assert iou(z, z) == 1.0


def test_iou_refuses_masks_of_different_shapes():
    with pytest.raises(ValueError, match="shapes differ"):
        iou(np.zeros((4, 4), bool), np.zeros((4, 5), bool))


def test_outcome_rule_reads_empty_full_and_partial_masks():
    rule = OutcomeRule()
    assert rule.classify(0.0, 0.0) == IDENTICAL
    assert rule.classify(1.0, 1.0) == DIFFERENT
    assert rule.classify(0.02, 0.03) == MOVED
    # the labeller's smallest possible moved tuple at 128^2: mask1 xor mask2 >= 12 px
    assert rule.classify(12 / 128**2, 0.0) == MOVED


def test_confusion_counts_rows_as_truth():
    truth = np.array([0, 0, 1, 2, 2, 2])
    pred = np.array([0, 2, 1, 2, 2, 0])
    m = confusion(truth, pred)
    assert m.tolist() == [[1, 0, 1], [0, 1, 0], [1, 0, 2]]
    assert balanced_accuracy(m) == pytest.approx((0.5 + 1.0 + 2 / 3) / 3)


def test_bootstrap_ci_brackets_the_estimate_and_is_reproducible():
    rng = np.random.default_rng(1)
    truth = np.repeat([0, 1, 2], 50)
    values = rng.random(150)
    defined = truth == 2
    a = StratifiedBootstrap(truth, BootstrapConfig(resamples=500, seed=3)).mean_ci(values, defined)
    b = StratifiedBootstrap(truth, BootstrapConfig(resamples=500, seed=3)).mean_ci(values, defined)
    assert a == b
    assert a[0] < values[defined].mean() < a[1]


def test_bootstrap_ci_narrows_with_more_tuples():
    rng = np.random.default_rng(2)
    widths = []
    for n in (30, 600):
        truth = np.zeros(n, int)
        values = (rng.random(n) < 0.7).astype(float)
        lo, hi = StratifiedBootstrap(truth, BootstrapConfig(resamples=500)).mean_ci(values, truth == 0)
        widths.append(hi - lo)
    assert widths[1] < widths[0] / 2


def test_bootstrap_ci_of_a_constant_is_a_point():
    truth = np.repeat([0, 1], 10)
    ones = np.ones(20)
    assert StratifiedBootstrap(truth).mean_ci(ones, truth == 1) == (1.0, 1.0)
