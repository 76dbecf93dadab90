"""Unity space -> project space, done once, here.

Unity (as the headset sends it): X right, Y up, Z back, quaternions x, y, z, w.
Project: Z up, quaternions w, x, y, z. Positions map by

    p' = M p,   M = [[1, 0, 0],
                     [0, 0, -1],
                     [0, 1, 0]]

``M`` is a proper rotation (+90 deg about X, det M = 1), so an orientation ``R``
maps to ``R' = M R M^T``; for a quaternion ``q = (w, v)`` that is ``q' = (w, M v)``.
The headset's forward (Unity -Z) becomes +Y, Unity up (+Y) becomes +Z.
Zero-norm quaternions (the headset sends ``0,0,0,0`` for untracked joints) become
identity and mark that part untracked: a body with any such joint is dropped
(``None``), a hand keeps its data with ``is_active = False``.
"""

from __future__ import annotations

import numpy as np

from teleopit_envs.xr.frame import ControllerFrame, HandFrame, XRFrame
from teleopit_envs.xr.tracking import UnityController, UnityHand, UnityTracking

UNITY_TO_ZUP: np.ndarray = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""``M``: project-frame vector = ``M @`` Unity-frame vector."""

_ZERO_NORM = 1e-6


def unity_pos_to_zup(pos_u: np.ndarray) -> np.ndarray:
    """Map Unity positions ``(..., 3)`` to the project frame ``p' = M p``."""
    return np.asarray(pos_u, dtype=np.float64) @ UNITY_TO_ZUP.T


def zup_pos_to_unity(pos_w: np.ndarray) -> np.ndarray:
    """Inverse of :func:`unity_pos_to_zup`: ``p = M^T p'``."""
    return np.asarray(pos_w, dtype=np.float64) @ UNITY_TO_ZUP


def unity_quat_xyzw_to_zup_wxyz(quat_xyzw_u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Map Unity quaternions ``(..., 4)`` (x, y, z, w) to project ones (w, x, y, z).

    Returns:
        ``(quat_wxyz_w, valid)``: unit quaternions ``(..., 4)`` and a ``(...)`` bool mask,
        False where the input had (near) zero norm (those entries are identity).
    """
    q = np.asarray(quat_xyzw_u, dtype=np.float64)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    valid = norm[..., 0] > _ZERO_NORM
    safe = np.where(norm > _ZERO_NORM, q / np.maximum(norm, _ZERO_NORM), np.array([0.0, 0.0, 0.0, 1.0]))
    w = safe[..., 3:4]
    v = safe[..., 0:3] @ UNITY_TO_ZUP.T
    out = np.concatenate([w, v], axis=-1)
    out = np.where(out[..., :1] < 0.0, -out, out)
    return out, valid


def zup_quat_wxyz_to_unity_xyzw(quat_wxyz_w: np.ndarray) -> np.ndarray:
    """Inverse of :func:`unity_quat_xyzw_to_zup_wxyz` for unit quaternions."""
    q = np.asarray(quat_wxyz_w, dtype=np.float64)
    v = q[..., 1:4] @ UNITY_TO_ZUP
    return np.concatenate([v, q[..., 0:1]], axis=-1)


def unity_pose7_to_zup(pose7_u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split and convert ``(..., 7)`` Unity poses into ``(pos_w, quat_w, valid)``."""
    pose7_u = np.asarray(pose7_u, dtype=np.float64)
    quat, valid = unity_quat_xyzw_to_zup_wxyz(pose7_u[..., 3:7])
    return unity_pos_to_zup(pose7_u[..., 0:3]), quat, valid


def zup_to_unity_pose7(pos_w: np.ndarray, quat_w: np.ndarray) -> np.ndarray:
    """Inverse of :func:`unity_pose7_to_zup`: ``(..., 7)`` Unity poses."""
    return np.concatenate([zup_pos_to_unity(pos_w), zup_quat_wxyz_to_unity_xyzw(quat_w)], axis=-1)


def _readonly(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.setflags(write=False)


def _hand(hand: UnityHand | None) -> HandFrame | None:
    if hand is None:
        return None
    pos, quat, valid = unity_pose7_to_zup(hand.joints_pose7_u)
    _readonly(pos, quat)
    return HandFrame(is_active=bool(hand.is_active and valid.all()), joint_pos_w=pos, joint_quat_w=quat)


def _controller(ctrl: UnityController | None) -> ControllerFrame | None:
    if ctrl is None:
        return None
    pos, quat, _ = unity_pose7_to_zup(ctrl.pose7_u)
    _readonly(pos, quat)
    return ControllerFrame(
        pos_w=pos,
        quat_w=quat,
        axis_x=ctrl.axis_x,
        axis_y=ctrl.axis_y,
        grip=ctrl.grip,
        trigger=ctrl.trigger,
        axis_click=ctrl.axis_click,
        primary_button=ctrl.primary_button,
        secondary_button=ctrl.secondary_button,
        menu_button=ctrl.menu_button,
    )


def unity_to_xr_frame(tracking: UnityTracking) -> XRFrame:
    """Convert a parsed Unity-space message into a project-frame :class:`XRFrame`."""
    head_pos = head_quat = None
    if tracking.head_pose7_u is not None:
        pos, quat, valid = unity_pose7_to_zup(tracking.head_pose7_u)
        if bool(valid):
            head_pos, head_quat = pos, quat
            _readonly(head_pos, head_quat)
    body_pos = body_quat = None
    if tracking.body_pose7_u is not None:
        pos, quat, valid = unity_pose7_to_zup(tracking.body_pose7_u)
        if valid.all():
            body_pos, body_quat = pos, quat
            _readonly(body_pos, body_quat)
    return XRFrame(
        timestamp_ns=int(tracking.timestamp_ns),
        head_pos_w=head_pos,
        head_quat_w=head_quat,
        body_joint_pos_w=body_pos,
        body_quat_w=body_quat,
        left_hand=_hand(tracking.left_hand),
        right_hand=_hand(tracking.right_hand),
        left_controller=_controller(tracking.left_controller),
        right_controller=_controller(tracking.right_controller),
    )
