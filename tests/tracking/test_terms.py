"""Observation, reward and termination terms against hand-computed values on constructed states."""

import numpy as np
import pytest

from teleopit_envs.math import quat as qm
from teleopit_envs.tracking import observations as ob
from teleopit_envs.tracking import rewards as rw
from teleopit_envs.tracking.config import G1TrackCfg, TerminationCfg
from teleopit_envs.tracking.state import ANCHOR_INDEX, EE_INDICES, HAND_INDICES, ReferenceFrame, RobotState
from teleopit_envs.tracking.terminations import CAUSE_CODES, anchor_orientation_error, termination_cause

rng = np.random.default_rng(3)
B, J = 14, 29


def yawq(a):
    return qm.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.array(a))


def make_robot(pos=None, quat=None, n=1):
    pos = rng.normal(size=(n, B, 3)) * 0.3 + np.array([0, 0, 0.8]) if pos is None else pos
    quat = np.tile([1.0, 0, 0, 0], (n, B, 1)) if quat is None else quat
    z = np.zeros((n, 3))
    return RobotState(
        np.zeros((n, J)),
        np.zeros((n, J)),
        pos,
        quat,
        np.zeros((n, B, 3)),
        np.zeros((n, B, 3)),
        z,
        z,
        np.tile([1.0, 0, 0, 0], (n, 1)),
        np.zeros((n, J)),
        np.zeros((n, J)),
    )


def ref_from(robot):
    return ReferenceFrame(
        robot.joint_pos.copy(),
        robot.joint_vel.copy(),
        robot.body_pos_w.copy(),
        robot.body_quat_w.copy(),
        robot.body_lin_vel_w.copy(),
        robot.body_ang_vel_w.copy(),
    )


def test_dimensions():
    assert ob.POLICY_DIM == 167 and ob.CRITIC_DIM == 299
    s = ob.term_slices()
    assert s["ref_joint_pos"] == slice(0, 29) and s["ref_anchor_ori_b"] == slice(58, 64)
    assert s["projected_gravity"] == slice(154, 157) and s["ref_anchor_height"] == slice(166, 167)


def test_anchor_orientation_6d_and_frames():
    robot = make_robot()
    robot.body_quat_w[:, ANCHOR_INDEX] = yawq(0.5)
    ref = ref_from(robot)
    ref.body_quat_w[:, ANCHOR_INDEX] = yawq(0.8)
    ref.body_lin_vel_w[:, ANCHOR_INDEX] = [1.0, 0.0, 0.0]
    six = ob.ref_anchor_ori_b(robot, ref)[0]
    c, s = np.cos(0.3), np.sin(0.3)  # relative yaw 0.3: R = [[c,-s,0],[s,c,0],[0,0,1]]
    np.testing.assert_allclose(six, [c, -s, s, c, 0, 0], atol=1e-12)
    # Reference anchor velocity (1,0,0) world seen from a torso yawed by 0.5.
    np.testing.assert_allclose(ob.ref_anchor_lin_vel_b(robot, ref)[0], [np.cos(0.5), -np.sin(0.5), 0], atol=1e-12)
    robot.pelvis_quat_w[:] = qm.from_euler_xyz(np.array(0.2), np.array(0.0), np.array(0.0))
    np.testing.assert_allclose(ob.projected_gravity(robot, ref)[0], [0, -np.sin(0.2), -np.cos(0.2)], atol=1e-12)
    np.testing.assert_allclose(ob.ref_anchor_height(robot, ref)[0], [ref.body_pos_w[0, ANCHOR_INDEX, 2]])


def test_anchor_rewards_hand_computed():
    cfg = G1TrackCfg().rewards
    robot = make_robot()
    ref = ref_from(robot)
    ref.body_pos_w[:, ANCHOR_INDEX] += [0.1, 0.0, 0.0]
    e = rw.anchor_pos_error(robot, ref)
    assert e[0] == pytest.approx(0.01)
    assert 0.5 * rw.exp_kernel(e, cfg.anchor_pos.sigma)[0] * 0.02 == pytest.approx(0.5 * np.exp(-0.01 / 0.09) * 0.02)
    ref.body_quat_w[:, ANCHOR_INDEX] = qm.from_axis_angle(np.array([1.0, 0, 0]), np.array(0.3))
    assert rw.anchor_ori_error(robot, ref)[0] == pytest.approx(0.09)


def test_body_terms_reanchored_ignore_horizontal_offset_and_heading():
    robot = make_robot()
    ref = ref_from(robot)
    # Move and turn the whole reference about its anchor: re-anchoring undoes both.
    a = ref.body_pos_w[:, ANCHOR_INDEX].copy()
    q = yawq(1.1)
    ref.body_pos_w[:] = a[:, None] + qm.apply(q, robot.body_pos_w - a[:, None]) + np.array([2.0, -1.0, 0.0])
    ref.body_quat_w[:] = qm.multiply(q, robot.body_quat_w)
    assert rw.body_pos_error(robot, ref)[0] == pytest.approx(0.0, abs=1e-20)
    assert rw.body_ori_error(robot, ref)[0] == pytest.approx(0.0, abs=1e-12)
    assert rw.wrist_palm_error(robot, ref)[0] == pytest.approx(0.0, abs=1e-20)
    # A vertical offset of one non-anchor body is not removed: mean over 14 bodies of 0.1^2.
    ref.body_pos_w[:, 2, 2] += 0.1
    assert rw.body_pos_error(robot, ref)[0] == pytest.approx(0.01 / 14)
    # Anchor height is kept from the reference: lifting the whole reference by 0.2 is an error everywhere.
    ref2 = ref_from(robot)
    ref2.body_pos_w[:] += [0.0, 0.0, 0.2]
    assert rw.body_pos_error(robot, ref2)[0] == pytest.approx(0.04)


def test_wrist_palm_point_hand_computed():
    robot = make_robot()
    ref = ref_from(robot)
    h = HAND_INDICES[0]
    ref.body_quat_w[:, h] = yawq(np.pi / 2)  # left palm point (0.18, -0.025, 0) -> (0.025, 0.18, 0)
    d = np.array([0.025, 0.18, 0.0]) - np.array([0.18, -0.025, 0.0])
    assert rw.wrist_palm_error(robot, ref)[0] == pytest.approx(np.sum(d**2) / 2)


def test_velocity_and_joint_terms_are_means():
    robot = make_robot()
    ref = ref_from(robot)
    ref.body_lin_vel_w[:, 3] = [0.0, 2.0, 0.0]
    ref.body_ang_vel_w[:, 5] = [1.0, 0.0, 0.0]
    ref.joint_pos[:, 4] = 0.3
    ref.joint_vel[:, 0] = 2.0
    assert rw.body_lin_vel_error(robot, ref)[0] == pytest.approx(4.0 / 14)
    assert rw.body_ang_vel_error(robot, ref)[0] == pytest.approx(1.0 / 14)
    assert rw.joint_pos_error(robot, ref)[0] == pytest.approx(0.09 / 29)
    assert rw.joint_vel_error(robot, ref)[0] == pytest.approx(4.0 / 29)


def test_regularisation_terms():
    a = np.zeros((1, 29))
    b = np.zeros((1, 29))
    b[0, 3] = 0.5
    assert rw.action_rate(a, b)[0] == pytest.approx(0.25)
    lo, hi = rw.soft_limits(np.array([[-1.0, 1.0], [0.0, 2.0]]), 0.9)
    np.testing.assert_allclose(lo, [-0.9, 0.1]) and np.testing.assert_allclose(hi, [0.9, 1.9])
    assert rw.joint_limit_violation(np.array([[0.95, 0.0]]), lo, hi)[0] == pytest.approx(0.05 + 0.1)
    assert rw.self_collision_count(np.array([[0.5, 1.5, 3.0, 0.0]]), 1.0)[0] == 2
    assert rw.ankle_acceleration(np.array([[1.0, 2.0, 0.0, 0.0]]))[0] == 5.0


@pytest.mark.parametrize("delta, fires", [(0.249, False), (0.251, True)])
def test_anchor_height_termination_threshold(delta, fires):
    robot = make_robot()
    ref = ref_from(robot)
    ref.body_pos_w[:, ANCHOR_INDEX, 2] += delta
    cause = termination_cause(robot, ref, TerminationCfg())[0]
    assert (cause == CAUSE_CODES["anchor_height"]) == fires


@pytest.mark.parametrize("delta, fires", [(0.249, False), (0.251, True)])
def test_ee_height_termination_threshold(delta, fires):
    for k in EE_INDICES:
        robot = make_robot()
        ref = ref_from(robot)
        ref.body_pos_w[:, k, 2] -= delta
        assert (termination_cause(robot, ref, TerminationCfg())[0] == CAUSE_CODES["ee_height"]) == fires


@pytest.mark.parametrize("mode", ["tilt", "geodesic", "gravity_z"])
def test_orientation_termination_each_mode(mode):
    cfg = TerminationCfg(orientation_mode=mode)
    robot = make_robot()
    ref = ref_from(robot)
    # Pure yaw of 1.5 rad: only the geodesic reading ends the episode.
    ref.body_quat_w[:, ANCHOR_INDEX] = yawq(1.5)
    fired = termination_cause(robot, ref, cfg)[0] == CAUSE_CODES["anchor_orientation"]
    assert fired == (mode == "geodesic")
    # Pitch just below / above the threshold of each reading.
    if mode == "gravity_z":
        # |cos(0) - cos(p)| > 1  <=>  p > pi/2
        below, above = np.pi / 2 - 0.01, np.pi / 2 + 0.01
    else:
        below, above = 0.999, 1.001
    for p, expect in ((below, False), (above, True)):
        ref.body_quat_w[:, ANCHOR_INDEX] = qm.from_axis_angle(np.array([0.0, 1.0, 0]), np.array(p))
        err = anchor_orientation_error(robot, ref, mode)[0]
        assert (err > 1.0) == expect, (mode, p, err)
