"""The G1's forward kinematics and measured body velocities: one place for both.

Every pose here is in MuJoCo's world frame (z up), quaternions w, x, y, z. A G1 *configuration* is
the floating base (pelvis position ``(3,)`` and orientation ``(4,)``, the free joint's ``qpos[:7]``) and
the 29 joints in :data:`~teleopit_envs.robots.g1_constants.JOINT_NAMES` order. The tracked bodies are
the 14 of :data:`~teleopit_envs.robots.g1_constants.TRACKED_BODIES`, in that order.

:class:`G1Kinematics` runs ``mj_kinematics`` (and for velocities ``mj_comPos`` / ``mj_comVel``) on any
compiled model that holds the G1 with its free joint first: by default the bare G1
(:func:`kinematic_model`, shared and read-only), or a scene built on it (the IK model with its task
sites, the viewer model with hands and neck; their extra joints stay at ``qpos0``, velocity 0).

:func:`body_velocity_w` turns MuJoCo's ``cvel`` (the spatial velocity of each body about the centre
of mass of its kinematic tree's root subtree) into the linear velocity of each body's *origin* and
its angular velocity, both in the world frame.

Users: the motion library's reference FK (:mod:`teleopit_envs.motion.fk`), the teleop reference processor,
body retargeting (the G1 as a source skeleton, the foot report on the IK model), the meshcat viewer's
reference skeleton (on the viewer model), the recorder's Foxglove /tf and /scene (on the teleop G1 with the
neck), the Unitree link (joints + IMU -> poses and velocities), and
:func:`body_velocity_w` in the tracking env's measured state and the simulated robot's.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from teleopit_envs.math import quat as qm
from teleopit_envs.robots.g1_model import G1Indices, build_kinematic_model

#: The G1's sole sites, left then right.
FOOT_SITES: tuple[str, str] = ("left_foot", "right_foot")


@dataclass(frozen=True, eq=False)
class G1Pose:
    """One G1 configuration, world frame: the project's one container for "root pose + joints" at an instant.

    :class:`~teleopit_envs.body.reference.G1Reference` (the retargeter's output) adds its timestamp; the
    reference processor's ``RefPose`` is this class; a sequence of poses is a
    :class:`~teleopit_envs.motion.clip.MotionClip`.

    Attributes:
        root_pos_w: (3,) pelvis position (m).
        root_quat_w: (4,) pelvis orientation (w, x, y, z).
        joint_pos: (29,) joint positions in :data:`~teleopit_envs.robots.g1_constants.JOINT_NAMES` order (rad).
    """

    root_pos_w: np.ndarray
    root_quat_w: np.ndarray
    joint_pos: np.ndarray


@lru_cache(maxsize=1)
def kinematic_model() -> mujoco.MjModel:
    """The bare G1 (free base, 29 joints, no floor or actuators), compiled once and shared (do not modify)."""
    return build_kinematic_model()


def body_velocity_w(body_pos_w: np.ndarray, cvel: np.ndarray, root_com_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World-frame velocities of body origins from MuJoCo's ``cvel``.

    Args:
        body_pos_w: ``(..., B, 3)`` body origins (``xpos``).
        cvel: ``(..., B, 6)`` the bodies' ``cvel`` rows: angular velocity ``[:3]`` and the linear velocity
            ``[3:]`` of the point at ``root_com_w`` moving with the body, both in the world frame.
        root_com_w: ``(..., 1, 3)`` or ``(3,)`` (broadcasting against ``body_pos_w``) the ``subtree_com`` of the
            kinematic tree's root body (the pelvis).

    Returns:
        ``(lin, ang)``, each ``(..., B, 3)``: ``lin = v_c + w x (p - c)`` (the velocity of the body's origin)
        and ``ang = w`` (a copy).
    """
    ang = cvel[..., :3].copy()
    lin = cvel[..., 3:] + qm.cross(ang, body_pos_w - root_com_w)
    return lin, ang


def tracked_body_state_w(data: mujoco.MjData, idx: G1Indices) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The tracked bodies in ``data`` (kinematics and ``cvel`` current), world frame, copies.

    Returns:
        ``(pos (14, 3), quat (14, 4) w,x,y,z, lin_vel (14, 3), ang_vel (14, 3))``; velocities of the bodies'
        origins by :func:`body_velocity_w`.
    """
    b = idx.tracked_body_ids
    pos = data.xpos[b].copy()
    lin, ang = body_velocity_w(pos, data.cvel[b], data.subtree_com[idx.root_body_id])
    return pos, data.xquat[b].copy(), lin, ang


class G1Kinematics:
    """Forward kinematics on one ``MjData`` of a model holding the G1 (see the module docstring).

    Args:
        model: A compiled model whose first joint is the G1's free joint (default: :func:`kinematic_model`).

    Attributes:
        model, data: The model and this instance's own ``MjData`` (one instance per thread).
        idx: The model's :class:`~teleopit_envs.robots.g1_model.G1Indices`.
    """

    def __init__(self, model: mujoco.MjModel | None = None) -> None:
        self.model = kinematic_model() if model is None else model
        self.data = mujoco.MjData(self.model)
        self.idx = G1Indices.from_model(self.model)

    def set_pose(self, root_pos_w: np.ndarray, root_quat_w: np.ndarray, joint_pos: np.ndarray) -> mujoco.MjData:
        """Write a configuration (root ``(3,)``, ``(4,)`` w,x,y,z unit, joints ``(29,)``) and run ``mj_kinematics``.

        Returns:
            :attr:`data`, with ``xpos``/``xquat``/``xmat``, geom and site poses current (world frame).
        """
        d = self.data
        d.qpos[:3] = root_pos_w
        d.qpos[3:7] = root_quat_w
        d.qpos[self.idx.qpos_adr] = joint_pos
        mujoco.mj_kinematics(self.model, d)
        return d

    def set_state(
        self,
        root_pos_w: np.ndarray,
        root_quat_w: np.ndarray,
        joint_pos: np.ndarray,
        root_lin_vel_w: np.ndarray,
        root_ang_vel_b: np.ndarray,
        joint_vel: np.ndarray,
    ) -> mujoco.MjData:
        """:meth:`set_pose` plus the free-joint and joint velocities, then ``mj_comPos`` and ``mj_comVel``.

        Args:
            root_lin_vel_w: ``(3,)`` pelvis origin's linear velocity, world frame (the free joint's ``qvel[:3]``).
            root_ang_vel_b: ``(3,)`` pelvis angular velocity in the *pelvis* frame (``qvel[3:6]``, as a gyro reads it).
            joint_vel: ``(29,)`` joint velocities.

        Returns:
            :attr:`data`, with ``cvel`` and ``subtree_com`` current (other dofs: velocity 0), for
            :func:`tracked_body_state_w`.
        """
        m, d = self.model, self.data
        d.qvel[:] = 0.0
        d.qvel[:3] = root_lin_vel_w
        d.qvel[3:6] = root_ang_vel_b
        d.qvel[self.idx.dof_adr] = joint_vel
        self.set_pose(root_pos_w, root_quat_w, joint_pos)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        return d

    def tracked_body_poses(
        self, root_pos_w: np.ndarray, root_quat_w: np.ndarray, joint_pos: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(14, 3)`` positions and ``(14, 4)`` orientations (w,x,y,z) of the tracked bodies, world frame."""
        d = self.set_pose(root_pos_w, root_quat_w, joint_pos)
        b = self.idx.tracked_body_ids
        return d.xpos[b].copy(), d.xquat[b].copy()

    def frames(self, root_pos_w: np.ndarray, root_quat_w: np.ndarray, joint_pos: np.ndarray) -> Iterator[mujoco.MjData]:
        """:meth:`set_pose` at each frame of ``(T, 3)``, ``(T, 4)``, ``(T, 29)`` arrays; yields :attr:`data` (reused)."""
        for k in range(len(joint_pos)):
            yield self.set_pose(root_pos_w[k], root_quat_w[k], joint_pos[k])

    def poses_over_time(
        self,
        root_pos_w: np.ndarray,
        root_quat_w: np.ndarray,
        joint_pos: np.ndarray,
        body_ids: np.ndarray | None = None,
        site_ids: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Poses per frame of ``(T, 3)``, ``(T, 4)``, ``(T, 29)`` configuration arrays, world frame.

        Args:
            body_ids: Bodies to read (default the 14 tracked).
            site_ids: Sites to read (default none).

        Returns:
            Body positions ``(T, B, 3)``, body orientations ``(T, B, 4)`` (w,x,y,z), site positions ``(T, S, 3)``.
        """
        bodies = self.idx.tracked_body_ids if body_ids is None else np.asarray(body_ids, dtype=int)
        sites = np.zeros(0, dtype=int) if site_ids is None else np.asarray(site_ids, dtype=int)
        t = len(joint_pos)
        pos, quat, site_pos = np.empty((t, len(bodies), 3)), np.empty((t, len(bodies), 4)), np.empty((t, len(sites), 3))
        for k, d in enumerate(self.frames(root_pos_w, root_quat_w, joint_pos)):
            pos[k] = d.xpos[bodies]
            quat[k] = d.xquat[bodies]
            site_pos[k] = d.site_xpos[sites]
        return pos, quat, site_pos

    def site_ids(self, names: tuple[str, ...] = FOOT_SITES) -> np.ndarray:
        """Site ids of ``names`` in :attr:`model` (default the two foot sites, left then right)."""
        return np.array([self.model.site(n).id for n in names], dtype=int)
