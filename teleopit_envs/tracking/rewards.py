"""Reward terms of the tracking MDP, pure functions returning per-env errors or penalties (N,).

Tracking terms: r = w * exp(-e / sigma^2) * dt (:func:`exp_kernel`), where e is
  * anchor terms: the squared norm of the world-frame error (orientation: squared geodesic angle);
  * body position / orientation: the mean over the 14 bodies of the squared error against the reference
    re-anchored at the robot anchor's horizontal position and heading (reference anchor height kept);
  * body linear / angular velocity: the mean over the 14 bodies of the squared world-frame error;
  * joints: the mean over the 29 joints of the squared error;
  * wrist palm point: the mean over the two palm points (0.18, -+0.025, 0) in the wrist_yaw frames,
    against the re-anchored reference.
Regularisation terms (also times dt): survival, action rate, joint-limit violation beyond the soft
limits, self-collision count, ankle joint acceleration.
"""

from __future__ import annotations

import numpy as np

from teleopit_envs.math import quat as qm
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.tracking.state import ANCHOR_INDEX, HAND_INDICES, ReferenceFrame, RobotState

PALM_OFFSETS = np.array(g1.PALM_POINT_OFFSETS)  # (2, 3)


def exp_kernel(error: np.ndarray, sigma: float) -> np.ndarray:
    """exp(-e / sigma^2)."""
    return np.exp(-error / (sigma * sigma))


def reanchor_reference(robot: RobotState, ref: ReferenceFrame) -> tuple[np.ndarray, np.ndarray]:
    """Reference body poses moved to the robot anchor's horizontal position and heading.

    delta_q = yaw(q_robot_anchor q_ref_anchor^-1); p' = (x_r, y_r, z_ref) + R(delta_q)(p_ref - p_ref_anchor);
    q' = delta_q q_ref. Returns (N, B, 3) positions and (N, B, 4) orientations.
    """
    anchor_pos = robot.anchor_pos_w.copy()
    anchor_pos[:, 2] = ref.anchor_pos_w[:, 2]
    delta = qm.yaw_quat(qm.multiply(robot.anchor_quat_w, qm.conjugate(ref.anchor_quat_w)))
    pos = anchor_pos[:, None] + qm.apply(delta[:, None], ref.body_pos_w - ref.anchor_pos_w[:, None])
    quat = qm.multiply(delta[:, None], ref.body_quat_w)
    return pos, quat


def anchor_pos_error(robot: RobotState, ref: ReferenceFrame) -> np.ndarray:
    return np.sum((ref.anchor_pos_w - robot.anchor_pos_w) ** 2, axis=-1)


def anchor_ori_error(robot: RobotState, ref: ReferenceFrame) -> np.ndarray:
    return qm.geodesic_angle(ref.anchor_quat_w, robot.anchor_quat_w) ** 2


def anchor_lin_vel_error(robot: RobotState, ref: ReferenceFrame) -> np.ndarray:
    return np.sum((ref.anchor_lin_vel_w - robot.body_lin_vel_w[:, ANCHOR_INDEX]) ** 2, axis=-1)


def anchor_ang_vel_error(robot: RobotState, ref: ReferenceFrame) -> np.ndarray:
    return np.sum((ref.anchor_ang_vel_w - robot.body_ang_vel_w[:, ANCHOR_INDEX]) ** 2, axis=-1)


def body_pos_error(robot: RobotState, ref: ReferenceFrame, reanchored=None) -> np.ndarray:
    pos, _ = reanchored if reanchored is not None else reanchor_reference(robot, ref)
    return np.mean(np.sum((pos - robot.body_pos_w) ** 2, axis=-1), axis=-1)


def body_ori_error(robot: RobotState, ref: ReferenceFrame, reanchored=None) -> np.ndarray:
    _, quat = reanchored if reanchored is not None else reanchor_reference(robot, ref)
    return np.mean(qm.geodesic_angle(quat, robot.body_quat_w) ** 2, axis=-1)


def body_lin_vel_error(robot: RobotState, ref: ReferenceFrame) -> np.ndarray:
    return np.mean(np.sum((ref.body_lin_vel_w - robot.body_lin_vel_w) ** 2, axis=-1), axis=-1)


def body_ang_vel_error(robot: RobotState, ref: ReferenceFrame) -> np.ndarray:
    return np.mean(np.sum((ref.body_ang_vel_w - robot.body_ang_vel_w) ** 2, axis=-1), axis=-1)


def joint_pos_error(robot: RobotState, ref: ReferenceFrame) -> np.ndarray:
    return np.mean((ref.joint_pos - robot.joint_pos) ** 2, axis=-1)


def joint_vel_error(robot: RobotState, ref: ReferenceFrame) -> np.ndarray:
    return np.mean((ref.joint_vel - robot.joint_vel) ** 2, axis=-1)


def palm_points(body_pos: np.ndarray, body_quat: np.ndarray) -> np.ndarray:
    """(N, 2, 3) world palm points of the two wrist_yaw links."""
    hands = list(HAND_INDICES)
    return body_pos[:, hands] + qm.apply(body_quat[:, hands], PALM_OFFSETS[None])


def wrist_palm_error(robot: RobotState, ref: ReferenceFrame, reanchored=None) -> np.ndarray:
    pos, quat = reanchored if reanchored is not None else reanchor_reference(robot, ref)
    err = palm_points(pos, quat) - palm_points(robot.body_pos_w, robot.body_quat_w)
    return np.mean(np.sum(err**2, axis=-1), axis=-1)


TRACKING_ERRORS = (
    "anchor_pos",
    "anchor_ori",
    "anchor_lin_vel",
    "anchor_ang_vel",
    "body_pos",
    "body_ori",
    "body_lin_vel",
    "body_ang_vel",
    "joint_pos",
    "joint_vel",
    "wrist_palm",
)


def tracking_errors(robot: RobotState, ref: ReferenceFrame) -> dict[str, np.ndarray]:
    """Every tracking error above (name -> (N,)), in :data:`TRACKING_ERRORS` order, with the shared work done once.

    The same element-wise operations and reductions as the separate functions (squared norms of all
    3-vectors in one reduction, all geodesic angles in one call, both sets of palm points in one rotation),
    so the values are identical; tests check it against each function.
    """
    pos, quat = reanchor_reference(robot, ref)
    hands = list(HAND_INDICES)
    palm_q = np.concatenate((quat[:, hands], robot.body_quat_w[:, hands]), axis=1)  # (N, 4, 4): reanchored, robot
    palm_p = np.concatenate((pos[:, hands], robot.body_pos_w[:, hands]), axis=1) + qm.apply(palm_q, _PALM_OFFSETS_2)
    a = ANCHOR_INDEX
    diff = np.concatenate(
        (
            (ref.anchor_pos_w - robot.anchor_pos_w)[:, None],
            (ref.anchor_lin_vel_w - robot.body_lin_vel_w[:, a])[:, None],
            (ref.anchor_ang_vel_w - robot.body_ang_vel_w[:, a])[:, None],
            pos - robot.body_pos_w,
            ref.body_lin_vel_w - robot.body_lin_vel_w,
            ref.body_ang_vel_w - robot.body_ang_vel_w,
            palm_p[:, :2] - palm_p[:, 2:],
        ),
        axis=1,
    )
    d2 = diff**2
    sq = (
        d2[..., 0] + d2[..., 1] + d2[..., 2]
    )  # (N, 3 + 3 * 14 + 2): np.sum(d2, axis=-1)'s sequential sum, without its slow short-axis loop
    nb = robot.body_pos_w.shape[1]
    b0, b1, b2, b3 = 3, 3 + nb, 3 + 2 * nb, 3 + 3 * nb
    angle = qm.geodesic_angle(
        np.concatenate((ref.anchor_quat_w[:, None], quat), axis=1),
        np.concatenate((robot.anchor_quat_w[:, None], robot.body_quat_w), axis=1),
    )
    return {
        "anchor_pos": sq[:, 0],
        "anchor_ori": angle[:, 0] ** 2,
        "anchor_lin_vel": sq[:, 1],
        "anchor_ang_vel": sq[:, 2],
        "body_pos": np.mean(sq[:, b0:b1], axis=-1),
        "body_ori": np.mean(angle[:, 1:] ** 2, axis=-1),
        "body_lin_vel": np.mean(sq[:, b1:b2], axis=-1),
        "body_ang_vel": np.mean(sq[:, b2:b3], axis=-1),
        "joint_pos": joint_pos_error(robot, ref),
        "joint_vel": joint_vel_error(robot, ref),
        "wrist_palm": np.mean(sq[:, b3:], axis=-1),
    }


_PALM_OFFSETS_2 = np.concatenate((PALM_OFFSETS, PALM_OFFSETS))[None]  # (1, 4, 3)


def action_rate(action: np.ndarray, last_action: np.ndarray) -> np.ndarray:
    """sum_j (a_t - a_{t-1})^2."""
    return np.sum((action - last_action) ** 2, axis=-1)


def soft_limits(joint_range: np.ndarray, factor: float) -> tuple[np.ndarray, np.ndarray]:
    """Limits shrunk about their centre by ``factor`` (J,) each."""
    mid = 0.5 * (joint_range[:, 0] + joint_range[:, 1])
    half = 0.5 * (joint_range[:, 1] - joint_range[:, 0]) * factor
    return mid - half, mid + half


def joint_limit_violation(joint_pos: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """sum_j max(0, lower - q) + max(0, q - upper)."""
    return np.sum(np.maximum(lower - joint_pos, 0.0) + np.maximum(joint_pos - upper, 0.0), axis=-1)


def self_collision_count(contact_force_norms: np.ndarray, threshold: float) -> np.ndarray:
    """Number of self-contacts whose force exceeds ``threshold`` (N, K) -> (N,)."""
    return np.sum(contact_force_norms > threshold, axis=-1).astype(np.float64)


def ankle_acceleration(ankle_qacc: np.ndarray) -> np.ndarray:
    """sum of squared ankle joint accelerations."""
    return np.sum(ankle_qacc**2, axis=-1)
