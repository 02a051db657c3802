"""The session's fast paths give ManiSkill's own results bit for bit: direct drive, direct capture, Fetch parsed once."""

import numpy as np
import pytest
import torch

from scod_bench.core.seeding import rng_for
from scod_bench.generation.experiment import ExperimentConfig, run_sc_experiment
from scod_bench.sim.dofs import ACTION_DIM
from scod_bench.sim.drive import DirectDrive, UnsupportedController
from scod_bench.sim.start import StartConfig, sample_start


def _held_targets(session) -> np.ndarray:
    """Every active joint's position and velocity drive target as PhysX holds them, (2, n) float32."""
    joints = session.robot._objs[0].get_active_joints()
    return np.array([[j.drive_target[0] for j in joints], [j.drive_velocity_target[0] for j in joints]], np.float32)


def _state(session) -> np.ndarray:
    art = session.robot._objs[0]
    return np.concatenate([art.get_qpos(), art.get_qvel(), _held_targets(session).ravel()])


def _actions(n: int, seed: int) -> np.ndarray:
    """Actions over and beyond [-1, 1] in every slot (base rotation and forward included), with exact
    zeros, negative zeros and the bounds themselves."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(-1.3, 1.3, (n, ACTION_DIM)).astype(np.float32)
    a[rng.random(a.shape) < 0.15] = np.float32(0.0)
    a[rng.random(a.shape) < 0.05] = np.float32(-0.0)
    a[rng.random(a.shape) < 0.05] = np.float32(1.0)
    a[rng.random(a.shape) < 0.05] = np.float32(-1.0)
    return a


def _settled(session, default_layout):
    """The session after a real SC-experiment (a varied start, the arm where an experiment left it)."""
    run_sc_experiment(session, default_layout, 5, ExperimentConfig())
    return session.save_state()


def test_one_step_sets_the_same_float32_targets_as_maniskill(session, default_layout):
    saved = _settled(session, default_layout)
    drive = DirectDrive(session.env)
    for a in _actions(40, 0):
        session.env.agent.set_action(torch.from_numpy(a)[None])
        theirs = _held_targets(session)
        for joint, name, value in drive.targets(a):
            setattr(joint, name, value)
        assert np.array_equal(_held_targets(session).view(np.uint32), theirs.view(np.uint32))
        session.env.scene.px.step()
    session.restore_state(saved)


def _run_fresh(session, layout, actions: np.ndarray, direct: bool) -> np.ndarray:
    """The physics state after a start and ``actions`` in a freshly built scene (PhysX keeps contact
    caches across state restores, so only fresh scenes compare)."""
    session.load(layout, fresh=True)
    if not direct:
        session._drive = None  # the session's fallback: ManiSkill's own controllers
    session.set_start(sample_start(rng_for("drive-test", 0), layout, StartConfig()))
    for a in actions:
        session.step(a)
    return _state(session)


def test_a_hundred_control_steps_end_in_the_same_physics_state_bit_for_bit(session, default_layout):
    actions = _actions(100, 1)
    theirs = _run_fresh(session, default_layout, actions, direct=False)
    ours = _run_fresh(session, default_layout, actions, direct=True)
    assert np.array_equal(ours.view(np.uint32), theirs.view(np.uint32))


def test_the_session_drives_directly_and_its_experiments_match_maniskills_path(session, default_layout):
    session.load(default_layout, fresh=True)
    assert session._drive is not None
    ours = run_sc_experiment(session, default_layout, 11, ExperimentConfig())
    session.load(default_layout, fresh=True)
    session._drive = None  # the session's fallback: ManiSkill's own controllers
    try:
        theirs = run_sc_experiment(session, default_layout, 11, ExperimentConfig())
    finally:
        session.load(default_layout, fresh=True)
    assert ours.meta["diagnostics"] == theirs.meta["diagnostics"]
    assert np.array_equal(ours.obs1, theirs.obs1) and np.array_equal(ours.obs2, theirs.obs2)


def test_a_controller_it_does_not_reproduce_is_refused(session):
    arm = session.env.agent.controller.controllers["arm"]
    arm.config.use_target = True
    try:
        with pytest.raises(UnsupportedController, match="'arm'"):
            DirectDrive(session.env)
    finally:
        arm.config.use_target = False


def test_a_nan_action_is_refused_before_any_target_is_set(session):
    drive = DirectDrive(session.env)
    before = _held_targets(session)
    a = np.zeros(ACTION_DIM, np.float32)
    a[3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        drive.apply(a)
    assert np.array_equal(_held_targets(session), before)


def test_a_capture_reads_the_pictures_maniskills_sensor_path_makes(session, default_layout):
    run_sc_experiment(session, default_layout, 2, ExperimentConfig())
    frame = session.capture()
    theirs = session.env._get_obs_sensor_data()["fetch_head"]
    assert np.array_equal(frame.rgb, theirs["rgb"][0].numpy()) and frame.rgb.dtype == np.uint8
    assert np.array_equal(frame.seg, theirs["segmentation"][0, ..., 0].numpy().astype(np.int32))
    assert len(np.unique(frame.seg)) > 3


def test_the_base_velocity_without_forward_speed_is_torchs_bit_for_bit_at_every_yaw():
    from scod_bench.sim.drive import _base_velocity, _maniskill_base_velocity

    rng = np.random.default_rng(7)
    yaws = np.concatenate([rng.uniform(-7, 7, 5000), [0.0, -0.0, np.pi / 2, -np.pi / 2, np.pi, -np.pi]])
    for yaw in yaws.astype(np.float32):
        for scaled in (np.array([0.0, rng.uniform(-3.14, 3.14)], np.float32), np.array([-0.0, 0.0], np.float32),
                       np.array([rng.uniform(-1, 1), rng.uniform(-3.14, 3.14)], np.float32)):
            q = np.array([0.0, 0.0, yaw], np.float32)
            ours = _base_velocity(scaled, q, np.arange(3))
            theirs = _maniskill_base_velocity(scaled, q, np.arange(3))
            assert np.array_equal(ours.view(np.uint32), theirs.view(np.uint32)), yaw


def _robot_fingerprint(session) -> list:
    """What PhysX holds of the robot: links (mass, inertia, collision shapes) and joints (limits, frames, drives)."""
    art = session.robot._objs[0]
    out: list = []
    for link in art.get_links():
        shapes = [(type(s).__name__, tuple(s.local_pose.p), tuple(s.local_pose.q),
                   tuple(np.asarray(getattr(s, "scale", ())).ravel()), len(getattr(s, "vertices", ())))
                  for s in link.collision_shapes]
        out.append((link.name, link.mass, tuple(link.inertia), tuple(link.cmass_local_pose.p), shapes))
    for j in art.get_active_joints():
        out.append((j.name, tuple(np.asarray(j.limit).ravel()), tuple(j.pose_in_parent.p), tuple(j.pose_in_child.q),
                    j.stiffness, j.damping, j.force_limit))
    return out


def test_a_robot_built_from_the_kept_parse_is_the_robot_of_a_fresh_parse(session, default_layout):
    from scod_bench.sim import env

    env._PARSED_URDF.clear()
    session.load(default_layout, fresh=True)  # parsed afresh
    fresh = _robot_fingerprint(session)
    assert len(env._PARSED_URDF) == 1
    session.load(default_layout, fresh=True)  # from the kept parse
    assert _robot_fingerprint(session) == fresh and len(fresh) > 20
