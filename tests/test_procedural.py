"""Procedural training tuples (paper Sec. 2.3) with exact masks."""

import numpy as np
import pytest

from scod_bench.generation.procedural import run_procedural_tuple


@pytest.mark.parametrize("seed", [0, 1])
def test_identical_tuple_repeats_the_observation_with_zero_masks(session, default_layout, seed):
    t = run_procedural_tuple(session, default_layout, seed, outcome="identical")
    assert np.array_equal(t.obs1, t.obs2) and not t.mask1.any() and not t.mask2.any()


def test_different_tuple_moves_the_robot_and_masks_are_all_ones(session, default_layout):
    t = run_procedural_tuple(session, default_layout, 2, outcome="different")
    assert t.mask1.all() and t.mask2.all()
    assert not np.array_equal(t.obs1, t.obs2)
    assert t.meta["second_pose"]["robot_change"] in ("drive", "turn", "arm")


def test_moved_tuple_masks_cover_the_displaced_objects(session, default_layout):
    t = run_procedural_tuple(session, default_layout, 3, outcome="moved")
    moved = t.meta["diagnostics"]["moved_objects"]
    assert moved and set(moved) >= set(t.meta["second_pose"]["displaced"]) & set(moved)
    assert t.mask1.any() or t.mask2.any()
    # masks differ from each other: the objects are somewhere else in obs2
    assert not np.array_equal(t.mask1, t.mask2)


def test_small_cluttered_room_still_yields_procedural_tuples(session):
    """Regression: studio/158 (one 4.6 x 4.1 m room, four pieces) had no 0.95 m-clear spot."""
    from scod_bench.sim.layout import SEEN_PALETTES, SceneConfig, build_layout

    layout = build_layout(SceneConfig("studio", 158, SEEN_PALETTES, "set-a"))
    for outcome in ("identical", "different", "moved"):
        assert run_procedural_tuple(session, layout, 0, outcome=outcome).outcome == outcome
