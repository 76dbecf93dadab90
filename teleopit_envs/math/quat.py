"""Batched quaternion and rotation helpers, (w, x, y, z), broadcasting over leading axes: the project's one
rotation vocabulary.

Conventions: ``q`` rotates vectors from its body frame to the world frame,
``apply(q, v) = R(q) v``; ``apply_inverse(q, v) = R(q)^T v``. The helpers take unit quaternions as
given (no normalisation, so the env's arithmetic stays fixed); :func:`unit` normalises device data.

Two 6-D rotation layouts, both the first two columns of ``R`` (Zhou et al. 2019), are on-disk contracts:

* ``sixd_rowmajor`` (:func:`to_sixd_rowmajor`, :func:`matrix_to_sixd_rowmajor`): ``R[:, :2]`` read row by
  row, ``(r00, r01, r10, r11, r20, r21)``; the tracking observation's layout (trained policies).
* ``sixd_colmajor`` (:func:`matrix_to_sixd_colmajor`, :func:`sixd_colmajor_to_matrix`): column by column,
  ``(r00, r10, r20, r01, r11, r21)``; the LeRobot policy action's layout.

Yaw (the project's one word for heading, ``psi``): the angle about +Z of the body x axis projected on the
ground, :func:`yaw` of a quaternion, :func:`yaw_from_matrix` of a matrix; a rotation by ``psi`` about +Z is
:func:`from_yaw` (quaternion) or :func:`matrix_from_yaw` (matrix), and :func:`yaw_quat` is ``q``'s yaw part.
A *heading frame* (the metrics' MPJPE, the policy action's planar displacement, the reference alignment) is
the frame turned by ``psi`` about +Z.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12


def normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4)."""
    return q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), _EPS)


def unit(q) -> np.ndarray:
    """Unit quaternions (..., 4) as float64 from array-like device data (:func:`normalize`'s values).

    Raises:
        ValueError: a quaternion has (near) zero norm (< 1e-9).
    """
    q = np.asarray(q, dtype=np.float64)
    if np.any(np.linalg.norm(q, axis=-1) < 1e-9):
        raise ValueError("cannot normalize a zero-norm quaternion")
    return normalize(q)


_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def conjugate(q: np.ndarray) -> np.ndarray:
    """(..., 4) conjugate (the inverse of a unit quaternion)."""
    return q * _CONJ


def _stack_last(*xs: np.ndarray) -> np.ndarray:
    """``np.stack(xs, axis=-1)`` with less per-call overhead (the same array)."""
    return np.concatenate([x[..., None] for x in xs], axis=-1)


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (..., 4)."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return _stack_last(
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (broadcasting; faster than ``np.cross`` for small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return _stack_last(a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def apply(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by ``q`` (..., 4): ``R(q) v``."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * cross(u, v)
    return v + w * t + cross(u, t)


def apply_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(q)^T v`` (..., 3)."""
    return apply(conjugate(q), v)


def to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of unit quaternions."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        (
            np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)), axis=-1),
            np.stack((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)), axis=-1),
            np.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), axis=-1),
        ),
        axis=-2,
    )


def from_matrix(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` with ``w >= 0`` from rotation matrices (Shepperd).

    For each matrix the largest of ``(tr, R00, R11, R22)`` picks the numerically safe
    branch; all four branches are computed and the right one selected.
    """
    rot = np.asarray(rot, dtype=np.float64)
    m = rot.reshape(-1, 3, 3)
    r00, r01, r02 = m[:, 0, 0], m[:, 0, 1], m[:, 0, 2]
    r10, r11, r12 = m[:, 1, 0], m[:, 1, 1], m[:, 1, 2]
    r20, r21, r22 = m[:, 2, 0], m[:, 2, 1], m[:, 2, 2]
    tr = r00 + r11 + r22
    s0 = 2.0 * np.sqrt(np.maximum(1.0 + tr, 1e-12))
    s1 = 2.0 * np.sqrt(np.maximum(1.0 + r00 - r11 - r22, 1e-12))
    s2 = 2.0 * np.sqrt(np.maximum(1.0 + r11 - r00 - r22, 1e-12))
    s3 = 2.0 * np.sqrt(np.maximum(1.0 + r22 - r00 - r11, 1e-12))
    cands = np.stack(
        [
            np.stack([0.25 * s0, (r21 - r12) / s0, (r02 - r20) / s0, (r10 - r01) / s0], -1),
            np.stack([(r21 - r12) / s1, 0.25 * s1, (r01 + r10) / s1, (r02 + r20) / s1], -1),
            np.stack([(r02 - r20) / s2, (r01 + r10) / s2, 0.25 * s2, (r12 + r21) / s2], -1),
            np.stack([(r10 - r01) / s3, (r02 + r20) / s3, (r12 + r21) / s3, 0.25 * s3], -1),
        ],
        axis=1,
    )
    case = np.argmax(np.stack([tr, r00, r11, r22], axis=-1), axis=-1)
    out = cands[np.arange(m.shape[0]), case]
    out /= np.linalg.norm(out, axis=-1, keepdims=True)
    out *= np.where(out[:, :1] < 0.0, -1.0, 1.0)
    return out.reshape(rot.shape[:-2] + (4,))


def matrix_to_sixd_rowmajor(mat: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 6): ``R[:, :2].reshape(-1)`` = (r00, r01, r10, r11, r20, r21) (the observation's layout)."""
    return mat[..., :, :2].reshape(*mat.shape[:-2], 6)


def to_sixd_rowmajor(q: np.ndarray) -> np.ndarray:
    """(..., 6) first two columns of R(q), row-major (``matrix_to_sixd_rowmajor(to_matrix(q))``, the same operations)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (6,), dtype=np.result_type(q.dtype, 2))
    out[..., 0] = 1 - 2 * (y * y + z * z)
    out[..., 1] = 2 * (x * y - w * z)
    out[..., 2] = 2 * (x * y + w * z)
    out[..., 3] = 1 - 2 * (x * x + z * z)
    out[..., 4] = 2 * (x * z - w * y)
    out[..., 5] = 2 * (y * z + w * x)
    return out


def matrix_to_sixd_colmajor(rot: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 6): first column then second column, (r00, r10, r20, r01, r11, r21) (the LeRobot action's)."""
    return np.concatenate([rot[..., :, 0], rot[..., :, 1]], axis=-1)


def sixd_colmajor_to_matrix(sixd: np.ndarray) -> np.ndarray:
    """(..., 6) column-major 6-D -> (..., 3, 3) by Gram-Schmidt (the exact inverse for valid input)."""
    a1, a2 = sixd[..., 0:3], sixd[..., 3:6]
    b1 = a1 / np.linalg.norm(a1, axis=-1, keepdims=True)
    a2 = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    b2 = a2 / np.linalg.norm(a2, axis=-1, keepdims=True)
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1)


def angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle of ``q`` in [0, pi] (...,)."""
    return 2.0 * np.arccos(np.clip(np.abs(q[..., 0]) / np.maximum(np.linalg.norm(q, axis=-1), _EPS), 0.0, 1.0))


def geodesic_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between two orientations, ``2 acos |<a, b>|`` in [0, pi] (...,)."""
    p = a * b
    dot = np.abs(p[..., 0] + p[..., 1] + p[..., 2] + p[..., 3])  # = np.sum(p, axis=-1) (sequential for 4 terms), faster
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def from_axis_angle(axis: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Quaternion of a rotation by ``theta`` about unit ``axis`` (..., 3)."""
    half = 0.5 * np.asarray(theta)[..., None]
    return np.concatenate((np.cos(half), np.sin(half) * axis), axis=-1)


def from_rotvec(rv: np.ndarray) -> np.ndarray:
    """Quaternion from a rotation vector (..., 3)."""
    theta = np.linalg.norm(rv, axis=-1)
    axis = rv / np.maximum(theta, _EPS)[..., None]
    return from_axis_angle(axis, theta)


def to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, angle in [0, pi]) of unit quaternions (..., 3)."""
    q = np.where(q[..., :1] < 0, -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1)
    theta = 2.0 * np.arctan2(s, q[..., 0])
    scale = np.where(s > 1e-9, theta / np.maximum(s, _EPS), 2.0)
    return q[..., 1:] * scale[..., None]


def from_euler_xyz(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Quaternion of R = Rz(yaw) Ry(pitch) Rx(roll) (extrinsic x, y, z)."""
    qx = from_axis_angle(np.array([1.0, 0.0, 0.0]), roll)
    qy = from_axis_angle(np.array([0.0, 1.0, 0.0]), pitch)
    qz = from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw)
    return multiply(qz, multiply(qy, qx))


def yaw(q: np.ndarray) -> np.ndarray:
    """Heading angle of the body x-axis projected on the ground plane (...,)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_from_matrix(rot: np.ndarray) -> np.ndarray:
    """Heading ``psi = atan2(R[1, 0], R[0, 0])`` (...,) of rotation matrices (..., 3, 3) (Z-up; :func:`yaw` of R's quaternion)."""
    rot = np.asarray(rot, dtype=np.float64)
    return np.arctan2(rot[..., 1, 0], rot[..., 0, 0])


def matrix_from_yaw(angle) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about +Z by ``angle`` (...,) radians."""
    angle = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    zero, one = np.zeros_like(angle), np.ones_like(angle)
    return np.stack(
        [np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1), np.stack([zero, zero, one], -1)],
        axis=-2,
    )


def from_yaw(angle) -> np.ndarray:
    """Quaternions (..., 4) of rotations about +Z by ``angle`` (...,) radians: ``(cos(a/2), 0, 0, sin(a/2))``."""
    half = np.asarray(angle, dtype=np.float64) / 2
    out = np.zeros(half.shape + (4,))
    out[..., 0] = np.cos(half)
    out[..., 3] = np.sin(half)
    return out


def yaw_quat(q: np.ndarray) -> np.ndarray:
    """The pure-yaw part of ``q`` (..., 4): the rotation by :func:`yaw` of ``q`` about +Z."""
    psi = yaw(q)
    return from_axis_angle(np.array([0.0, 0.0, 1.0]), psi)


def gravity_in_frame(q: np.ndarray) -> np.ndarray:
    """Unit gravity direction (0, 0, -1) expressed in the frame of ``q`` (..., 3)."""
    return apply_inverse(q, np.broadcast_to(np.array([0.0, 0.0, -1.0]), q.shape[:-1] + (3,)))


def tilt_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between the gravity directions seen in frames ``a`` and ``b`` (... ,): roll/pitch only."""
    a, b = np.broadcast_arrays(a, b)
    g = gravity_in_frame(np.stack((a, b)))  # both frames in one rotation (the same element-wise operations)
    p = g[0] * g[1]
    return np.arccos(np.clip(p[..., 0] + p[..., 1] + p[..., 2], -1.0, 1.0))  # = np.sum(p, axis=-1), sequential


def slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation between unit quaternions (shortest path), ``t`` (...,) in [0, 1]."""
    t = np.asarray(t, dtype=float)[..., None]
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    small = sin_theta < 1e-6
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / np.where(small, 1.0, sin_theta))
    wb = np.where(small, t, np.sin(t * theta) / np.where(small, 1.0, sin_theta))
    return normalize(wa * a + wb * b)


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """Convert (x, y, z, w) to (w, x, y, z)."""
    return np.concatenate((q[..., 3:4], q[..., :3]), axis=-1)


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """Convert (w, x, y, z) to (x, y, z, w)."""
    return np.concatenate((q[..., 1:], q[..., :1]), axis=-1)


def angular_velocity(q_prev: np.ndarray, q_next: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular velocity taking ``q_prev`` to ``q_next`` in ``dt``: log(q_next q_prev^-1) / dt."""
    return to_rotvec(multiply(q_next, conjugate(q_prev))) / dt
