"""bench/attempt_skipping.py: the check that an attempt needing a contact cannot make one is sound (no kept
attempt is one it would skip), and skipping such attempts would change rows (why generation plays them)."""

import numpy as np
import pytest

from bench_scripts import load_bench
from scod_bench.core.seeding import rng_for
from scod_bench.sim.dofs import resolve_dofs
from scod_bench.sim.scripted import ROBOT_BASE, scripted_home
from scod_bench.sim.start import StartConfig, sample_joints
from scod_bench.sim.state import StartState

bench = load_bench("attempt_skipping")
untouchable, pan_range, shape_points = bench.untouchable, bench.pan_range, bench.shape_points
PAN = resolve_dofs(("shoulder_pan_joint",))
WIDE = (-0.5, 0.5)  # rad of pan either way


def _scripted_start(session, **walls):
    layout = scripted_home(**walls)
    session.load(layout, fresh=True)
    joints = sample_joints(rng_for("scripted", 0), StartConfig())
    joints["shoulder_pan_joint"] = 0.0
    session.set_start(StartState(ROBOT_BASE, joints, layout.objects, "scripted"))
    return layout


def test_no_attempt_a_split_keeps_is_one_the_check_would_skip_and_some_are_skipped():
    r = bench.audit("test-id", 0, 10)
    assert r["kept_skipped_ids"] == []
    assert sum(c.get("would_skip", 0) for c in r["targets"].values()) >= 3
    assert r["targets"]["identical"].get("would_skip", 0) == 0


def test_a_wall_beside_the_arm_keeps_a_different_attempt_and_open_floor_skips_it(session):
    _scripted_start(session, wall_beside_arm=True)
    assert untouchable(session, PAN, "different", WIDE) is None
    _scripted_start(session)
    assert "comes within" in untouchable(session, PAN, "different", WIDE)


def test_a_box_in_the_sweep_keeps_a_moved_attempt(session):
    _scripted_start(session, box_in_sweep=True)
    assert untouchable(session, PAN, "moved", WIDE) is None


def test_identical_targets_and_other_dofs_are_never_skipped(session):
    _scripted_start(session)
    assert untouchable(session, PAN, "identical", WIDE) is None
    assert untouchable(session, resolve_dofs(("shoulder_lift_joint",)), "different", WIDE) is None
    assert untouchable(session, resolve_dofs(("shoulder_pan_joint", "base_rotation")), "different", WIDE) is None


def test_a_turned_piece_of_furniture_is_bounded_where_it_stands(session, default_layout):
    session.load(default_layout, fresh=True)
    turned = [(a, f) for a, f in zip(session.env.home["furniture"], default_layout.furniture)
              if abs(np.sin(f.rect.yaw)) > 0.5]
    assert turned, "the default layout has turned furniture"
    for actor, spec in turned:
        pts = shape_points(actor._bodies[0])
        corners = spec.rect.corners()
        assert np.allclose(pts[:, :2].min(0), corners.min(0), atol=0.01), spec.name
        assert np.allclose(pts[:, :2].max(0), corners.max(0), atol=0.01), spec.name


def test_skipping_an_attempt_changes_a_later_kept_row_so_generation_plays_them_all():
    """PhysX keeps contact caches across state restores: an unplayed attempt changes what the next one starts
    from (v1 val row 8 keeps attempt 2 after skipping one; its pushed object ends a pixel elsewhere)."""
    played = bench.make_rows("val", 8, 1, skip=False)
    skipped = bench.make_rows("val", 8, 1, skip=True)
    assert played[0]["targets"] == skipped[0]["targets"] and played[0]["kept_skipped_ids"] == []
    assert played[1][0]["outcome"] == skipped[1][0]["outcome"]
    assert played[1][0] != skipped[1][0]


def test_a_box_beside_the_sweep_skips_a_moved_attempt_that_pans_away_from_it(session):
    _scripted_start(session, box_in_sweep=True)  # the box stands 0.3 rad to the arm's left (+pan)
    assert "comes within" in untouchable(session, PAN, "moved", (-0.5, -0.3))
    assert untouchable(session, PAN, "moved", (0.0, 0.5)) is None


def test_the_pan_range_spans_both_orders_partial_sums_and_the_start():
    actions = np.array([[0.1], [0.2], [-0.5]])
    assert pan_range(actions, np.array([2, 0, 1])) == pytest.approx((-0.5, 0.3))
    assert pan_range(actions) == pytest.approx((-0.5, 0.3))  # the bound over every order
