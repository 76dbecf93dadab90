"""Observation terms of the tracking MDP (paper's table), pure functions of (RobotState, ReferenceFrame).

Actor ``policy`` (167), in order: reference joint position 29, reference joint velocity 29, reference
anchor orientation relative to the robot torso as 6-D 6 (R = R(q_robot_torso^-1 q_ref_torso),
``R[:, :2]`` row-major), base angular velocity (pelvis gyro) 3, joint position minus default 29, joint
velocity 29, previous action 29, projected gravity in the pelvis frame 3, reference anchor linear
velocity in the robot torso frame 3, reference anchor angular velocity in the robot torso frame 3,
gravity in the reference torso frame 3, reference anchor height 1.

Critic ``critic`` (299, privileged, no noise): reference joint pos 29, vel 29, reference anchor position
in the robot torso frame 3, reference anchor orientation 6, the robot's 14 tracked bodies' positions
42 and 6-D orientations 84 in the robot anchor frame, base linear velocity 3, base angular velocity 3,
joint pos rel 29, joint vel 29, previous action 29, projected gravity 3, reference anchor linear
velocity 3, angular velocity 3, reference projected gravity 3, reference anchor height 1.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from teleopit_envs.math import quat as qm
from teleopit_envs.tracking.config import NoiseCfg
from teleopit_envs.tracking.state import ReferenceFrame, RobotState

Term = Callable[[RobotState, ReferenceFrame], np.ndarray]


def ref_joint_pos(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    return f.joint_pos


def ref_joint_vel(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    return f.joint_vel


def ref_anchor_ori_b(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    """6-D of R(q_robot_torso^-1 q_ref_torso)."""
    return qm.to_sixd_rowmajor(qm.multiply(qm.conjugate(r.anchor_quat_w), f.anchor_quat_w))


def ref_anchor_pos_b(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    """Reference anchor position in the robot torso frame."""
    return qm.apply_inverse(r.anchor_quat_w, f.anchor_pos_w - r.anchor_pos_w)


def base_ang_vel(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    return r.base_ang_vel_b


def base_lin_vel(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    return r.base_lin_vel_b


def joint_pos_rel(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    return r.joint_pos - r.default_joint_pos


def joint_vel(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    return r.joint_vel


def last_action(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    return r.last_action


def projected_gravity(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    """Gravity direction in the pelvis (IMU) frame."""
    return qm.gravity_in_frame(r.pelvis_quat_w)


def ref_anchor_lin_vel_b(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    """Reference anchor linear velocity rotated into the robot torso frame."""
    return qm.apply_inverse(r.anchor_quat_w, f.anchor_lin_vel_w)


def ref_anchor_ang_vel_b(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    return qm.apply_inverse(r.anchor_quat_w, f.anchor_ang_vel_w)


def ref_projected_gravity(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    """Gravity direction in the reference torso frame."""
    return qm.gravity_in_frame(f.anchor_quat_w)


def ref_anchor_height(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    return f.anchor_pos_w[:, 2:3]


def robot_body_pos_b(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    """The robot's tracked bodies' positions in the robot anchor frame, flattened (N, 42)."""
    rel = qm.apply_inverse(r.anchor_quat_w[:, None], r.body_pos_w - r.anchor_pos_w[:, None])
    return rel.reshape(rel.shape[0], -1)


def robot_body_ori_b(r: RobotState, f: ReferenceFrame) -> np.ndarray:
    """6-D orientations of the robot's tracked bodies in the robot anchor frame (N, 84)."""
    rel = qm.multiply(qm.conjugate(r.anchor_quat_w)[:, None], r.body_quat_w)
    six = qm.to_sixd_rowmajor(rel)
    return six.reshape(six.shape[0], -1)


#: (name, function, size, noise field of NoiseCfg or None)
POLICY_TERMS: tuple[tuple[str, Term, int, str | None], ...] = (
    ("ref_joint_pos", ref_joint_pos, 29, None),
    ("ref_joint_vel", ref_joint_vel, 29, None),
    ("ref_anchor_ori_b", ref_anchor_ori_b, 6, "anchor_ori"),
    ("base_ang_vel", base_ang_vel, 3, "base_ang_vel"),
    ("joint_pos_rel", joint_pos_rel, 29, "joint_pos"),
    ("joint_vel", joint_vel, 29, "joint_vel"),
    ("last_action", last_action, 29, None),
    ("projected_gravity", projected_gravity, 3, "projected_gravity"),
    ("ref_anchor_lin_vel_b", ref_anchor_lin_vel_b, 3, None),
    ("ref_anchor_ang_vel_b", ref_anchor_ang_vel_b, 3, None),
    ("ref_projected_gravity", ref_projected_gravity, 3, None),
    ("ref_anchor_height", ref_anchor_height, 1, None),
)
CRITIC_TERMS: tuple[tuple[str, Term, int, str | None], ...] = (
    ("ref_joint_pos", ref_joint_pos, 29, None),
    ("ref_joint_vel", ref_joint_vel, 29, None),
    ("ref_anchor_pos_b", ref_anchor_pos_b, 3, None),
    ("ref_anchor_ori_b", ref_anchor_ori_b, 6, None),
    ("robot_body_pos_b", robot_body_pos_b, 42, None),
    ("robot_body_ori_b", robot_body_ori_b, 84, None),
    ("base_lin_vel", base_lin_vel, 3, None),
    ("base_ang_vel", base_ang_vel, 3, None),
    ("joint_pos_rel", joint_pos_rel, 29, None),
    ("joint_vel", joint_vel, 29, None),
    ("last_action", last_action, 29, None),
    ("projected_gravity", projected_gravity, 3, None),
    ("ref_anchor_lin_vel_b", ref_anchor_lin_vel_b, 3, None),
    ("ref_anchor_ang_vel_b", ref_anchor_ang_vel_b, 3, None),
    ("ref_projected_gravity", ref_projected_gravity, 3, None),
    ("ref_anchor_height", ref_anchor_height, 1, None),
)
POLICY_DIM = sum(t[2] for t in POLICY_TERMS)  # 167
CRITIC_DIM = sum(t[2] for t in CRITIC_TERMS)  # 299


def term_slices(terms=POLICY_TERMS) -> dict[str, slice]:
    """Name -> slice of each term in the concatenated observation."""
    out, i = {}, 0
    for name, _, size, _ in terms:
        out[name] = slice(i, i + size)
        i += size
    return out


def noise_scale(noise: NoiseCfg, terms=POLICY_TERMS) -> np.ndarray:
    """(D,) uniform noise half-width per channel (0 for clean channels)."""
    return np.concatenate([np.full(size, getattr(noise, key) if key else 0.0) for _, _, size, key in terms])


def compute(terms, robot: RobotState, ref: ReferenceFrame) -> np.ndarray:
    """Concatenate ``terms`` into (N, D) float32."""
    return np.concatenate([fn(robot, ref).reshape(robot.joint_pos.shape[0], -1) for _, fn, _, _ in terms], axis=1).astype(
        np.float32
    )


_POLICY_SCALE: dict[NoiseCfg, np.ndarray] = {}


def noise_scale_cached(noise: NoiseCfg) -> np.ndarray:
    """:func:`noise_scale` of the policy terms, computed once per (frozen) config."""
    scale = _POLICY_SCALE.get(noise)
    if scale is None:
        scale = _POLICY_SCALE.setdefault(noise, noise_scale(noise))
    return scale


def all_terms(r: RobotState, f: ReferenceFrame) -> dict[str, np.ndarray]:
    """Every term of :data:`CRITIC_TERMS` (the policy's are a subset) as (N, size), each computed once.

    The same element-wise operations as the term functions above, with the rotations that share a
    quaternion done in one call: the values are identical (tests check it against every term function).
    """
    n = r.joint_pos.shape[0]
    anchor_q, anchor_p = r.anchor_quat_w, r.anchor_pos_w
    # Vectors into the robot anchor frame: ref anchor position, ref anchor lin / ang velocity, the 14 bodies.
    vec = np.concatenate(
        (
            (f.anchor_pos_w - anchor_p)[:, None],
            f.anchor_lin_vel_w[:, None],
            f.anchor_ang_vel_w[:, None],
            r.body_pos_w - anchor_p[:, None],
        ),
        axis=1,
    )
    rot = qm.apply_inverse(anchor_q[:, None], vec)
    # Orientations relative to the robot anchor: the ref anchor, then the 14 bodies.
    six = qm.to_sixd_rowmajor(
        qm.multiply(qm.conjugate(anchor_q)[:, None], np.concatenate((f.anchor_quat_w[:, None], r.body_quat_w), axis=1))
    )
    grav = qm.gravity_in_frame(np.stack((r.pelvis_quat_w, f.anchor_quat_w), axis=1))
    return {
        "ref_joint_pos": f.joint_pos,
        "ref_joint_vel": f.joint_vel,
        "ref_anchor_pos_b": rot[:, 0],
        "ref_anchor_ori_b": six[:, 0],
        "robot_body_pos_b": rot[:, 3:].reshape(n, -1),
        "robot_body_ori_b": six[:, 1:].reshape(n, -1),
        "base_lin_vel": r.base_lin_vel_b,
        "base_ang_vel": r.base_ang_vel_b,
        "joint_pos_rel": r.joint_pos - r.default_joint_pos,
        "joint_vel": r.joint_vel,
        "last_action": r.last_action,
        "projected_gravity": grav[:, 0],
        "ref_anchor_lin_vel_b": rot[:, 1],
        "ref_anchor_ang_vel_b": rot[:, 2],
        "ref_projected_gravity": grav[:, 1],
        "ref_anchor_height": f.anchor_pos_w[:, 2:3],
    }


def clean_observations(robot: RobotState, ref: ReferenceFrame) -> tuple[np.ndarray, np.ndarray]:
    """(policy without noise, critic): equal to ``compute(POLICY_TERMS, ...)``, ``compute(CRITIC_TERMS, ...)``."""
    vals = all_terms(robot, ref)
    # (float64 -> float32 in the concatenation: the same rounding as compute()'s astype)
    policy = np.concatenate([vals[name] for name, _, _, _ in POLICY_TERMS], axis=1, dtype=np.float32)
    critic = np.concatenate([vals[name] for name, _, _, _ in CRITIC_TERMS], axis=1, dtype=np.float32)
    return policy, critic


def add_noise(clean: np.ndarray, noise_unit: np.ndarray | None, noise: NoiseCfg | None) -> np.ndarray:
    """The actor observation from its clean terms (a new array), as :func:`policy_observation` adds the noise."""
    if noise_unit is not None and noise is not None:
        return clean + (noise_unit * noise_scale_cached(noise)).astype(np.float32)
    return clean.copy()


def policy_observation(
    robot: RobotState, ref: ReferenceFrame, noise_unit: np.ndarray | None = None, noise: NoiseCfg | None = None
) -> np.ndarray:
    """The actor observation (N, 167); ``noise_unit`` (N, 167) uniform in [-1, 1] times the noise widths."""
    obs = compute(POLICY_TERMS, robot, ref)
    if noise_unit is not None and noise is not None:
        obs = obs + (noise_unit * noise_scale(noise)).astype(np.float32)
    return obs


def critic_observation(robot: RobotState, ref: ReferenceFrame) -> np.ndarray:
    """The privileged critic observation (N, 299), no noise."""
    return compute(CRITIC_TERMS, robot, ref)
