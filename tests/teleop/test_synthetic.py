"""The builtin synthetic operator is a plausible, loopable human."""

from __future__ import annotations

import numpy as np

from teleopit_teleop.frames import unity_to_xr_frame
from teleopit_teleop.skeleton import BODY_INDEX, SMPL_PARENTS
from teleopit_teleop.synthetic import synthetic_operator


def frames_of(session):
    return [unity_to_xr_frame(f) for f in session.frames]


def test_shapes_rate_and_units(builtin_session):
    s = builtin_session
    assert s.rate_hz == 72.0 and len(s.frames) == 1440
    f = unity_to_xr_frame(s.frames[0])
    assert f.body_joint_pos_w.shape == (24, 3) and f.body_quat_w.shape == (24, 4)
    assert f.left_hand.joint_pos_w.shape == (26, 3) and f.right_hand.is_active
    assert f.left_controller is not None


def test_plausible_standing_human(builtin_session):
    frames = frames_of(builtin_session)[::12]
    pos = np.stack([f.body_joint_pos_w for f in frames])  # (T, 24, 3)
    bones = np.linalg.norm(pos[:, 1:] - pos[:, list(SMPL_PARENTS[1:])], axis=-1)
    np.testing.assert_allclose(bones, np.broadcast_to(bones[0], bones.shape), atol=1e-5)  # rigid bones
    head_z = pos[:, BODY_INDEX["head"], 2]
    assert np.all((1.45 < head_z) & (head_z < 1.6))
    feet_z = pos[:, [BODY_INDEX["left_foot"], BODY_INDEX["right_foot"]], 2]
    assert np.all(np.abs(feet_z) < 0.03)
    # The right arm waves above the shoulder at some point; the left one stays low.
    rw, rs = pos[:, BODY_INDEX["right_wrist"], 2], pos[:, BODY_INDEX["right_shoulder"], 2]
    lw, ls = pos[:, BODY_INDEX["left_wrist"], 2], pos[:, BODY_INDEX["left_shoulder"], 2]
    assert (rw > rs + 0.2).any() and (rw < rs).any() and (lw < ls).all()
    # Hands close and open: fingertip-to-palm distance varies.
    tip = np.stack([f.right_hand.joint_pos_w[15] - f.right_hand.joint_pos_w[0] for f in frames])
    d = np.linalg.norm(tip, axis=-1)
    assert d.max() - d.min() > 0.03


def test_head_pose_matches_head_joint_orientation(builtin_session):
    f = unity_to_xr_frame(builtin_session.frames[300])
    np.testing.assert_allclose(np.abs(f.head_quat_w @ f.body_quat_w[BODY_INDEX["head"]]), 1.0, atol=1e-5)


def test_loops_seamlessly(builtin_session):
    first = unity_to_xr_frame(builtin_session.frames[0]).body_joint_pos_w
    last = unity_to_xr_frame(builtin_session.frames[-1]).body_joint_pos_w
    step = np.abs(last - first).max()
    inner = np.abs(unity_to_xr_frame(builtin_session.frames[1]).body_joint_pos_w - first).max()
    assert step < 5 * inner + 1e-3


def test_deterministic():
    a = synthetic_operator(duration_s=0.2)
    b = synthetic_operator(duration_s=0.2)
    np.testing.assert_array_equal(a.frames[5].body_pose7_u, b.frames[5].body_pose7_u)
