"""Object nudges (train-dr-nudge): a share of procedural *moved* tuples move their objects only as far as
an SC-experiment's arm pushes them, and the labeller still calls them moved."""

import json
from dataclasses import replace

import pytest

from scod_bench.core.errors import ConfigError
from scod_bench.generation.object_nudge import ObjectNudge
from scod_bench.generation.splits import list_splits, load_spec
from bench_scripts import load_bench

change_scale = load_bench("change_scale")


def test_a_bad_share_or_range_is_one_clear_error():
    with pytest.raises(ConfigError, match="share -0.1"):
        ObjectNudge.from_dict({"share": -0.1})
    with pytest.raises(ConfigError, match="distance_m .* 0 < low <= high"):
        ObjectNudge.from_dict({"distance_m": [0.0, 0.05]})
    with pytest.raises(ConfigError, match="no field"):
        ObjectNudge.from_dict({"tilt_rad": [0.01, 0.1]})
    with pytest.raises(ConfigError, match="scale 'linear': choose from"):
        ObjectNudge.from_dict({"scale": "linear"})
    with pytest.raises(ConfigError, match=r"objects \(0, 2\): need 1 <= min <= max"):
        ObjectNudge.from_dict({"objects": [0, 2]})


def test_log_scale_draws_centre_on_the_geometric_mean_of_the_range():
    import numpy as np

    from scod_bench.generation.procedural import _draw

    rng = np.random.default_rng(0)
    log = [_draw(rng, (0.008, 0.08), "log") for _ in range(4000)]
    flat = [_draw(rng, (0.008, 0.08), "uniform") for _ in range(4000)]
    assert min(log) >= 0.008 and max(log) <= 0.08
    assert np.median(log) == pytest.approx((0.008 * 0.08) ** 0.5, rel=0.05)  # 0.0253 m
    assert np.median(flat) == pytest.approx(0.044, rel=0.05)


def test_train_dr_nudge_is_train_dr_blocked_with_the_nudge_only():
    assert [n for n in list_splits("v1") if load_spec(n).object_nudge is not None] == ["train-dr-nudge", "train-dr-nudge-small", "train-mix"]
    nudge, blocked = load_spec("train-dr-nudge"), load_spec("train-dr-blocked")
    assert nudge.object_nudge == ObjectNudge()  # the JSON spells out the documented defaults
    assert replace(nudge, name="train-dr-blocked", object_nudge=None) == blocked


def test_train_dr_nudge_small_is_train_dr_nudge_with_smaller_one_object_nudges():
    small, nudge = load_spec("train-dr-nudge-small"), load_spec("train-dr-nudge")
    assert small.object_nudge == ObjectNudge(share=0.75, distance_m=(0.008, 0.08), rotation_rad=(0.01, 0.35),
                                             scale="log", objects=(1, 1))
    assert replace(small, name="train-dr-nudge", object_nudge=ObjectNudge()) == nudge


def test_train_mix_is_train_dr_nudge_small_with_half_of_its_moved_tuples_nudged():
    mix, small = load_spec("train-mix"), load_spec("train-dr-nudge-small")
    assert mix.object_nudge == replace(small.object_nudge, share=0.5)
    assert replace(mix, name="train-dr-nudge-small", object_nudge=small.object_nudge) == small


@pytest.mark.parametrize("split", ["train-dr-nudge", "train-dr-nudge-small", "train-mix"])
def test_nudged_moved_tuples_move_their_objects_little_and_stay_moved(tmp_path, split):
    import pyarrow.parquet as pq

    from scod_bench.generation.generate import GenerateRequest, generate_split

    generate_split(GenerateRequest(load_spec(split), "custom", 18, tmp_path), progress=False)
    rows = pq.read_table(next((tmp_path / "data").glob("*.parquet"))).to_pylist()
    moved = [json.loads(r["diagnostics"]) for r in rows if r["outcome"] == 2]
    kinds = [d["object_move"] for d in moved]
    assert "nudge" in kinds and "large" in kinds
    for d in moved:
        objs = [d["objects"][n] for n in d["moved_objects"]]
        assert objs and all(o["displacement_m"] > 0.01 or o["rotation_deg"] > 5.0 for o in objs)  # the labeller's rule
        assert all(o["xor_pixels"] >= 12 for o in objs)
        if d["object_move"] == "nudge":
            assert all(o["displacement_m"] <= 0.0801 for o in objs)
    stats = change_scale.scale(tmp_path)  # the bench script's reading of the same split
    assert stats["moved"] == len(moved) and stats["nudge_share"] == round(kinds.count("nudge") / len(kinds), 4)
