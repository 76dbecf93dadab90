"""The paper's chunk-relative policy action and its inverse.

A reference row (the ``/reference/action`` topic, absolute) is::

    [root_pos_w (3), root_quat_w (4, w,x,y,z), joints (J)]          D_ref = 7 + J

With the G1's 29 body joints, two 6-DoF hands (12) and a 2-DoF neck, J = 43 and
D_ref = 50. For a chunk starting at time t, the policy action of step k is::

    a_k = [ R_z(-psi_t) (p_xy[t+k] - p_xy[t])      (2)  planar displacement, heading frame
            p_z[t+k]                               (1)  absolute root height
            sixd_colmajor(R_t^T R_{t+k})           (6)  relative root orientation
            q[t+k]                                 (J)  joint references ]   D_act = 9 + J

where ``psi_t = atan2(R_t[1, 0], R_t[0, 0])`` is the heading of the origin and
``sixd_colmajor(R) = [R[:, 0], R[:, 1]]`` (the first two columns, column by column, Zhou et al. 2019:
:func:`teleopit_envs.math.quat.matrix_to_sixd_colmajor`; the observation's 6-D is row-major), giving
D_act = 52 for the G1. The inverse needs the origin's root position and orientation.
"""

from __future__ import annotations

import numpy as np

from teleopit_envs.math import quat as qm

ROOT_DIM = 7
ACTION_ROOT_DIM = 9
G1_BODY_JOINTS = 29
G1_NECK_JOINTS = 2


def reference_dim(num_hand_joints: int = 12, num_body_joints: int = G1_BODY_JOINTS, num_neck_joints: int = G1_NECK_JOINTS) -> int:
    """Width of a reference row (50 for the G1 with two 6-DoF hands)."""
    return ROOT_DIM + num_body_joints + num_hand_joints + num_neck_joints


def policy_action_dim(
    num_hand_joints: int = 12, num_body_joints: int = G1_BODY_JOINTS, num_neck_joints: int = G1_NECK_JOINTS
) -> int:
    """Width of a policy action (52 for the G1 with two 6-DoF hands)."""
    return reference_dim(num_hand_joints, num_body_joints, num_neck_joints) + 2


def _check_ref(ref: np.ndarray, where: str) -> np.ndarray:
    ref = np.asarray(ref, dtype=np.float64)
    if ref.ndim != 2 or ref.shape[1] < ROOT_DIM:
        raise ValueError(f"{where}: expected (K, 7 + J) reference rows, got shape {ref.shape}")
    return ref


def to_policy_action(ref_chunk: np.ndarray, origin: np.ndarray | None = None) -> np.ndarray:
    """Absolute reference rows ``(K, 7 + J)`` -> chunk-relative actions ``(K, 9 + J)``.

    Args:
        ref_chunk: ``ref[t : t + K]``.
        origin: The reference row at ``t`` (default ``ref_chunk[0]``).
    """
    ref = _check_ref(ref_chunk, "to_policy_action")
    origin = ref[0] if origin is None else np.asarray(origin, dtype=np.float64)
    rot_t = qm.to_matrix(qm.unit(origin[3:7]))
    psi_t = qm.yaw_from_matrix(rot_t)
    rot_k = qm.to_matrix(qm.unit(ref[:, 3:7]))  # (K, 3, 3)
    d_xy_w = ref[:, 0:2] - origin[0:2]
    d_xy_h = d_xy_w @ qm.matrix_from_yaw(-psi_t)[:2, :2].T
    rel = np.einsum("ji,kjl->kil", rot_t, rot_k)  # R_t^T R_{t+k}
    return np.concatenate([d_xy_h, ref[:, 2:3], qm.matrix_to_sixd_colmajor(rel), ref[:, ROOT_DIM:]], axis=-1)


def from_policy_action(action: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_policy_action`: actions ``(K, 9 + J)`` -> rows ``(K, 7 + J)``.

    Args:
        action: Chunk-relative actions.
        origin: The reference row at the chunk start (only its root pose is used).

    Returns:
        Absolute reference rows; quaternions have ``w >= 0``.
    """
    action = np.asarray(action, dtype=np.float64)
    if action.ndim != 2 or action.shape[1] < ACTION_ROOT_DIM:
        raise ValueError(f"from_policy_action: expected (K, 9 + J) actions, got shape {action.shape}")
    origin = np.asarray(origin, dtype=np.float64)
    rot_t = qm.to_matrix(qm.unit(origin[3:7]))
    psi_t = qm.yaw_from_matrix(rot_t)
    p_xy = origin[0:2] + action[:, 0:2] @ qm.matrix_from_yaw(psi_t)[:2, :2].T
    rot_k = np.einsum("ij,kjl->kil", rot_t, qm.sixd_colmajor_to_matrix(action[:, 3:9]))
    quat = qm.from_matrix(rot_k)
    return np.concatenate([p_xy, action[:, 2:3], quat, action[:, ACTION_ROOT_DIM:]], axis=-1)


def policy_action_chunks(ref: np.ndarray, chunk: int) -> np.ndarray:
    """Actions for every start ``t`` of a clip: ``(T, chunk, 9 + J)``.

    Chunks running past the end repeat the last row (so every frame has a label).
    """
    ref = _check_ref(ref, "policy_action_chunks")
    if chunk < 1:
        raise ValueError(f"policy_action_chunks: chunk must be >= 1, got {chunk}")
    n = ref.shape[0]
    idx = np.minimum(np.arange(n)[:, None] + np.arange(chunk)[None, :], n - 1)
    return np.stack([to_policy_action(ref[idx[t]], ref[t]) for t in range(n)])
