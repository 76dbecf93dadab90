"""Tracking-benchmark metrics against synthetic trajectories with known answers."""

from types import SimpleNamespace

import numpy as np
import pytest

from teleopit_envs.math import quat as qm
from teleopit_envs.motion.dataset import windows
from teleopit_envs.tracking import metrics as mt
from teleopit_envs.tracking.state import ANCHOR_INDEX

B = 14
Z = np.array([0.0, 0.0, 1.0])


def random_pose(rng, n=3):
    """(N, B, 3) link positions around an anchor at ~1 m height, and (N, 4) anchor orientations (tilted, yawed)."""
    pos = rng.normal(0.0, 0.3, (n, B, 3)) + np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), 0.8])
    quat = qm.normalize(rng.normal(0.0, 1.0, (n, 4)))
    return pos, quat


def rotate_about_z(pos, quat, theta, pivot):
    """World rotation about the vertical axis through ``pivot`` by ``theta``."""
    rz = qm.from_axis_angle(Z, np.array(theta))
    return pivot + qm.apply(rz, pos - pivot), qm.multiply(np.broadcast_to(rz, quat.shape), quat)


def test_mpjpe_zero_for_identical_pose():
    pos, quat = random_pose(np.random.default_rng(0))
    np.testing.assert_allclose(mt.mpjpe(pos, quat, pos, quat), 0.0, atol=1e-12)


def test_constant_horizontal_offset():
    """A rigid horizontal shift: MPJPE 0 (aligned away), root position error = |d|."""
    pos, quat = random_pose(np.random.default_rng(1))
    d = np.array([0.3, -0.4, 0.0])
    robot = pos + d
    np.testing.assert_allclose(mt.mpjpe(robot, quat, pos, quat), 0.0, atol=1e-12)
    np.testing.assert_allclose(mt.root_pos_error(robot[:, ANCHOR_INDEX], pos[:, ANCHOR_INDEX]), 0.5, atol=1e-12)
    np.testing.assert_allclose(mt.root_ori_error(quat, quat), 0.0, atol=1e-6)


def test_constant_vertical_offset_counts():
    """Heights stay absolute in the heading frame: a 0.1 m drop of every link is an MPJPE of 0.1 m."""
    pos, quat = random_pose(np.random.default_rng(2))
    robot = pos - np.array([0.0, 0.0, 0.1])
    np.testing.assert_allclose(mt.mpjpe(robot, quat, pos, quat), 0.1, atol=1e-12)
    np.testing.assert_allclose(mt.root_pos_error(robot[:, ANCHOR_INDEX], pos[:, ANCHOR_INDEX]), 0.1, atol=1e-12)


def test_one_link_offset_is_averaged_over_14():
    pos, quat = random_pose(np.random.default_rng(3))
    robot = pos.copy()
    robot[:, 13] += np.array([0.0, 0.14, 0.0])  # one wrist, 0.14 m
    # the wrist moves in world y; in the heading frame the distance is the same 0.14 m
    np.testing.assert_allclose(mt.mpjpe(robot, quat, pos, quat), 0.01, atol=1e-12)


@pytest.mark.parametrize("theta", [0.3, -1.2, 2.5])
def test_constant_yaw(theta):
    """The robot turned about z by theta: MPJPE 0 (heading removed), root orientation error = |theta|."""
    pos, quat = random_pose(np.random.default_rng(4))
    pivot = pos[:, ANCHOR_INDEX : ANCHOR_INDEX + 1]
    robot, robot_q = rotate_about_z(pos, quat, theta, pivot)
    np.testing.assert_allclose(mt.mpjpe(robot, robot_q, pos, quat), 0.0, atol=1e-9)
    np.testing.assert_allclose(mt.root_ori_error(robot_q, quat), abs(theta), atol=1e-6)
    np.testing.assert_allclose(mt.root_pos_error(robot[:, ANCHOR_INDEX], pos[:, ANCHOR_INDEX]), 0.0, atol=1e-12)


def test_root_orientation_known_tilt():
    q = qm.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.array([0.7]))
    np.testing.assert_allclose(mt.root_ori_error(q, np.array([[1.0, 0, 0, 0]])), 0.7, atol=1e-7)
    np.testing.assert_allclose(mt.root_ori_error(-q, np.array([[1.0, 0, 0, 0]])), 0.7, atol=1e-7)  # q and -q agree


def test_root_velocity_error_known():
    ident = np.array([[1.0, 0, 0, 0]])
    v_ref = np.array([[1.0, 0.2, 0.0]])
    v = v_ref + np.array([[0.0, 0.0, -0.5]])
    np.testing.assert_allclose(mt.root_lin_vel_error_b(ident, v, ident, v_ref), 0.5, atol=1e-12)


def test_root_velocity_error_is_in_the_body_frame():
    """Same forward speed in each body's own frame (robot turned 90 deg): 0 in the body frame, not in the world."""
    ident = np.array([[1.0, 0, 0, 0]])
    turned = qm.from_axis_angle(Z, np.array([np.pi / 2]))
    v_ref, v = np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]])
    np.testing.assert_allclose(mt.root_lin_vel_error_b(turned, v, ident, v_ref), 0.0, atol=1e-12)
    assert np.linalg.norm(v - v_ref) == pytest.approx(np.sqrt(2))


@pytest.mark.parametrize("theta", [0.0, 0.5, np.pi / 2, 2.0, -2.9, np.pi])
def test_heading_alignment_invariance(theta):
    """A reference rotated about any vertical axis (and shifted) gives the same, non-zero, MPJPE."""
    rng = np.random.default_rng(5)
    ref, ref_q = random_pose(rng)
    robot = ref + rng.normal(0.0, 0.05, ref.shape)
    robot_q = qm.normalize(ref_q + rng.normal(0.0, 0.05, ref_q.shape))
    base = mt.mpjpe(robot, robot_q, ref, ref_q)
    assert np.all(base > 0.01)
    pivot = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), 0.0])
    ref2, ref2_q = rotate_about_z(ref, ref_q, theta, pivot)
    np.testing.assert_allclose(mt.mpjpe(robot, robot_q, ref2 + np.array([1.0, -2.0, 0.0]), ref2_q), base, atol=1e-9)


def test_heading_frame_positions_hand_computed():
    """Anchor at (1, 2, 0.9) facing +y: a point 0.5 m ahead of it at 1 m height is (0.5, 0, 1)."""
    q = qm.from_axis_angle(Z, np.array([np.pi / 2]))
    p = np.array([[[1.0, 2.5, 1.0]]])
    out = mt.heading_frame_positions(p, np.array([[1.0, 2.0, 0.9]]), q)
    np.testing.assert_allclose(out, [[[0.5, 0.0, 1.0]]], atol=1e-12)


@pytest.mark.parametrize(
    "k,n,lo,hi", [(8, 10, 0.490, 0.943), (0, 10, 0.0, 0.278), (10, 10, 0.722, 1.0), (5, 10, 0.237, 0.763), (1, 2, 0.095, 0.905)]
)
def test_wilson_interval_known_values(k, n, lo, hi):
    got = mt.wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=1e-3)


def test_wilson_interval_edges():
    assert mt.wilson_interval(0, 0) is None
    with pytest.raises(ValueError):
        mt.wilson_interval(3, 2)


def test_survived_steps_sr_and_survival():
    term = np.zeros((10, 3), bool)
    term[4, 0] = True  # terminates at step 5: survived 4
    term[9, 1] = True  # at the last step: survived 9, not a success
    term[6:, 0] = True  # later rows do not matter
    s = mt.survived_steps(term)
    np.testing.assert_array_equal(s, [4, 9, 10])
    assert mt.success_rate(s, 10) == pytest.approx(1 / 3)
    assert mt.survival(s, 10) == pytest.approx((0.4 + 0.9 + 1.0) / 3)
    assert mt.success_rate(np.array([]), 10) is None
    assert mt.mean_or_none(np.array([np.nan])) is None


def clips(*durations):
    return [SimpleNamespace(duration=d) for d in durations]


@pytest.mark.parametrize(
    "duration,stride,expected",
    [(25.0, 10.0, 2), (25.0, 5.0, 4), (25.0, 2.5, 7), (30.0, 10.0, 3), (10.0, 10.0, 1), (9.99, 10.0, 0), (19.99, 3.0, 4)],
)
def test_window_counts(duration, stride, expected):
    """floor((D - H) / S) + 1 windows of H = 10 s (none when D < H)."""
    independent = int(np.floor((duration - 10.0) / stride + 1e-9)) + 1 if duration >= 10.0 else 0
    assert independent == expected
    assert len(windows(clips(duration), 10.0, stride)) == expected


def test_short_window_never_counted():
    wins = windows(clips(9.98, 12.0, 4.0), 10.0, 10.0)
    assert [(w.clip_index, w.start_s) for w in wins] == [(1, 0.0)]
    for w in windows(clips(33.3, 21.0), 10.0, 2.0):
        assert w.start_s + w.length_s <= [33.3, 21.0][w.clip_index] + 1e-9
