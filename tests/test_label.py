"""The labeller's rules on hand-made world states and frames (pure functions, no simulator)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from scod_bench.generation.label import LabelConfig, changed_fraction, label_outcome, quat_angle_deg, state_verdict
from scod_bench.sim.state import Frame, RobotState, WorldState

H = W = 32
IDENTITY = (1.0, 0.0, 0.0, 0.0)


def _state(pan=0.0, obj_x=1.0, obj_yaw_q=IDENTITY, base=(0.0, 0.0, 0.0)):
    joints = {"shoulder_pan_joint": pan, "shoulder_lift_joint": 0.7}
    return WorldState(RobotState(joints, base), {"box": ((obj_x, 0.0, 0.05), obj_yaw_q)})


def _frame(obj_cols=None, shade=100):
    rgb = np.full((H, W, 3), shade, np.uint8)
    seg = np.zeros((H, W), np.int32)
    if obj_cols is not None:
        seg[10:20, obj_cols[0]:obj_cols[1]] = 7
        rgb[10:20, obj_cols[0]:obj_cols[1]] = (200, 30, 30)
    return Frame(rgb, seg)


def _label(s1, s2, f1, f2):
    return label_outcome(s1, s2, f1, f2, {"box": 7}, LabelConfig())


def test_robot_difference_beyond_tolerance_is_different_with_all_ones_masks():
    lab = _label(_state(0.0), _state(0.1), _frame((2, 8), 90), _frame((2, 8), 140))
    assert lab.outcome == "different" and lab.mask1.all() and lab.mask2.all() and not lab.ambiguous


def test_robot_difference_takes_precedence_over_moved_objects():
    lab = _label(_state(0.0, 1.0), _state(0.1, 1.2), _frame((2, 8), 90), _frame((12, 18), 140))
    assert lab.outcome == "different"


def test_moved_visible_object_gives_its_segmentation_as_masks():
    f1, f2 = _frame((2, 8)), _frame((12, 18))
    lab = _label(_state(obj_x=1.0), _state(obj_x=1.1), f1, f2)
    assert lab.outcome == "moved" and not lab.ambiguous
    assert np.array_equal(lab.mask1, f1.seg == 7) and np.array_equal(lab.mask2, f2.seg == 7)


def test_rotation_alone_counts_as_moved():
    q = (np.cos(np.radians(10)), 0.0, 0.0, np.sin(np.radians(10)))  # 20 degrees about z
    lab = _label(_state(), _state(obj_yaw_q=q), _frame((2, 8)), _frame((3, 10)))
    assert lab.outcome == "moved"


def test_moved_object_invisible_in_both_images_is_identical():
    lab = _label(_state(obj_x=1.0), _state(obj_x=1.5), _frame(), _frame())
    assert lab.outcome == "identical" and not lab.mask1.any() and not lab.mask2.any()


def test_nothing_changed_is_identical_with_empty_masks():
    lab = _label(_state(), _state(), _frame((2, 8)), _frame((2, 8)))
    assert lab.outcome == "identical" and not lab.ambiguous and not lab.mask1.any()


def test_robot_difference_near_the_tolerance_is_flagged_ambiguous():
    lab = _label(_state(0.0), _state(0.008), _frame(), _frame())
    assert lab.outcome == "identical" and lab.ambiguous
    assert any("near the tolerance" in r for r in lab.reasons)


def test_different_state_with_unchanged_pixels_is_flagged_ambiguous():
    lab = _label(_state(0.0), _state(0.5), _frame(), _frame())
    assert lab.outcome == "different" and lab.ambiguous


def test_moved_object_whose_pixels_barely_change_is_flagged_ambiguous():
    lab = _label(_state(obj_x=1.0), _state(obj_x=1.05), _frame((2, 8)), _frame((2, 8)))
    assert lab.outcome == "moved" and lab.ambiguous


def test_changed_fraction_ignores_one_pixel_edge_slivers():
    a = np.zeros((H, W, 3), np.uint8)
    b = a.copy()
    b[:, 5] = 255  # a one-pixel-wide line
    assert changed_fraction(a, b, 12) == 0.0
    b[4:12, 4:12] = 255
    assert changed_fraction(a, b, 12) > 0.05


def test_quaternion_angle_is_zero_for_equal_and_sign_flipped_quaternions():
    q = (0.6, 0.0, 0.0, 0.8)
    assert quat_angle_deg(q, q) < 1e-3
    assert quat_angle_deg(q, tuple(-v for v in q)) < 1e-3


@settings(max_examples=200, deadline=None)
@given(pan=st.floats(0.0, 0.05), obj_dx=st.floats(0.0, 0.05),
       cols1=st.sampled_from([None, (2, 8), (12, 18)]), cols2=st.sampled_from([None, (2, 8), (3, 10)]))
def test_state_verdict_never_rules_out_the_label_the_pixels_give(pan, obj_dx, cols1, cols2):
    s1, s2 = _state(0.0, 1.0), _state(pan, 1.0 + obj_dx)
    lab = _label(s1, s2, _frame(cols1), _frame(cols2))
    verdict = state_verdict(s1, s2, LabelConfig())
    assert lab.outcome in verdict.possible
    assert lab.ambiguous or not verdict.robot_ambiguous
