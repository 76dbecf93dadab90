"""Active vision: head orientation relative to the torso -> 2-DoF viewpoint command.

The head's forward axis, expressed in the torso frame, gives

    v = R_torso^T R_head f
    yaw   = atan2(v . l, v . f)                     (positive: look left)
    pitch = atan2(-(v . u), hypot(v . f, v . l))    (positive: look down)

with ``f`` forward, ``u`` up and ``l = u x f`` left, all in the joints' local frames
(for XR frames from the bridge ``f = +Y``, ``u = +Z``). Because only the relative
rotation enters, turning the torso together with the head does not move the view.
Each axis then goes through a dead zone (continuous shrink ``sign(x) max(|x| - d, 0)``),
a clip to the mount's limits and first-order smoothing
``y += (1 - exp(-dt / tau)) (x - y)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from teleopit_envs.math import quat as qm


@dataclass(frozen=True)
class ViewpointConfig:
    """Viewpoint mapping settings.

    Attributes:
        dead_zone_rad: Head motion ignored around straight ahead, per axis.
        smoothing_tau_s: Time constant of the exponential smoothing (0: none).
        yaw_limits_rad: ``(min, max)`` yaw of the mount.
        pitch_limits_rad: ``(min, max)`` pitch of the mount (positive looks down).
        forward_axis: Local forward axis of the head and torso frames.
        up_axis: Local up axis of the head and torso frames.
    """

    dead_zone_rad: float = math.radians(2.0)
    smoothing_tau_s: float = 0.08
    yaw_limits_rad: tuple[float, float] = (-1.2, 1.2)
    pitch_limits_rad: tuple[float, float] = (-0.6, 0.9)
    forward_axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    up_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if self.dead_zone_rad < 0:
            raise ValueError(f"ViewpointConfig.dead_zone_rad must be >= 0, got {self.dead_zone_rad}")
        if self.smoothing_tau_s < 0:
            raise ValueError(f"ViewpointConfig.smoothing_tau_s must be >= 0, got {self.smoothing_tau_s}")
        for name in ("yaw_limits_rad", "pitch_limits_rad"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"ViewpointConfig.{name}: need min < max, got {(lo, hi)}")
        f, u = np.asarray(self.forward_axis), np.asarray(self.up_axis)
        if abs(np.linalg.norm(f) - 1) > 1e-6 or abs(np.linalg.norm(u) - 1) > 1e-6 or abs(f @ u) > 1e-6:
            raise ValueError("ViewpointConfig.forward_axis and up_axis must be orthonormal")


@dataclass(frozen=True)
class ViewCommand:
    """Viewpoint command in radians."""

    yaw: float
    pitch: float


def head_yaw_pitch_in_torso(head_quat_w: np.ndarray, torso_quat_w: np.ndarray, config: ViewpointConfig) -> ViewCommand:
    """Yaw and pitch of the head's forward axis in the torso frame (no filtering)."""
    f = np.asarray(config.forward_axis, dtype=np.float64)
    u = np.asarray(config.up_axis, dtype=np.float64)
    left = np.cross(u, f)
    torso, head = np.asarray(torso_quat_w, dtype=np.float64), np.asarray(head_quat_w, dtype=np.float64)
    v = qm.apply(qm.unit(qm.multiply(qm.conjugate(torso), head)), f)
    yaw = math.atan2(float(v @ left), float(v @ f))
    pitch = math.atan2(-float(v @ u), math.hypot(float(v @ f), float(v @ left)))
    return ViewCommand(yaw, pitch)


def apply_dead_zone(x: float, dead_zone: float) -> float:
    """Continuous dead zone: ``sign(x) * max(|x| - dead_zone, 0)``."""
    return math.copysign(max(abs(x) - dead_zone, 0.0), x)


def viewpoint_step(
    previous: ViewCommand, head_quat_w: np.ndarray, torso_quat_w: np.ndarray, dt_s: float, config: ViewpointConfig
) -> ViewCommand:
    """One pure update: relative angles -> dead zone -> limits -> smoothing.

    Args:
        previous: The last command output.
        head_quat_w: Head orientation, w, x, y, z.
        torso_quat_w: Torso orientation (e.g. SMPL ``spine3``), w, x, y, z.
        dt_s: Seconds since the previous step.
        config: Settings.
    """
    raw = head_yaw_pitch_in_torso(head_quat_w, torso_quat_w, config)
    yaw = float(np.clip(apply_dead_zone(raw.yaw, config.dead_zone_rad), *config.yaw_limits_rad))
    pitch = float(np.clip(apply_dead_zone(raw.pitch, config.dead_zone_rad), *config.pitch_limits_rad))
    if config.smoothing_tau_s > 0:
        alpha = 1.0 - math.exp(-max(dt_s, 0.0) / config.smoothing_tau_s)
        yaw = previous.yaw + alpha * (yaw - previous.yaw)
        pitch = previous.pitch + alpha * (pitch - previous.pitch)
    return ViewCommand(yaw, pitch)


class ViewpointController:
    """Stateful wrapper of :func:`viewpoint_step` starting from straight ahead."""

    def __init__(self, config: ViewpointConfig | None = None) -> None:
        self.config = config or ViewpointConfig()
        self.command = ViewCommand(0.0, 0.0)

    def reset(self) -> None:
        """Back to straight ahead."""
        self.command = ViewCommand(0.0, 0.0)

    def step(self, head_quat_w: np.ndarray, torso_quat_w: np.ndarray, dt_s: float) -> ViewCommand:
        """Update with a new head/torso sample and return the command."""
        self.command = viewpoint_step(self.command, head_quat_w, torso_quat_w, dt_s, self.config)
        return self.command
