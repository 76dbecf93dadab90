"""Tracking JSON -> typed frames, and the Unity -> Z-up conversion on constructed frames."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from teleopit_envs.math import quat as qm
from teleopit_teleop.bridge.tracking import TrackingError, encode_tracking, parse_tracking
from teleopit_teleop.frames import (
    UNITY_TO_ZUP,
    unity_pos_to_zup,
    unity_quat_xyzw_to_zup_wxyz,
    unity_to_xr_frame,
    zup_quat_wxyz_to_unity_xyzw,
)


def _pose(p, q_xyzw=(0.0, 0.0, 0.0, 1.0)):
    return ",".join(str(v) for v in (*p, *q_xyzw))


def constructed_tracking() -> dict:
    """A hand-written Tracking object with known Unity values."""
    s = math.sin(math.radians(45.0) / 2)
    c = math.cos(math.radians(45.0) / 2)
    joints = [{"p": _pose((0.0, 0.9 + 0.01 * i, -0.1 * (i % 3)))} for i in range(24)]
    hand = {
        "isActive": 1,
        "count": 26,
        "HandJointLocations": [{"p": _pose((0.2, 1.0, 0.01 * i)), "s": 15, "r": 0.01} for i in range(26)],
    }
    return {
        # head 1.6 m up, 0.3 m in front (Unity -Z), yawed 45 deg left about Unity +Y
        "Head": {"pose": _pose((0.1, 1.6, -0.3), (0.0, s, 0.0, c)), "status": 1},
        "Body": {"joints": joints},
        "Hand": {"leftHand": hand, "rightHand": dict(hand, isActive=0)},
        "Controller": {
            "left": {
                "pose": _pose((-0.2, 1.0, -0.2)),
                "axisX": 0.5,
                "axisY": -0.25,
                "grip": 1.0,
                "trigger": 0.3,
                "axisClick": True,
                "primaryButton": True,
                "secondaryButton": False,
                "menuButton": False,
            },
            "right": {"pose": _pose((0.2, 1.0, -0.2)), "trigger": 1.0},
        },
        "timeStampNs": 1732613222842776064,
    }


def test_matrix_is_the_documented_one_and_a_rotation():
    np.testing.assert_array_equal(UNITY_TO_ZUP, [[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    assert np.linalg.det(UNITY_TO_ZUP) == pytest.approx(1.0)


def test_axes_map_as_documented():
    # Unity up (+Y) -> +Z; Unity back (+Z) -> -Y; right stays right.
    np.testing.assert_allclose(unity_pos_to_zup([0, 1, 0]), [0, 0, 1])
    np.testing.assert_allclose(unity_pos_to_zup([0, 0, 1]), [0, -1, 0])
    np.testing.assert_allclose(unity_pos_to_zup([1, 0, 0]), [1, 0, 0])


def test_constructed_frame_converts():
    frame = unity_to_xr_frame(parse_tracking(constructed_tracking()))
    assert frame.timestamp_ns == 1732613222842776064
    np.testing.assert_allclose(frame.head_pos_w, [0.1, 0.3, 1.6])
    # 45 deg about Unity +Y (up) is 45 deg about project +Z (yaw left), w first.
    expected = qm.from_axis_angle(np.array([0.0, 0.0, 1.0]), math.radians(45.0))
    np.testing.assert_allclose(frame.head_quat_w, expected, atol=1e-12)
    # Headset forward (Unity -Z) maps to +Y, then yaw 45 deg left: (-sin45, cos45, 0).
    fwd = qm.apply(frame.head_quat_w, np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(fwd, [-math.sqrt(0.5), math.sqrt(0.5), 0.0], atol=1e-12)
    assert frame.body_joint_pos_w.shape == (24, 3) and frame.body_quat_w.shape == (24, 4)
    np.testing.assert_allclose(frame.body_joint_pos_w[4], [0.0, 0.1, 0.94])
    assert frame.left_hand.is_active and frame.right_hand is None  # isActive 0: an absent hand
    assert frame.left_hand.joint_pos_w.shape == (26, 3)
    np.testing.assert_allclose(frame.left_hand.joint_pos_w[3], [0.2, -0.03, 1.0])
    lc = frame.left_controller
    assert (lc.axis_x, lc.axis_y, lc.grip, lc.trigger) == (0.5, -0.25, 1.0, 0.3)
    assert lc.axis_click and lc.primary_button and not lc.menu_button
    np.testing.assert_allclose(lc.pos_w, [-0.2, 0.2, 1.0])
    assert frame.right_controller.trigger == 1.0
    assert not frame.body_joint_pos_w.flags.writeable


def test_rotation_conjugation_matches_matrix_form():
    rng = np.random.default_rng(3)
    q_xyzw = rng.normal(size=(50, 4))
    q_w, valid = unity_quat_xyzw_to_zup_wxyz(q_xyzw)
    assert valid.all()
    q_u = q_xyzw / np.linalg.norm(q_xyzw, axis=-1, keepdims=True)
    r_u = qm.to_matrix(q_u[:, [3, 0, 1, 2]])
    np.testing.assert_allclose(qm.to_matrix(q_w), UNITY_TO_ZUP @ r_u @ UNITY_TO_ZUP.T, atol=1e-12)
    back = zup_quat_wxyz_to_unity_xyzw(q_w)
    np.testing.assert_allclose(np.abs(np.sum(back * q_u, axis=-1)), 1.0, atol=1e-12)


def test_value_as_json_string_or_object_parse_the_same():
    obj = constructed_tracking()
    a = parse_tracking(obj)
    b = parse_tracking(json.dumps(obj))
    np.testing.assert_array_equal(a.body_pose7_u, b.body_pose7_u)


def test_encode_parse_round_trip(short_session):
    tr = short_session.frames[10]
    back = parse_tracking(json.dumps(encode_tracking(tr)))
    np.testing.assert_allclose(back.body_pose7_u, tr.body_pose7_u, atol=1e-6)
    np.testing.assert_allclose(back.right_hand.joints_pose7_u, tr.right_hand.joints_pose7_u, atol=1e-6)


def test_absent_sections_are_none():
    tr = parse_tracking({"Head": {"pose": _pose((0, 1.6, 0))}, "timeStampNs": 5})
    assert tr.body_pose7_u is None and tr.left_hand is None and tr.right_controller is None
    assert tr.timestamp_ns == 5


def _mutated(path, value):
    obj = copy.deepcopy(constructed_tracking())
    target = obj
    for key in path[:-1]:
        target = target[key]
    if value is _DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return obj


_DELETE = object()


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        ("{not json", "not_json"),
        ("[1, 2]", "bad_field"),
        (_mutated(("Body", "joints"), [{"p": _pose((0, 0, 0))}] * 23), "missing_joints"),
        (_mutated(("Body", "joints"), {"0": _pose((0, 0, 0))}), "missing_joints"),
        (_mutated(("Controller", "left", "grip"), 10**400), "out_of_range"),
        (_mutated(("Head", "pose"), [10**400, 0, 0, 0, 0, 0, 1]), "out_of_range"),
        (_mutated(("Head", "pose"), "1" * 400 + ",0,0,0,0,0,1"), "bad_pose"),
        (_mutated(("timeStampNs",), 10**400), "bad_timestamp"),
        (_mutated(("timeStampNs",), -1), "bad_timestamp"),
        (_mutated(("Hand", "leftHand", "HandJointLocations"), [{"p": _pose((0, 0, 0))}] * 25), "missing_joints"),
        (_mutated(("Head", "pose"), "1,2,3"), "bad_pose"),
        (_mutated(("Head", "pose"), "a,b,c,d,e,f,g"), "bad_pose"),
        (_mutated(("Head", "pose"), 12), "bad_pose"),
        (_mutated(("Head", "pose"), "NaN,0,0,0,0,0,1"), "non_finite"),
        (_mutated(("Body", "joints", 3, "p"), "0,inf,0,0,0,0,1"), "non_finite"),
        (json.dumps(constructed_tracking()).replace('"axisX": 0.5', '"axisX": NaN'), "non_finite"),
        (_mutated(("Controller", "left", "grip"), "strong"), "bad_field"),
        (_mutated(("Controller",), []), "bad_field"),
    ],
)
def test_bad_tracking_is_rejected_with_reason(payload, reason):
    with pytest.raises(TrackingError) as info:
        parse_tracking(payload)
    assert info.value.reason == reason


def test_zero_quaternions_mark_parts_untracked():
    obj = constructed_tracking()
    obj["Head"]["pose"] = "0.0,0.0,0.0,0.0,-0.0,0.0,0.0"  # what the headset sends when untracked
    obj["Body"]["joints"][5]["p"] = "0,0,0,0,0,0,0"
    obj["Hand"]["leftHand"]["HandJointLocations"][7]["p"] = "0,0,0,0,0,0,0"
    frame = unity_to_xr_frame(parse_tracking(obj))
    assert frame.head_pos_w is None and frame.body_joint_pos_w is None
    assert frame.left_hand is not None and not frame.left_hand.is_active
    np.testing.assert_allclose(np.linalg.norm(frame.left_hand.joint_quat_w, axis=-1), 1.0)


def test_fuzz_tracking_parser_only_raises_tracking_error():
    rng = np.random.default_rng(7)
    text = json.dumps(constructed_tracking())
    for _ in range(400):
        chars = list(text)
        for _ in range(int(rng.integers(1, 6))):
            i = int(rng.integers(0, len(chars)))
            chars[i] = chr(int(rng.integers(32, 127)))
        try:
            tr = parse_tracking("".join(chars))
            unity_to_xr_frame(tr)
        except TrackingError:
            pass
