"""SC-experiments rendered with SAPIEN on the CPU, labelled from simulator state."""

import numpy as np
import pytest

from scod_bench.core.seeding import rng_for
from scod_bench.generation.experiment import ExperimentConfig, run_sc_experiment
from scod_bench.sim.layout import SceneConfig, build_layout
from scod_bench.sim.scripted import ROBOT_BASE, scripted_home
from scod_bench.sim.start import StartConfig, sample_joints
from scod_bench.sim.state import StartState

# Sweep 0.49 rad towards +pan then back, versus back first then forward.
SWEEP = np.array([[0.07]] * 7 + [[-0.07]] * 7)
SWAP_HALVES = np.array(list(range(7, 14)) + list(range(7)))


def _scripted(session, wall=False, box=False):
    layout = scripted_home(wall_beside_arm=wall, box_in_sweep=box)
    joints = sample_joints(rng_for("scripted", 0), StartConfig())
    joints["shoulder_pan_joint"] = 0.0
    start = StartState(ROBOT_BASE, joints, layout.objects, "scripted")
    return run_sc_experiment(session, layout, 0, ExperimentConfig(), start=start, sequence=(SWEEP, SWAP_HALVES))


def test_arm_beside_a_wall_is_different_with_all_ones_masks(session):
    t = _scripted(session, wall=True)
    assert t.outcome == "different" and not t.ambiguous
    assert t.mask1.all() and t.mask2.all()
    assert t.meta["diagnostics"]["max_joint"] == "shoulder_pan_joint"
    assert t.meta["diagnostics"]["max_joint_diff"] > 0.1


def test_same_sequence_in_open_space_is_identical_with_empty_masks(session):
    t = _scripted(session)
    assert t.outcome == "identical"
    assert not t.mask1.any() and not t.mask2.any()
    assert t.meta["diagnostics"]["max_joint_diff"] < 0.001


def test_object_in_the_sweep_is_moved_and_masks_are_its_segmentation(session):
    t = _scripted(session, box=True)
    assert t.outcome == "moved" and not t.ambiguous
    assert t.meta["diagnostics"]["moved_objects"] == ["object-0"]
    sid = session.segmentation_ids()["object-0"]
    seg1, seg2 = t.seg
    assert np.array_equal(t.mask1, seg1 == sid) and np.array_equal(t.mask2, seg2 == sid)
    assert t.mask1.sum() > 100 and not np.array_equal(t.mask1, t.mask2)


def test_tuple_has_paper_shaped_arrays_and_metadata(session, default_layout):
    t = run_sc_experiment(session, default_layout, 3)
    assert t.obs1.shape == (128, 128, 3) and t.obs1.dtype == np.uint8
    assert t.mask1.shape == (128, 128) and t.mask1.dtype == bool
    m = t.meta
    assert m["seed"] == 3 and len(m["actions"]) == 20 and sorted(m["permutation"]) == list(range(20))
    assert m["dofs"] == ["shoulder_pan_joint"] and m["outcome"] == t.outcome
    for key in ("start_pose", "diagnostics", "software", "generator_version", "scene_family", "scene_seed"):
        assert key in m


def test_all_three_outcomes_occur_over_30_seeds_in_the_default_family(session):
    outcomes = set()
    for seed in range(30):
        layout = build_layout(SceneConfig("apartment", seed // 10))
        outcomes.add(run_sc_experiment(session, layout, seed).outcome)
    assert outcomes == {"identical", "different", "moved"}


def test_base_rotation_dof_runs_an_experiment(session, default_layout):
    from scod_bench.generation.experiment import ActionConfig

    cfg = ExperimentConfig(actions=ActionConfig(dofs=("base_rotation",)))
    t = run_sc_experiment(session, default_layout, 5, cfg, situation="open")
    assert t.meta["dofs"] == ["base_rotation"] and t.outcome in ("identical", "different", "moved")
    assert t.meta["diagnostics"]["base_yaw_diff"] < 0.02


def test_after_a_fresh_load_a_tuple_does_not_depend_on_what_the_session_ran_before(default_layout):
    """PhysX keeps contact caches across set_state_dict, so generators rebuild the scene per tuple."""
    from scod_bench.generation.procedural import run_procedural_tuple
    from scod_bench.sim.session import SimSession

    fresh = SimSession(default_layout)
    try:
        first = run_sc_experiment(fresh, default_layout, 11)
        for seed in range(3):
            run_sc_experiment(fresh, default_layout, seed)
        run_procedural_tuple(fresh, default_layout, 1)
        fresh.load(default_layout, fresh=True)
        again = run_sc_experiment(fresh, default_layout, 11)
    finally:
        fresh.close()
    assert np.array_equal(first.obs1, again.obs1) and np.array_equal(first.obs2, again.obs2)
    assert np.array_equal(first.mask1, again.mask1) and first.meta == again.meta


def test_sampled_start_poses_keep_the_gripper_off_the_floor(session):
    layout = scripted_home()
    session.load(layout)
    for i in range(20):
        joints = sample_joints(rng_for("clearance", i), StartConfig())
        session.set_start(StartState(ROBOT_BASE, joints, ()))
        assert session.lowest_gripper_point() > 0.03


@pytest.mark.parametrize("situation", ["immovable", "object", "furniture-object", "open"])
def test_sampled_starts_begin_without_contact(session, situation):
    from scod_bench.sim.start import sample_start

    layout = build_layout(SceneConfig("apartment", 1))
    session.load(layout)
    for i in range(3):
        start = sample_start(rng_for("contact", i), layout, StartConfig(), situation)
        session.set_start(start)
        q = session.world_state().robot.joints
        worst = max(abs(q[k] - v) for k, v in start.joints.items() if "gripper" not in k)
        assert worst < 0.02, (situation, i, start.info)


def test_furniture_object_start_raises_the_arm_just_above_the_top(session):
    from scod_bench.sim.start import sample_start

    layout = build_layout(SceneConfig("apartment", 1))
    session.load(layout)
    start = sample_start(rng_for("top", 0), layout, StartConfig(), "furniture-object")
    session.set_start(start)
    clearance = session.lowest_gripper_point() - start.info["top_height"]
    assert 0.02 < clearance < 0.10


def test_an_arm_blocked_by_a_wall_stops_and_the_base_holds_its_place(session):
    """A blocked SC-experiment changes the arm, as a braked base would let it (sim.env.BASE_DAMPING): the
    base's two final positions stay within a quarter of the labeller's tolerance (with ManiSkill's base drive
    the arm pushed the base 80 mm away here)."""
    from scod_bench.generation.label import LabelConfig

    d, tol = _scripted(session, wall=True).meta["diagnostics"], LabelConfig()
    assert d["max_joint_diff"] > 10 * tol.joint_tol
    assert d["base_pos_diff"] < tol.base_pos_tol / 4


def test_a_blocked_tuple_of_test_id_differs_in_the_arm_not_in_the_base(generated_split):
    """Row 1 of v1 test-id is *different*: its arm is blocked (beyond the joint tolerance) while the base stays
    within the base tolerance, as in every blocked experiment of a base that holds its place."""
    import json

    import pyarrow.parquet as pq

    from scod_bench.generation.label import LabelConfig

    rows = [r for p in sorted((generated_split / "data").glob("*.parquet")) for r in pq.read_table(p).to_pylist()]
    row, tol = rows[1], LabelConfig()
    d = json.loads(row["diagnostics"])
    assert row["outcome"] == 1
    assert d["max_joint_diff"] > tol.joint_tol and d["base_pos_diff"] < tol.base_pos_tol
