"""Action sequences: paper's random (sign, amplitude) commands, joint limits never reached."""

import numpy as np
import pytest

from scod_bench.core.errors import ConfigError, SamplingError
from scod_bench.core.seeding import rng_for
from scod_bench.generation.experiment import ActionConfig, sample_actions, violates_limits
from scod_bench.sim.dofs import resolve_dofs

PAN_LIMITS = np.array([[-1.6056, 1.6056]])


def test_sequence_that_would_hit_a_joint_limit_is_detected():
    start = np.array([1.45])
    seq = np.full((20, 1), 0.02)  # partial sums reach 1.85 > 1.6056 - margin
    assert violates_limits(start, seq, PAN_LIMITS, 0.05)
    assert not violates_limits(np.array([0.0]), seq, PAN_LIMITS, 0.05)


def test_sampler_rejects_sequences_reaching_the_limit_in_either_order():
    cfg = ActionConfig(length=20, amplitude=(0.05, 0.1))
    start = np.array([1.35])  # near the upper limit: many draws must be rejected
    total_rejected = 0
    for seed in range(20):
        actions, perm, rejected = sample_actions(rng_for("t", seed), cfg, start, PAN_LIMITS)
        total_rejected += rejected
        assert not violates_limits(start, actions, PAN_LIMITS, cfg.limit_margin)
        assert not violates_limits(start, actions[perm], PAN_LIMITS, cfg.limit_margin)
    assert total_rejected > 0


def test_sampler_gives_up_with_a_clear_error_when_no_sequence_fits():
    cfg = ActionConfig(amplitude=(0.09, 0.1), max_resample=20)
    with pytest.raises(SamplingError, match="joint limits"):
        sample_actions(rng_for("t", 0), cfg, np.array([0.0]), np.array([[-0.1, 0.1]]))


def test_permutation_is_never_the_identity_and_keeps_the_multiset():
    cfg = ActionConfig(length=5)
    for seed in range(30):
        actions, perm, _ = sample_actions(rng_for("p", seed), cfg, np.array([0.0]), PAN_LIMITS)
        assert not np.array_equal(perm, np.arange(5))
        assert sorted(perm.tolist()) == list(range(5))
        amps = np.abs(actions)
        assert amps.min() >= cfg.amplitude[0] and amps.max() <= cfg.amplitude[1]


def test_base_rotation_is_a_commandable_dof_and_unknown_dofs_are_rejected():
    (d,) = resolve_dofs(["base_rotation"])
    assert d.joint == "root_z_rotation_joint"
    with pytest.raises(ConfigError, match="unknown DOF 'elbow'"):
        resolve_dofs(["elbow"])
