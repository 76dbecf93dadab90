"""PICO / XRoboToolkit body (24 SMPL-order joints) to :class:`HumanFrame`.

Poses arrive as ``x, y, z, qx, qy, qz, qw`` in Unity's Y-up space; they are converted once,
here, with the project's Unity converter (:mod:`teleopit_envs.xr.unity`: ``p' = M p``,
``q' = (w, M v)``). A zero-norm quaternion marks an untracked joint (``joint_valid`` False).
The SMPL rest pose is the T-pose with every global orientation identity, facing +Y after conversion.
"""

from __future__ import annotations

import numpy as np

from teleopit_envs.body.errors import BodyInputError
from teleopit_envs.body.frame import HumanFrame
from teleopit_envs.xr.skeleton import SMPL_JOINT_NAMES
from teleopit_envs.xr.unity import unity_pose7_to_zup

PICO_FACING_W = (0.0, 1.0, 0.0)


def pico_body_to_frame(timestamp_s: float, body_pose7_u: np.ndarray, head_pose7_u: np.ndarray | None = None) -> HumanFrame:
    """Convert one PICO body sample.

    Args:
        timestamp_s: sample time (s).
        body_pose7_u: (24, 7) joint poses in Unity space, SMPL order.
        head_pose7_u: (7,) headset pose in Unity space, or ``None``.

    Raises:
        BodyInputError: wrong shapes.
    """
    names = SMPL_JOINT_NAMES
    body = np.asarray(body_pose7_u, dtype=np.float64)
    if body.shape != (len(names), 7):
        raise BodyInputError(f"PICO body: body_pose7_u has shape {body.shape}, expected ({len(names)}, 7)")
    pos, quat, valid = unity_pose7_to_zup(body)
    head_pos = head_quat = None
    if head_pose7_u is not None:
        head = np.asarray(head_pose7_u, dtype=np.float64)
        if head.shape != (7,):
            raise BodyInputError(f"PICO body: head_pose7_u has shape {head.shape}, expected (7,)")
        hp, hq, hv = unity_pose7_to_zup(head)
        if bool(hv):
            head_pos, head_quat = hp, hq
    return HumanFrame(float(timestamp_s), names, pos, quat, np.asarray(valid, dtype=bool), head_pos, head_quat)


def xr_frame_to_human(frame: object) -> HumanFrame | None:
    """An :class:`~teleopit_envs.xr.frame.XRFrame` (already Z up) as a :class:`HumanFrame`.

    Returns ``None`` when the frame carries no body. The joints are the SMPL 24 unless the frame
    names others in ``body_joint_names`` (a BVH skeleton from a mocap source).
    """
    body_pos = getattr(frame, "body_joint_pos_w", None)
    body_quat = getattr(frame, "body_quat_w", None)
    if body_pos is None or body_quat is None:
        return None
    names = getattr(frame, "body_joint_names", None) or SMPL_JOINT_NAMES
    return HumanFrame(
        timestamp_s=frame.timestamp_ns * 1e-9,
        joint_names=names,
        joint_pos_w=np.asarray(body_pos),
        joint_quat_w=np.asarray(body_quat),
        joint_valid=np.ones(len(names), dtype=bool),
        head_pos_w=getattr(frame, "head_pos_w", None),
        head_quat_w=getattr(frame, "head_quat_w", None),
    )


def smpl_rest_frame() -> HumanFrame:
    """The SMPL T-pose calibration frame: every global orientation identity (positions unused)."""
    names = SMPL_JOINT_NAMES
    n = len(names)
    return HumanFrame(0.0, names, np.zeros((n, 3)), np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), np.ones(n, dtype=bool))
