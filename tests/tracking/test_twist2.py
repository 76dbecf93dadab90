"""TWIST2's observation slot by slot against hand-built vectors, its torque PD, and its contract."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleopit_envs.tracking import twist2 as tw
from teleopit_envs.tracking.actuation import pd_torque
from teleopit_envs.tracking.state import ReferenceFrame, RobotState

B, J = 14, 29


def quat_axis(axis: str, angle: float) -> np.ndarray:
    i = "xyz".index(axis)
    q = np.zeros(4)
    q[0] = math.cos(angle / 2)
    q[1 + i] = math.sin(angle / 2)
    return q


def reference(
    pelvis_quat: np.ndarray,
    pelvis_pos=(0.1, 0.2, 0.78),
    lin_vel_w=(0.0, 0.0, 0.0),
    ang_vel_w=(0.0, 0.0, 0.0),
    joint_pos: np.ndarray | None = None,
) -> ReferenceFrame:
    """A batch-1 reference with the pelvis (body 0) set; other bodies far away so a wrong index shows."""
    body_pos = np.full((1, B, 3), 9.0)
    body_quat = np.tile(quat_axis("x", 1.0), (1, B, 1))
    lin, ang = np.full((1, B, 3), 7.0), np.full((1, B, 3), -7.0)
    body_pos[0, 0], body_quat[0, 0], lin[0, 0], ang[0, 0] = pelvis_pos, pelvis_quat, lin_vel_w, ang_vel_w
    q = np.arange(J, dtype=float)[None] * 0.01 if joint_pos is None else joint_pos[None]
    return ReferenceFrame(q, np.full((1, J), 5.0), body_pos, body_quat, lin, ang)


def robot(joint_pos: np.ndarray, joint_vel: np.ndarray, gyro=(0.4, -0.8, 1.2), pelvis_quat=None) -> RobotState:
    pq = np.array([1.0, 0, 0, 0]) if pelvis_quat is None else pelvis_quat
    z3 = np.zeros((1, 3))
    return RobotState(
        joint_pos[None],
        joint_vel[None],
        np.zeros((1, B, 3)),
        np.tile([1.0, 0, 0, 0], (1, B, 1)),
        np.zeros((1, B, 3)),
        np.zeros((1, B, 3)),
        z3,
        np.array([gyro]),
        pq[None],
        np.full((1, J), 99.0),
        np.full((1, J), 99.0),
    )


def test_layout_is_35_92_10x127_35():
    assert (tw.MIMIC_DIM, tw.PROPRIO_DIM, tw.FRAME_DIM, tw.OBS_DIM) == (35, 92, 127, 1432)
    assert (tw.CURRENT_MIMIC, tw.PROPRIO, tw.HISTORY, tw.FUTURE_MIMIC) == (
        slice(0, 35),
        slice(35, 127),
        slice(127, 1397),
        slice(1397, 1432),
    )


def test_roll_pitch_formulas():
    assert tw.roll_pitch(quat_axis("x", 0.3)[None])[0] == pytest.approx([0.3, 0.0])
    assert tw.roll_pitch(quat_axis("y", -0.2)[None])[0] == pytest.approx([0.0, -0.2])
    assert tw.roll_pitch(quat_axis("z", 2.0)[None])[0] == pytest.approx([0.0, 0.0], abs=1e-12)  # yaw is not observed


def test_mimic_frame_slots():
    # Yaw 90 deg: world +x velocity is -y in the pelvis frame; world yaw rate 0.5 stays 0.5.
    q = np.linspace(-1, 1, J)
    m = tw.mimic_frame(reference(quat_axis("z", math.pi / 2), lin_vel_w=(1.0, 0.0, 0.3), ang_vel_w=(0.0, 0.0, 0.5), joint_pos=q))
    assert m.shape == (1, 35)
    assert m[0, 0:2] == pytest.approx([0.0, -1.0], abs=1e-12)
    assert m[0, 2] == pytest.approx(0.78)  # pelvis height, absolute
    assert m[0, 3:5] == pytest.approx([0.0, 0.0], abs=1e-12)
    assert m[0, 5] == pytest.approx(0.5)
    assert m[0, 6:] == pytest.approx(q)  # absolute joint positions, not minus the default pose


def test_mimic_velocity_uses_the_full_pelvis_frame_not_the_heading_frame():
    # Pitched 90 deg about y: a world +z velocity is body -x... R_y(90)^T (0,0,1) = (-1, 0, 0).
    m = tw.mimic_frame(reference(quat_axis("y", math.pi / 2), lin_vel_w=(0.0, 0.0, 1.0), ang_vel_w=(1.0, 0.0, 0.0)))
    assert m[0, 0:2] == pytest.approx([-1.0, 0.0], abs=1e-12)  # a heading frame would give (0, 0)
    assert m[0, 5] == pytest.approx(1.0)  # world x angular velocity is the body z axis after the pitch
    assert m[0, 4] == pytest.approx(math.pi / 2)


def test_proprio_slots_scale_zeroed_ankles_and_raw_action():
    q = np.linspace(-0.5, 0.5, J)
    qd = np.arange(J, dtype=float) + 1.0
    last = np.linspace(-20.0, 20.0, J)[None]  # beyond the +-10 clip: kept raw
    p = tw.proprio_frame(robot(q, qd, pelvis_quat=quat_axis("x", 0.1)), np.asarray(tw.DEFAULT_POSE), last)
    assert p.shape == (1, 92)
    assert p[0, 0:3] == pytest.approx([0.1, -0.2, 0.3])  # 0.25 x gyro
    assert p[0, 3:5] == pytest.approx([0.1, 0.0], abs=1e-12)
    assert p[0, 5:34] == pytest.approx(q - np.asarray(tw.DEFAULT_POSE))
    expect_vel = 0.05 * qd
    expect_vel[[4, 5, 10, 11]] = 0.0
    assert p[0, 34:63] == pytest.approx(expect_vel)
    assert p[0, 63:92] == pytest.approx(last[0])


def test_default_pose_values():
    d = np.asarray(tw.DEFAULT_POSE)
    assert d[[0, 3, 4]] == pytest.approx([-0.2, 0.4, -0.2]) and d[[6, 9, 10]] == pytest.approx([-0.2, 0.4, -0.2])
    assert d[16] == 0.4 and d[23] == -0.4 and d[18] == 1.2 and d[25] == 1.2
    assert np.count_nonzero(d) == 10


def test_history_first_frame_fill_oldest_first_without_current():
    obs = tw.Twist2Observation(1, np.zeros(J))
    frames, outs = [], []
    for k in range(13):
        q = np.full(J, 0.01 * k)
        ref_cur = reference(quat_axis("z", 0.0), pelvis_pos=(0, 0, 0.70 + 0.001 * k))  # "tau = (k+1) dt"
        ref_fut = reference(quat_axis("z", 0.0), pelvis_pos=(0, 0, 0.50 + 0.001 * k))  # "tau = k dt"
        r = robot(q, np.zeros(J))
        frames.append(np.concatenate([tw.mimic_frame(ref_cur)[0], tw.proprio_frame(r, np.zeros(J), np.zeros((1, J)))[0]]))
        outs.append(obs(r, ref_cur, ref_fut, np.zeros((1, J))))
    for k, o in enumerate(outs):
        assert o.shape == (1, 1432) and o.dtype == np.float32
        assert o[0, :127] == pytest.approx(frames[k], abs=1e-6)  # this step's frame first
        assert o[0, 1397 + 2] == pytest.approx(0.50 + 0.001 * k, abs=1e-6)  # future slot: the tau = k dt reference
        hist = o[0, 127:1397].reshape(10, 127)
        expected = [frames[max(0, k - 10 + i)] for i in range(10)]  # steps k-10 .. k-1, oldest first, first frame fill
        assert hist == pytest.approx(np.stack(expected), abs=1e-6)
    assert outs[0][0, 127:1397].reshape(10, 127) == pytest.approx(np.tile(frames[0], (10, 1)), abs=1e-6)


def test_history_reset_of_one_row_only():
    obs = tw.Twist2Observation(2, np.zeros(J))

    def both(v: float):
        r1, r2 = robot(np.full(J, v), np.zeros(J)), robot(np.full(J, v + 1), np.zeros(J))
        rr = RobotState(*(np.concatenate([getattr(r1, f), getattr(r2, f)]) for f in RobotState.__dataclass_fields__))
        ref = reference(quat_axis("z", 0.0))
        ref2 = ReferenceFrame(*(np.concatenate([getattr(ref, f)] * 2) for f in ReferenceFrame.__dataclass_fields__))
        return obs(rr, ref2, ref2, np.zeros((2, J)))

    both(0.1)
    obs.reset([1])
    o = both(0.2)
    hist = o[:, 127:1397].reshape(2, 10, 127)
    assert hist[0, -1, 35 + 5] == pytest.approx(0.1)  # row 0 keeps its past
    assert np.allclose(hist[1, :, 35 + 5], 1.2)  # row 1 refilled with its new first frame


def test_pd_torque_hand_values_and_clip():
    tau = pd_torque(
        np.array([[1.0, 0.0]]),
        np.array([[0.5, 0.0]]),
        np.array([[2.0, -3.0]]),
        np.array([100.0, 40.0]),
        np.array([2.0, 5.0]),
        np.array([30.0, 100.0]),
    )
    assert tau[0] == pytest.approx([30.0, 15.0])  # 100*0.5 - 2*2 = 46 -> clipped at 30; 0 - 5*(-3) = 15


def test_gains_and_armature_pairs():
    wrist = [19, 20, 21, 26, 27, 28]
    assert np.asarray(tw.KP_SIM2SIM)[wrist] == pytest.approx(4.0) and np.asarray(tw.KD_SIM2SIM)[wrist] == pytest.approx(0.2)
    assert np.asarray(tw.KP_TRAIN)[wrist] == pytest.approx(40.0) and np.asarray(tw.KD_TRAIN)[wrist] == pytest.approx(5.0)
    c = tw.contract_g1_mjlab()
    assert c.actuation.kp == tw.KP_TRAIN and c.actuation.armature == tw.ARMATURE_TRAIN  # training gains with training armature
    x = tw.contract_twist2_xml()
    assert x.actuation.kp == tw.KP_SIM2SIM and x.actuation.armature is None  # sim2sim gains with the XML's zero wrist armature
    assert c.decimation == 20 and c.control_hz == pytest.approx(50.0)
