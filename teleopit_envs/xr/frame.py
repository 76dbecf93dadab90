"""Operator tracking frames in the project frame (Z up), quaternions w, x, y, z.

These are what every consumer of an :class:`~teleopit_teleop.sources.XRSource` sees.
Arrays are read-only. Frame suffix ``_w`` is the XR world frame after conversion
(origin and heading as the headset defines them; the floor at z = 0 for the builtin
session). With identity orientation the operator looks along +Y (Unity's -Z).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class HandFrame:
    """One hand: 26 OpenXR joints.

    Attributes:
        is_active: The headset's tracking quality flag.
        joint_pos_w: ``(26, 3)`` joint positions.
        joint_quat_w: ``(26, 4)`` joint orientations, w, x, y, z.
    """

    is_active: bool
    joint_pos_w: np.ndarray
    joint_quat_w: np.ndarray


@dataclass(frozen=True)
class ControllerFrame:
    """One controller: pose and inputs."""

    pos_w: np.ndarray
    quat_w: np.ndarray
    axis_x: float
    axis_y: float
    grip: float
    trigger: float
    axis_click: bool
    primary_button: bool
    secondary_button: bool
    menu_button: bool


@dataclass(frozen=True)
class XRFrame:
    """One operator sample.

    Attributes:
        timestamp_ns: Device timestamp: the PICO app's uptime clock in ns (not Unix time;
            :mod:`teleopit_teleop.bridge.clock` relates it to the host), or the replay's clock.
        head_pos_w: ``(3,)`` headset position, or ``None`` when not tracked.
        head_quat_w: ``(4,)`` headset orientation, or ``None``.
        body_joint_pos_w: ``(J, 3)`` the operator's (human) joint positions, or ``None``: the 24 SMPL-order joints of the PICO
            body unless ``body_joint_names`` names others (a BVH skeleton).
        body_quat_w: ``(J, 4)`` global joint orientations, same order, or ``None``.
        left_hand: Left hand or ``None``.
        right_hand: Right hand or ``None``.
        left_controller: Left controller or ``None``.
        right_controller: Right controller or ``None``.
        body_joint_names: Names of the ``J`` body joints; ``None`` means the SMPL 24 (PICO,
            :data:`teleopit_envs.xr.skeleton.SMPL_JOINT_NAMES`). The source's
            :attr:`~teleopit_teleop.sources.XRSource.body_spec` says which mapping drives the G1.
    """

    timestamp_ns: int
    head_pos_w: np.ndarray | None = None
    head_quat_w: np.ndarray | None = None
    body_joint_pos_w: np.ndarray | None = None
    body_quat_w: np.ndarray | None = None
    left_hand: HandFrame | None = None
    right_hand: HandFrame | None = None
    left_controller: ControllerFrame | None = None
    right_controller: ControllerFrame | None = None
    body_joint_names: tuple[str, ...] | None = None
