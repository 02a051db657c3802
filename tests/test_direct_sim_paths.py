"""The direct drive and capture: exactly the drive targets and pictures of ManiSkill's own path, step after step."""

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
