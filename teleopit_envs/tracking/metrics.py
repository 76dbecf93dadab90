"""Tracking-benchmark metrics (the paper's definitions), pure functions over batched states.

Shapes: N windows (the batch), B = 14 tracked bodies (``g1_constants.TRACKED_BODIES`` order), quaternions
(w, x, y, z). "Root" is the anchor body (``torso_link``, :data:`~teleopit_envs.tracking.state.ANCHOR_INDEX`),
the body the tracker is anchored to.

Per control step:
  * MPJPE: mean over the 14 bodies of ||p_h - p_h_ref|| with both sets in their own root heading frame
    (:func:`heading_frame_positions`), so a reference moved or turned about z gives the same value;
  * root position error ||p_a - p_a_ref|| (world frame);
  * root orientation error 2 acos|<q_a, q_a_ref>|;
  * root linear velocity error ||R(q_a)^T v_a - R(q_a_ref)^T v_a_ref|| (each in its own body frame).
Per window set: SR with a Wilson 95 % interval and survival (mean fraction of the horizon survived).
"""

from __future__ import annotations

import math

import numpy as np

from teleopit_envs.math import quat as qm
from teleopit_envs.tracking.state import ANCHOR_INDEX, ReferenceFrame, RobotState

Z95 = 1.959963984540054  # two-sided 95 % normal quantile

METRICS = ("mpjpe_m", "root_pos_m", "root_ori_rad", "root_vel_mps")


def heading_frame_positions(body_pos_w: np.ndarray, anchor_pos_w: np.ndarray, anchor_quat_w: np.ndarray) -> np.ndarray:
    """Body positions in the root heading frame (origin below the root, x along its heading, z up).

    p_h = R_z(psi)^T (p - (x_a, y_a, 0)), psi = heading of the root's x axis; heights stay absolute.

    Args:
        body_pos_w: (N, B, 3) world positions.
        anchor_pos_w: (N, 3) root position.
        anchor_quat_w: (N, 4) root orientation.

    Returns:
        (N, B, 3) positions in the heading frame.
    """
    origin = anchor_pos_w * np.array([1.0, 1.0, 0.0])
    heading = qm.yaw_quat(anchor_quat_w)
    return qm.apply_inverse(heading[:, None], body_pos_w - origin[:, None])


def mpjpe(
    robot_body_pos_w: np.ndarray,
    robot_anchor_quat_w: np.ndarray,
    ref_body_pos_w: np.ndarray,
    ref_anchor_quat_w: np.ndarray,
    anchor_index: int = ANCHOR_INDEX,
) -> np.ndarray:
    """Mean per-joint (tracked link) position error after heading alignment.

    MPJPE = (1/B) sum_b ||p_h,b - p_h,b_ref||, p_h from :func:`heading_frame_positions` with each set's own root.

    Args:
        robot_body_pos_w: (N, B, 3) robot link positions.
        robot_anchor_quat_w: (N, 4) robot root orientation.
        ref_body_pos_w: (N, B, 3) reference link positions.
        ref_anchor_quat_w: (N, 4) reference root orientation.
        anchor_index: the root's index among the B links.

    Returns:
        (N,) error in metres.
    """
    robot_h = heading_frame_positions(robot_body_pos_w, robot_body_pos_w[:, anchor_index], robot_anchor_quat_w)
    ref_h = heading_frame_positions(ref_body_pos_w, ref_body_pos_w[:, anchor_index], ref_anchor_quat_w)
    return np.mean(np.linalg.norm(robot_h - ref_h, axis=-1), axis=-1)


def root_pos_error(anchor_pos_w: np.ndarray, ref_anchor_pos_w: np.ndarray) -> np.ndarray:
    """||p_a - p_a_ref|| (N,) in metres, world frame."""
    return np.linalg.norm(anchor_pos_w - ref_anchor_pos_w, axis=-1)


def root_ori_error(anchor_quat_w: np.ndarray, ref_anchor_quat_w: np.ndarray) -> np.ndarray:
    """Geodesic angle 2 acos|<q_a, q_a_ref>| (N,) in radians."""
    return qm.geodesic_angle(anchor_quat_w, ref_anchor_quat_w)


def root_lin_vel_error_b(
    anchor_quat_w: np.ndarray, anchor_lin_vel_w: np.ndarray, ref_anchor_quat_w: np.ndarray, ref_anchor_lin_vel_w: np.ndarray
) -> np.ndarray:
    """||R(q_a)^T v_a - R(q_a_ref)^T v_a_ref|| (N,) in m/s: each root velocity in its own body frame."""
    v_b = qm.apply_inverse(anchor_quat_w, anchor_lin_vel_w)
    v_ref_b = qm.apply_inverse(ref_anchor_quat_w, ref_anchor_lin_vel_w)
    return np.linalg.norm(v_b - v_ref_b, axis=-1)


def step_metrics(robot: RobotState, ref: ReferenceFrame) -> dict[str, np.ndarray]:
    """All per-step metrics of :data:`METRICS` for the current control step, each (N,)."""
    return {
        "mpjpe_m": mpjpe(robot.body_pos_w, robot.anchor_quat_w, ref.body_pos_w, ref.anchor_quat_w),
        "root_pos_m": root_pos_error(robot.anchor_pos_w, ref.anchor_pos_w),
        "root_ori_rad": root_ori_error(robot.anchor_quat_w, ref.anchor_quat_w),
        "root_vel_mps": root_lin_vel_error_b(
            robot.anchor_quat_w, robot.body_lin_vel_w[:, ANCHOR_INDEX], ref.anchor_quat_w, ref.anchor_lin_vel_w
        ),
    }


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float] | None:
    """Wilson score interval of a binomial proportion (None when n = 0).

    center = (p + z^2 / 2n) / (1 + z^2 / n), half = z sqrt(p (1 - p) / n + z^2 / 4n^2) / (1 + z^2 / n), p = k / n.
    """
    if n <= 0:
        return None
    if not 0 <= successes <= n:
        raise ValueError(f"wilson_interval: successes={successes} must be in [0, n={n}]")
    p = successes / n
    denom = 1.0 + z * z / n
    center = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, center - half), min(1.0, center + half)


def survived_steps(terminated: np.ndarray) -> np.ndarray:
    """Steps survived per window from a (T, N) boolean termination mask (step t = row t - 1).

    A window terminating at step k survived k - 1 steps; one never terminating survived T.
    """
    terminated = np.asarray(terminated, dtype=bool)
    steps = terminated.shape[0]
    first = np.where(terminated.any(axis=0), terminated.argmax(axis=0), steps)
    return first.astype(np.int64)


def success_rate(survived: np.ndarray, horizon_steps: int) -> float | None:
    """SR = share of windows that survived all ``horizon_steps`` (None with no windows)."""
    survived = np.asarray(survived)
    return None if survived.size == 0 else float(np.mean(survived >= horizon_steps))


def survival(survived: np.ndarray, horizon_steps: int) -> float | None:
    """Mean fraction of the horizon survived, (1/N) sum_i min(s_i, T) / T (None with no windows)."""
    survived = np.asarray(survived)
    return None if survived.size == 0 else float(np.mean(np.minimum(survived, horizon_steps) / horizon_steps))


def mean_or_none(values: np.ndarray) -> float | None:
    """Mean of the finite entries, None when there are none (a metric with no successful window)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(values.mean()) if values.size else None
