import numpy as np
import pytest
from scipy.spatial.transform import Rotation as R

from teleopit_envs.math import quat as qm

rng = np.random.default_rng(0)


def _rand_q(n):
    return qm.normalize(rng.normal(size=(n, 4)))


def test_matches_scipy():
    q = _rand_q(50)
    v = rng.normal(size=(50, 3))
    rot = R.from_quat(qm.wxyz_to_xyzw(q))
    np.testing.assert_allclose(qm.apply(q, v), rot.apply(v), atol=1e-12)
    np.testing.assert_allclose(qm.apply_inverse(q, v), rot.inv().apply(v), atol=1e-12)
    np.testing.assert_allclose(qm.to_matrix(q), rot.as_matrix(), atol=1e-12)
    b = _rand_q(50)
    prod = R.from_quat(qm.wxyz_to_xyzw(qm.multiply(q, b)))
    np.testing.assert_allclose(prod.as_matrix(), (rot * R.from_quat(qm.wxyz_to_xyzw(b))).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(qm.to_rotvec(q), R.from_quat(qm.wxyz_to_xyzw(q)).as_rotvec(), atol=1e-9)


def test_6d_is_first_two_columns_row_major():
    q = _rand_q(3)
    m = R.from_quat(qm.wxyz_to_xyzw(q)).as_matrix()
    six = qm.to_sixd_rowmajor(q)
    np.testing.assert_allclose(six, np.stack([m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1], m[:, 2, 0], m[:, 2, 1]], 1))
    np.testing.assert_array_equal(qm.matrix_to_sixd_rowmajor(qm.to_matrix(q)), six)


def test_6d_colmajor_is_first_two_columns_column_by_column_and_inverts():
    q = _rand_q(5)
    m = R.from_quat(qm.wxyz_to_xyzw(q)).as_matrix()
    six = qm.matrix_to_sixd_colmajor(m)
    np.testing.assert_array_equal(six, np.stack([m[:, 0, 0], m[:, 1, 0], m[:, 2, 0], m[:, 0, 1], m[:, 1, 1], m[:, 2, 1]], 1))
    np.testing.assert_allclose(qm.sixd_colmajor_to_matrix(six), m, atol=1e-12)
    # Gram-Schmidt: a scaled, skewed pair still gives the rotation
    skewed = np.concatenate([2.0 * m[:, :, 0], 0.5 * m[:, :, 1] + 0.3 * m[:, :, 0]], axis=-1)
    np.testing.assert_allclose(qm.sixd_colmajor_to_matrix(skewed), m, atol=1e-12)


def test_unit_normalises_array_likes_and_rejects_zero():
    np.testing.assert_allclose(qm.unit([2.0, 0.0, 0.0, 0.0]), [1.0, 0.0, 0.0, 0.0])
    q = rng.normal(size=(4, 4)).astype(np.float32)
    out = qm.unit(q)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, qm.normalize(q.astype(np.float64)))
    with pytest.raises(ValueError, match="zero-norm"):
        qm.unit(np.zeros((2, 4)))


def test_yaw_from_matrix_and_matrix_from_yaw():
    psi = rng.uniform(-np.pi, np.pi, 7)
    rz = qm.matrix_from_yaw(psi)
    np.testing.assert_allclose(rz, R.from_euler("z", psi[:, None]).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(qm.yaw_from_matrix(rz), psi, atol=1e-12)
    q = _rand_q(7)
    np.testing.assert_allclose(qm.yaw_from_matrix(qm.to_matrix(q)), qm.yaw(q), atol=1e-12)
    assert qm.matrix_from_yaw(0.3).shape == (3, 3)


def test_euler_yaw_tilt_geodesic():
    q = qm.from_euler_xyz(np.array(0.1), np.array(-0.2), np.array(0.7))
    np.testing.assert_allclose(R.from_quat(qm.wxyz_to_xyzw(q)).as_euler("xyz"), [0.1, -0.2, 0.7], atol=1e-12)
    assert abs(qm.yaw(qm.from_euler_xyz(np.array(0.0), np.array(0.0), np.array(2.5))) - 2.5) < 1e-12
    # Tilt ignores yaw; geodesic does not.
    a = qm.from_euler_xyz(np.array(0.0), np.array(0.0), np.array(0.0))
    b = qm.from_euler_xyz(np.array(0.0), np.array(0.3), np.array(1.2))
    assert abs(qm.tilt_angle(a, b) - 0.3) < 1e-9
    assert qm.geodesic_angle(a, b) > 1.2
    assert abs(qm.geodesic_angle(a, qm.from_euler_xyz(np.array(0.0), np.array(0.0), np.array(1.2))) - 1.2) < 1e-9


def test_slerp_midpoint_and_ends():
    a = qm.from_euler_xyz(np.array(0.0), np.array(0.0), np.array(0.0))
    b = qm.from_euler_xyz(np.array(0.0), np.array(0.0), np.array(1.0))
    np.testing.assert_allclose(qm.slerp(a, b, 0.5), qm.from_euler_xyz(np.array(0.0), np.array(0.0), np.array(0.5)), atol=1e-12)
    np.testing.assert_allclose(qm.slerp(a, b, 1.0), b, atol=1e-12)
    np.testing.assert_allclose(qm.slerp(a, -b, 0.5), qm.from_euler_xyz(np.array(0.0), np.array(0.0), np.array(0.5)), atol=1e-12)


def test_from_matrix_round_trip():
    q = _rand_q(40)
    q = np.where(q[:, :1] < 0, -q, q)
    np.testing.assert_allclose(qm.from_matrix(qm.to_matrix(q)), q, atol=1e-12)


def test_from_yaw_is_the_rotation_about_z():
    psi = rng.uniform(-np.pi, np.pi, 9)
    q = qm.from_yaw(psi)
    np.testing.assert_allclose(qm.to_matrix(q), qm.matrix_from_yaw(psi), atol=1e-12)
    np.testing.assert_allclose(qm.yaw(q), psi, atol=1e-12)
    for a in (0.3, -2.0, 3.1):  # the reference processor's former helper, bit for bit
        np.testing.assert_array_equal(qm.from_yaw(a), np.array([np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)]))
    q = _rand_q(5)
    np.testing.assert_allclose(qm.yaw_quat(q), qm.from_yaw(qm.yaw(q)), atol=1e-15)
