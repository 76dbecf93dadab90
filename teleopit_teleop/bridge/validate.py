"""Plausibility bounds on a parsed ``Tracking`` message, before anything converts or retargets it.

The parser (:mod:`.tracking`) already refuses what is not a pose (wrong joint count, text that is
not a number, NaN, a number beyond ``1e9``). :class:`TrackingValidator` refuses what is a pose but
cannot be the operator's:

* ``far_from_origin``: a position more than ``max_abs_m`` from the headset's tracking origin (the
  app's origin is where the operator stood when the session began);
* ``far_from_calibration``: a position more than ``max_offset_m`` from the operator's calibration
  point, the head (else the pelvis, else any tracked part) of the first accepted message of the
  connection; :meth:`TrackingValidator.reset` starts over (a new operator connection);
* ``bad_quat_norm``: a quaternion whose norm ``|q|`` is neither ~0 (the app's "untracked", which
  :mod:`teleopit_teleop.frames` turns into an absent part) nor within ``quat_norm_tol`` of 1
  (the app writes 6 decimals, so a unit quaternion comes within ~4e-6 of 1);
* ``body_span`` / ``hand_span``: a body joint more than ``max_body_span_m`` from the pelvis, a hand
  joint more than ``max_hand_span_m`` from the palm.

A refused message raises :class:`~teleopit_teleop.bridge.tracking.TrackingError` with that reason;
the server drops and counts it, so it never reaches IK. Positions are compared in Unity space
(distances do not depend on the axes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teleopit_teleop.bridge.tracking import TrackingError, UnityTracking

_UNTRACKED_NORM = 1e-6


@dataclass(frozen=True)
class PlausibilityConfig:
    """Bounds of :class:`TrackingValidator` (metres; the defaults fit a room-scale operator).

    Attributes:
        max_abs_m: Farthest position from the headset's tracking origin.
        max_offset_m: Farthest position from the operator's calibration point.
        quat_norm_tol: Largest ``abs(|q| - 1)`` of a tracked quaternion.
        max_body_span_m: Farthest body joint from the pelvis (SMPL joint 0).
        max_hand_span_m: Farthest hand joint from the palm (OpenXR joint 0).
    """

    max_abs_m: float = 20.0
    max_offset_m: float = 5.0
    quat_norm_tol: float = 0.05
    max_body_span_m: float = 2.0
    max_hand_span_m: float = 0.4

    def __post_init__(self) -> None:
        for name in ("max_abs_m", "max_offset_m", "quat_norm_tol", "max_body_span_m", "max_hand_span_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"PlausibilityConfig.{name} must be a finite number > 0, got {value!r}")
        if self.max_offset_m > self.max_abs_m:
            raise ValueError(
                f"PlausibilityConfig.max_offset_m ({self.max_offset_m}) must not exceed max_abs_m ({self.max_abs_m})"
            )


def _parts(tracking: UnityTracking) -> list[tuple[str, np.ndarray]]:
    """Every pose array of the message as ``(name, (N, 7))``."""
    parts: list[tuple[str, np.ndarray]] = []
    if tracking.head_pose7_u is not None:
        parts.append(("Head", tracking.head_pose7_u.reshape(1, 7)))
    if tracking.body_pose7_u is not None:
        parts.append(("Body", tracking.body_pose7_u))
    for name, hand in (("Hand.leftHand", tracking.left_hand), ("Hand.rightHand", tracking.right_hand)):
        if hand is not None:
            parts.append((name, hand.joints_pose7_u))
    for name, ctrl in (("Controller.left", tracking.left_controller), ("Controller.right", tracking.right_controller)):
        if ctrl is not None:
            parts.append((name, ctrl.pose7_u.reshape(1, 7)))
    return parts


class TrackingValidator:
    """Checks messages against :class:`PlausibilityConfig`; keeps the connection's calibration point.

    Example:
        >>> v = TrackingValidator()
        >>> ok = v.check(UnityTracking(0, head_pose7_u=np.array([0, 1.6, 0, 0, 0, 0, 1.0])))
        >>> v.check(UnityTracking(0, head_pose7_u=np.array([1e6, 1.6, 0, 0, 0, 0, 1.0])))
        Traceback (most recent call last):
        ...
        teleopit_teleop.bridge.tracking.TrackingError: tracking payload rejected (far_from_origin): ...
    """

    def __init__(self, config: PlausibilityConfig | None = None) -> None:
        self.config = config or PlausibilityConfig()
        self.calibration_u: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the calibration point (a new operator connection)."""
        self.calibration_u = None

    def check(self, tracking: UnityTracking) -> UnityTracking:
        """Return ``tracking`` unchanged if plausible; the first accepted one sets the calibration.

        Raises:
            TrackingError: The first bound it breaks (reason as in the module docstring).
        """
        cfg = self.config
        tracked_pos: list[np.ndarray] = []
        for name, poses in _parts(tracking):
            norms = np.linalg.norm(poses[:, 3:7], axis=1)
            tracked = norms > _UNTRACKED_NORM
            bad = tracked & (np.abs(norms - 1.0) > cfg.quat_norm_tol)
            if bad.any():
                i = int(np.argmax(bad))
                raise TrackingError("bad_quat_norm", f"{name}[{i}]: quaternion norm {norms[i]:.4g}")
            dist = np.linalg.norm(poses[:, 0:3], axis=1)
            if (dist > cfg.max_abs_m).any():
                i = int(np.argmax(dist))
                raise TrackingError(
                    "far_from_origin", f"{name}[{i}]: {dist[i]:.4g} m from the headset origin (limit {cfg.max_abs_m} m)"
                )
            tracked_pos.append(poses[tracked, 0:3])
        self._check_span("Body", tracking.body_pose7_u, cfg.max_body_span_m, "body_span")
        for name, hand in (("Hand.leftHand", tracking.left_hand), ("Hand.rightHand", tracking.right_hand)):
            if hand is not None:
                self._check_span(name, hand.joints_pose7_u, cfg.max_hand_span_m, "hand_span")
        positions = np.concatenate(tracked_pos) if tracked_pos else np.zeros((0, 3))
        if self.calibration_u is not None and len(positions):
            off = np.linalg.norm(positions - self.calibration_u, axis=1)
            if (off > cfg.max_offset_m).any():
                raise TrackingError(
                    "far_from_calibration",
                    f"a position {off.max():.4g} m from the operator's calibration point (limit {cfg.max_offset_m} m)",
                )
        if self.calibration_u is None:
            self.calibration_u = self._calibration_point(tracking)
        return tracking

    @staticmethod
    def _check_span(name: str, poses: np.ndarray | None, limit: float, reason: str) -> None:
        if poses is None or np.linalg.norm(poses[0, 3:7]) <= _UNTRACKED_NORM:
            return
        tracked = np.linalg.norm(poses[:, 3:7], axis=1) > _UNTRACKED_NORM
        span = np.linalg.norm(poses[:, 0:3] - poses[0, 0:3], axis=1)
        span[~tracked] = 0.0
        if (span > limit).any():
            i = int(np.argmax(span))
            raise TrackingError(reason, f"{name}[{i}]: {span[i]:.4g} m from joint 0 (limit {limit} m)")

    @staticmethod
    def _calibration_point(tracking: UnityTracking) -> np.ndarray | None:
        for _, poses in _parts(tracking):  # Head first, then Body (pelvis first), hands, controllers
            tracked = np.linalg.norm(poses[:, 3:7], axis=1) > _UNTRACKED_NORM
            if tracked.any():
                return poses[int(np.argmax(tracked)), 0:3].copy()
        return None
