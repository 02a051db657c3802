"""Blocked-scale changes (train-dr-blocked): a share of procedural *different* tuples change the robot
only as much as an SC-experiment's blocked order leaves it, not by a drive, turn or arm swing."""

import json
from dataclasses import replace

import numpy as np
import pytest

from scod_bench.core.errors import ConfigError
from scod_bench.generation.blocked_change import BlockedChange
from scod_bench.generation.splits import list_splits, load_spec
from bench_scripts import load_bench

change_scale = load_bench("change_scale")


def test_blocked_draws_stay_in_the_spec_ranges_and_repeat_per_seed():
    change = BlockedChange()
    draws = np.array([change.draw(np.random.default_rng(s)) for s in range(300)])
    pan, pos, yaw = np.abs(draws[:, 0]), np.hypot(draws[:, 1], draws[:, 2]), np.abs(draws[:, 3])
    for v, (lo, hi) in ((pan, change.arm_pan_rad), (pos, change.base_pos_m), (yaw, change.base_yaw_rad)):
        assert lo <= v.min() and v.max() <= hi * (1 + 1e-12)
    assert set(np.sign(draws[:, 0])) == set(np.sign(draws[:, 3])) == {-1.0, 1.0}
    assert np.median(pan) < 0.1  # log-uniform: most pans are small, as blocked arms are
    assert change.draw(np.random.default_rng(3)) == change.draw(np.random.default_rng(3))


def test_a_bad_share_or_range_is_one_clear_error():
    with pytest.raises(ConfigError, match="share 1.5"):
        BlockedChange.from_dict({"share": 1.5})
    with pytest.raises(ConfigError, match="arm_pan_rad .* 0 < low <= high"):
        BlockedChange.from_dict({"arm_pan_rad": [0.3, 0.1]})
    with pytest.raises(ConfigError, match="no field"):
        BlockedChange.from_dict({"arm_lift_rad": [0.01, 0.1]})


def test_train_dr_blocked_is_train_dr_drift_with_the_blocked_change_only():
    assert [n for n in list_splits("v1") if load_spec(n).blocked_change is not None] == ["train-dr-blocked", "train-dr-nudge", "train-dr-nudge-small", "train-mix"]
    blocked, drift = load_spec("train-dr-blocked"), load_spec("train-dr-drift")
    assert blocked.blocked_change == BlockedChange()  # the JSON spells out the documented defaults
    assert replace(blocked, name="train-dr-drift", blocked_change=None) == drift


def test_a_share_of_different_tuples_changes_the_robot_little_yet_stays_different(tmp_path):
    import pyarrow.parquet as pq

    from scod_bench.generation.generate import GenerateRequest, generate_split

    generate_split(GenerateRequest(load_spec("train-dr-blocked"), "custom", 12, tmp_path), progress=False)
    rows = pq.read_table(next((tmp_path / "data").glob("*.parquet"))).to_pylist()
    diffs = [json.loads(r["diagnostics"]) for r in rows if r["outcome"] == 1]
    small = [d for d in diffs if d["robot_change"] == "blocked"]
    assert small and len(small) < len(diffs)  # a share, not all
    for d in small:
        pan, dx, dy, yaw = d["blocked_change"]
        assert 0.02 <= abs(pan) <= 0.25 and np.hypot(dx, dy) <= 0.012 and abs(yaw) <= 0.06
        assert 0.005 <= d["changed_pixel_fraction"] < max(e["changed_pixel_fraction"] for e in diffs)
    for r in rows:
        if r["outcome"] == 1:
            assert r["obs1"] != r["obs2"] and r["mask1"] == r["mask2"]  # masks all ones
    stats = change_scale.scale(tmp_path)  # the bench script's reading of the same split
    assert stats["different"] == len(diffs) and stats["blocked_share"] == round(len(small) / len(diffs), 4)
    assert stats["blocked_changed_median"] <= stats["changed_p95"] and stats["pan_mrad_median"] is None
