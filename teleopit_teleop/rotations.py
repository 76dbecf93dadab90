"""Old teleop names for :mod:`teleopit_envs.math.quat`, the one rotation vocabulary: new code imports that.

Kept so that old imports keep working; each name is a quat.py function or one composition of them,
with the same values as before. These take array-like input and normalise quaternions
(:func:`~teleopit_envs.math.quat.unit`: ValueError on a zero norm), as device data needs:

=====================================  ==================================================
``quat_normalize(q)``                  ``qm.unit(q)``
``quat_mul(a, b)``, ``quat_conj(q)``   ``qm.multiply``, ``qm.conjugate`` (as float64)
``quat_from_axis_angle(axis, a)``      ``qm.from_axis_angle(axis / |axis|, a)``
``quat_to_matrix(q)``                  ``qm.to_matrix(qm.unit(q))``
``quat_rotate(q, v)``                  ``qm.apply(qm.unit(q), v)``
``matrix_to_quat``                     ``qm.from_matrix``
``yaw_of_matrix``, ``rot_z``           ``qm.yaw_from_matrix``, ``qm.matrix_from_yaw``
=====================================  ==================================================
"""

from __future__ import annotations

import numpy as np

from teleopit_envs.math import quat as qm

matrix_to_quat = qm.from_matrix
quat_normalize = qm.unit
yaw_of_matrix = qm.yaw_from_matrix
rot_z = qm.matrix_from_yaw


def _f64(x) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


def quat_mul(q1, q2) -> np.ndarray:
    """``qm.multiply(q1, q2)``: apply ``q2`` first, then ``q1``."""
    return qm.multiply(_f64(q1), _f64(q2))


def quat_conj(quat) -> np.ndarray:
    """``qm.conjugate(quat)``."""
    return qm.conjugate(_f64(quat))


def quat_from_axis_angle(axis, angle) -> np.ndarray:
    """``qm.from_axis_angle`` about ``axis`` (..., 3), normalised here."""
    axis = _f64(axis)
    return qm.from_axis_angle(axis / np.linalg.norm(axis, axis=-1, keepdims=True), _f64(angle))


def quat_to_matrix(quat) -> np.ndarray:
    """``qm.to_matrix(qm.unit(quat))``."""
    return qm.to_matrix(qm.unit(quat))


def quat_rotate(quat, vec) -> np.ndarray:
    """``qm.apply(qm.unit(quat), vec)``."""
    return qm.apply(qm.unit(quat), _f64(vec))
