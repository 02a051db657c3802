"""Base drift (train-dr-drift): the second view of a procedural free-space or moved tuple is rendered
from the base pose an SC-experiment's two orders leave behind, not from the very same pose."""

import json
from dataclasses import replace

import numpy as np
import pytest

from scod_bench.core.errors import ConfigError
from scod_bench.generation.base_drift import BaseDrift
from scod_bench.generation.splits import list_splits, load_spec
from bench_scripts import load_bench

identical_residual = load_bench("identical_residual")


def test_drift_draws_stay_in_the_spec_ranges_and_repeat_per_seed():
    drift = BaseDrift()
    draws = [drift.draw(np.random.default_rng(s)) for s in range(200)]
    pos = np.array([np.hypot(dx, dy) for dx, dy, _ in draws])
    yaw = np.abs([d[2] for d in draws])
    assert pos.min() >= drift.base_pos_m[0] and pos.max() <= drift.base_pos_m[1]
    assert yaw.min() >= drift.base_yaw_rad[0] and yaw.max() <= drift.base_yaw_rad[1]
    assert {np.sign(d[2]) for d in draws} == {-1.0, 1.0}
    assert drift.draw(np.random.default_rng(7)) == drift.draw(np.random.default_rng(7))


def test_a_drift_past_the_labellers_tolerance_is_one_clear_error():
    with pytest.raises(ConfigError, match="base_pos_m .* tolerance"):
        BaseDrift.from_dict({"base_pos_m": [0.001, 0.05]})
    with pytest.raises(ConfigError, match="no field"):
        BaseDrift.from_dict({"base_roll_rad": [0.001, 0.002]})


def test_train_dr_drift_is_train_dr_with_the_drift_only():
    assert [n for n in list_splits("v1") if load_spec(n).base_drift is not None] == ["train-dr-blocked", "train-dr-drift", "train-dr-nudge", "train-dr-nudge-small", "train-mix"]
    drift, dr = load_spec("train-dr-drift"), load_spec("train-dr")
    assert drift.base_drift == BaseDrift()  # the JSON spells out the documented defaults
    assert replace(drift, name="train-dr", base_drift=None) == dr


def test_a_drifted_free_space_tuple_differs_in_pixels_but_stays_identical(tmp_path):
    from scod_bench.generation.generate import GenerateRequest, generate_split

    out = tmp_path / "drift"
    generate_split(GenerateRequest(load_spec("train-dr-drift"), "custom", 3, out), progress=False)
    import pyarrow.parquet as pq

    t = pq.read_table(next((out / "data").glob("*.parquet"))).to_pylist()
    by_outcome = {r["outcome"]: r for r in t}
    assert sorted(by_outcome) == [0, 1, 2]
    for o in (0, 2):  # identical and moved: drifted second view, the labeller's outcome kept
        diag = json.loads(by_outcome[o]["diagnostics"])
        assert 0.5e-4 < diag["base_pos_diff"] < 0.0036 and 1e-4 < diag["base_yaw_diff"] < 0.0096
    ident = by_outcome[0]
    assert ident["obs1"] != ident["obs2"]
    stats = identical_residual.residual(out)  # the bench script's reading of the same split
    assert stats["identical"] == 1 and stats["changed>0.02"] == 1.0 and stats["median_px>0.02"] > 0
    assert 0.05 < stats["drift_pos_mm_median"] < 3.6
    assert json.loads((out / "manifest.json").read_text())["split"] == "train-dr-drift"
