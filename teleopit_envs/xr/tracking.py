"""Typed parsing of the headset's ``Tracking`` payload (still in Unity space).

The payload of a ``TO_CONTROLLER_FUNCTION`` frame whose ``functionName`` is
``"Tracking"`` carries a ``value`` (a JSON string or an object) of the form::

    {"Head": {"pose": "x,y,z,qx,qy,qz,qw", ...},
     "Body": {"joints": [{"p": "x,y,z,qx,qy,qz,qw", ...} * 24], ...},
     "Hand": {"leftHand": {"isActive": 1, "HandJointLocations": [{"p": ...} * 26]},
              "rightHand": {...}},
     "Controller": {"left": {"pose": ..., "axisX": 0.0, "axisY": 0.0, "grip": 0.0,
                             "trigger": 0.0, "axisClick": false, "primaryButton": false,
                             "secondaryButton": false, "menuButton": false},
                    "right": {...}},
     "timeStampNs": 1732613222842776064}

This is what the PICO headset app writes (``BotRunner64/pico-bridge``,
``Assets/Scripts/PicoBridge/Tracking/PicoTrackingCollector.cs``): the value is a raw JSON
object (a JSON string is accepted too), ``isActive`` is a JSON boolean, a controller without
an input device carries only its ``pose``, and ``timeStampNs`` is the headset's uptime
(``Time.realtimeSinceStartupAsDouble * 1e9``), not Unix time (:mod:`.clock` relates it to
the host's clock).

A section the operator did not enable is absent and parses to ``None``. A section that is
present but inactive or empty parses to ``None`` too and is named in
:attr:`UnityTracking.inactive`: an untracked hand (``"isActive": false``, ``"count": 0``,
``"HandJointLocations": []``) and a body without signal (``"Body": {"joints": [], "len": 0}``).
The rest of such a message is used. A section that is present, non-empty and malformed
(wrong joint count, bad pose string, NaN, a number too large for a float) rejects the whole
message with a :class:`TrackingError` naming the reason; callers drop and count it.
Values stay in Unity space (X right, Y up, Z back) and Unity order
(x, y, z, qx, qy, qz, qw); :mod:`teleopit_envs.xr.unity` converts them.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from teleopit_envs.errors import TeleopitEnvsError
from teleopit_envs.xr.skeleton import NUM_BODY_JOINTS, NUM_HAND_JOINTS

POSE7_SIZE = 7
MAX_ABS_NUMBER = 1e9
"""Largest magnitude accepted for a number before conversion (poses, axes; not ``timeStampNs``)."""
MAX_TIMESTAMP_NS = 2**63 - 1

INACTIVE_KINDS = ("left_hand", "right_hand", "body")
"""Sections that can arrive inactive or empty (counted per kind by the server)."""

XR_RAW_TOPIC = "/xr/raw"
"""The MCAP topic on which a teleop session records each headset message (its ``tracking`` field is this payload)."""


class TrackingError(TeleopitEnvsError, ValueError):
    """A ``Tracking`` payload that cannot be used.

    Attributes:
        reason: Short machine-readable reason, used as a drop counter key.
    """

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(f"tracking payload rejected ({reason}): {message}")
        self.reason = reason


@dataclass(frozen=True)
class UnityHand:
    """One hand as sent by the headset.

    Attributes:
        is_active: Hand tracking quality flag (``isActive`` != 0).
        joints_pose7_u: ``(26, 7)`` joint poses, Unity space, ``x,y,z,qx,qy,qz,qw``.
        scale: Hand scale reported by the headset.
    """

    is_active: bool
    joints_pose7_u: np.ndarray
    scale: float = 1.0


@dataclass(frozen=True)
class UnityController:
    """One controller as sent by the headset (pose in Unity space, Unity order)."""

    pose7_u: np.ndarray
    axis_x: float = 0.0
    axis_y: float = 0.0
    grip: float = 0.0
    trigger: float = 0.0
    axis_click: bool = False
    primary_button: bool = False
    secondary_button: bool = False
    menu_button: bool = False


@dataclass(frozen=True)
class UnityTracking:
    """One parsed ``Tracking`` message, still in Unity space.

    Attributes:
        timestamp_ns: Headset timestamp ``timeStampNs``: the app's uptime clock in ns, not Unix
            time (0 if absent).
        head_pose7_u: ``(7,)`` headset pose or ``None``.
        body_pose7_u: ``(24, 7)`` SMPL-order body joint poses or ``None``.
        left_hand: Left hand or ``None``.
        right_hand: Right hand or ``None``.
        left_controller: Left controller or ``None``.
        right_controller: Right controller or ``None``.
        inactive: Sections that were present but inactive or empty (names from
            :data:`INACTIVE_KINDS`); they parse to ``None``.
    """

    timestamp_ns: int
    head_pose7_u: np.ndarray | None = None
    body_pose7_u: np.ndarray | None = None
    left_hand: UnityHand | None = None
    right_hand: UnityHand | None = None
    left_controller: UnityController | None = None
    right_controller: UnityController | None = None
    inactive: tuple[str, ...] = ()


def _finite_float(value: Any, where: str) -> float:
    """``value`` (a JSON number or numeric text) as a float, checked before conversion.

    Raises:
        TrackingError: ``bad_field`` (not a number), ``out_of_range`` (an integer or float beyond
            :data:`MAX_ABS_NUMBER`, e.g. a 400-digit integer), ``non_finite`` (NaN, inf).
    """
    if isinstance(value, bool):
        raise TrackingError("bad_field", f"{where}: expected a number, got {value!r}")
    if isinstance(value, int):
        if abs(value) > MAX_ABS_NUMBER:
            raise TrackingError("out_of_range", f"{where}: integer of {len(str(abs(value)))} digits")
        return float(value)
    if isinstance(value, str):
        text = value.strip()
        if len(text) > 32:
            raise TrackingError("out_of_range", f"{where}: number text of {len(text)} characters")
        try:
            value = float(text)
        except ValueError:
            raise TrackingError("bad_pose", f"{where}: {text!r} is not a number") from None
    if not isinstance(value, float):
        raise TrackingError("bad_field", f"{where}: expected a number, got {type(value).__name__}")
    if not math.isfinite(value):
        raise TrackingError("non_finite", f"{where}: {value}")
    if abs(value) > MAX_ABS_NUMBER:
        raise TrackingError("out_of_range", f"{where}: {value:g}")
    return value


def parse_pose7(text: Any, where: str) -> np.ndarray:
    """Parse ``"x,y,z,qx,qy,qz,qw"`` into a ``(7,)`` float array.

    Raises:
        TrackingError: ``bad_pose`` for a wrong type or count, ``non_finite`` for NaN/inf.
    """
    if isinstance(text, str):
        if len(text) > 7 * 33:
            raise TrackingError("bad_pose", f"{where}: pose text of {len(text)} characters")
        parts: list[Any] = text.split(",")
        if len(parts) != POSE7_SIZE:
            raise TrackingError("bad_pose", f"{where}: expected 7 comma-separated values, got {len(parts)}")
    elif isinstance(text, list) and len(text) == POSE7_SIZE:
        parts = text
    else:
        raise TrackingError("bad_pose", f"{where}: expected a pose string, got {type(text).__name__}")
    values = [_finite_float(p, where) for p in parts]
    return np.asarray(values, dtype=np.float64)


def _obj(data: Any, where: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise TrackingError("bad_field", f"{where}: expected an object")
    return data


def _number(data: dict[str, Any], key: str, where: str) -> float:
    value = data.get(key, 0.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TrackingError("bad_field", f"{where}.{key}: expected a number, got {type(value).__name__}")
    return _finite_float(value, f"{where}.{key}")


def _flag(data: dict[str, Any], key: str) -> bool:
    value = data.get(key, False)
    return bool(value) if isinstance(value, (bool, int, float)) else False


def _timestamp(data: dict[str, Any]) -> int:
    """``timeStampNs`` as an int; 0 when absent; out of ``[0, 2**63)`` or not a number is refused.

    Raises:
        TrackingError: ``bad_timestamp``.
    """
    value = data.get("timeStampNs")
    if value is None:
        return 0
    if (isinstance(value, str) and len(value) <= 20 and value.strip().isdigit()) or (
        isinstance(value, float) and math.isfinite(value) and 0 <= value < MAX_TIMESTAMP_NS
    ):
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_TIMESTAMP_NS:
        shown = f"{len(str(value))}-digit integer" if isinstance(value, int) else repr(value)[:40]
        raise TrackingError("bad_timestamp", f"timeStampNs: {shown}")
    return value


def _joint_list(entries: Any, key: str, count: int, where: str) -> np.ndarray:
    if not isinstance(entries, list):
        raise TrackingError("missing_joints", f"{where}: expected a joint list, got {type(entries).__name__}")
    if len(entries) != count:
        raise TrackingError("missing_joints", f"{where}: expected {count} joints, got {len(entries)}")
    out = np.empty((count, POSE7_SIZE))
    for i, entry in enumerate(entries):
        joint = _obj(entry, f"{where}[{i}]")
        if key not in joint:
            raise TrackingError("missing_joints", f"{where}[{i}]: no '{key}'")
        out[i] = parse_pose7(joint[key], f"{where}[{i}].{key}")
    return out


def _parse_hand(data: Any, where: str) -> UnityHand | None:
    """A hand, or ``None`` when it is inactive or has no joints (the app's untracked hand)."""
    hand = _obj(data, where)
    entries = hand.get("HandJointLocations")
    if not _flag(hand, "isActive") or entries is None or entries == []:
        return None
    joints = _joint_list(entries, "p", NUM_HAND_JOINTS, f"{where}.HandJointLocations")
    scale = _number(hand, "scale", where) if "scale" in hand else 1.0
    return UnityHand(is_active=True, joints_pose7_u=joints, scale=scale)


def _parse_body(data: Any) -> np.ndarray | None:
    """The 24 body joints, or ``None`` for a body without signal (``joints: []``, ``len: 0``)."""
    body = _obj(data, "Body")
    entries = body.get("joints")
    if entries is None or entries == []:
        return None
    return _joint_list(entries, "p", NUM_BODY_JOINTS, "Body.joints")


def _parse_controller(data: Any, where: str) -> UnityController:
    ctrl = _obj(data, where)
    return UnityController(
        pose7_u=parse_pose7(ctrl.get("pose"), f"{where}.pose"),
        axis_x=_number(ctrl, "axisX", where),
        axis_y=_number(ctrl, "axisY", where),
        grip=_number(ctrl, "grip", where),
        trigger=_number(ctrl, "trigger", where),
        axis_click=_flag(ctrl, "axisClick"),
        primary_button=_flag(ctrl, "primaryButton"),
        secondary_button=_flag(ctrl, "secondaryButton"),
        menu_button=_flag(ctrl, "menuButton"),
    )


def parse_tracking(value: str | bytes | dict[str, Any]) -> UnityTracking:
    """Parse a ``Tracking`` value (JSON text or already-decoded object).

    Args:
        value: The ``value`` field of the function payload.

    Returns:
        The typed message, in Unity space.

    Raises:
        TrackingError: The payload is unusable; ``reason`` names why.
    """
    if isinstance(value, (str, bytes)):
        try:
            value = json.loads(value)
        except (ValueError, UnicodeDecodeError) as exc:
            raise TrackingError("not_json", str(exc)) from None
    data = _obj(value, "Tracking")
    inactive: list[str] = []
    head = None
    if "Head" in data:
        head = parse_pose7(_obj(data["Head"], "Head").get("pose"), "Head.pose")
    body = None
    if "Body" in data:
        body = _parse_body(data["Body"])
        if body is None:
            inactive.append("body")
    left_hand = right_hand = None
    if "Hand" in data:
        hands = _obj(data["Hand"], "Hand")
        if "leftHand" in hands:
            left_hand = _parse_hand(hands["leftHand"], "Hand.leftHand")
            if left_hand is None:
                inactive.append("left_hand")
        if "rightHand" in hands:
            right_hand = _parse_hand(hands["rightHand"], "Hand.rightHand")
            if right_hand is None:
                inactive.append("right_hand")
    left_ctrl = right_ctrl = None
    if "Controller" in data:
        ctrls = _obj(data["Controller"], "Controller")
        if "left" in ctrls:
            left_ctrl = _parse_controller(ctrls["left"], "Controller.left")
        if "right" in ctrls:
            right_ctrl = _parse_controller(ctrls["right"], "Controller.right")
    stamp = _timestamp(data)
    if stamp == 0 and isinstance(data.get("Head"), dict):
        stamp = _timestamp(data["Head"])
    return UnityTracking(
        timestamp_ns=stamp,
        head_pose7_u=head,
        body_pose7_u=body,
        left_hand=left_hand,
        right_hand=right_hand,
        left_controller=left_ctrl,
        right_controller=right_ctrl,
        inactive=tuple(inactive),
    )


def format_pose7(pose7: np.ndarray) -> str:
    """Format a ``(7,)`` pose as the wire's comma-separated string (1e-6 resolution)."""
    return ",".join(f"{float(v):.6f}" for v in pose7)


def _encode_hand(hand: UnityHand) -> dict[str, Any]:
    if not hand.is_active:  # what the app writes for an untracked hand
        return {"isActive": False, "count": 0, "scale": 1.0, "HandJointLocations": []}
    return {
        "isActive": True,
        "count": NUM_HAND_JOINTS,
        "scale": hand.scale,
        "HandJointLocations": [{"p": format_pose7(p), "s": 15, "r": 0.01} for p in hand.joints_pose7_u],
    }


def _encode_controller(ctrl: UnityController) -> dict[str, Any]:
    return {
        "axisX": ctrl.axis_x,
        "axisY": ctrl.axis_y,
        "grip": ctrl.grip,
        "trigger": ctrl.trigger,
        "axisClick": ctrl.axis_click,
        "primaryButton": ctrl.primary_button,
        "secondaryButton": ctrl.secondary_button,
        "menuButton": ctrl.menu_button,
        "pose": format_pose7(ctrl.pose7_u),
    }


def encode_tracking(tracking: UnityTracking) -> dict[str, Any]:
    """Inverse of :func:`parse_tracking`: the wire object a headset would send."""
    stamp = int(tracking.timestamp_ns)
    out: dict[str, Any] = {}
    if tracking.head_pose7_u is not None:
        out["Head"] = {"pose": format_pose7(tracking.head_pose7_u), "status": 1, "timeStampNs": stamp, "handMode": 2}
    if tracking.body_pose7_u is not None:
        out["Body"] = {
            "dt": 0,
            "flags": 0,
            "timeStampNs": stamp,
            "joints": [{"p": format_pose7(p), "t": 0, "va": "0,0,0,0,0,0", "wva": "0,0,0,0,0,0"} for p in tracking.body_pose7_u],
        }
    if tracking.left_hand is not None or tracking.right_hand is not None:
        hand: dict[str, Any] = {}
        if tracking.left_hand is not None:
            hand["leftHand"] = _encode_hand(tracking.left_hand)
        if tracking.right_hand is not None:
            hand["rightHand"] = _encode_hand(tracking.right_hand)
        out["Hand"] = hand
    if tracking.left_controller is not None or tracking.right_controller is not None:
        ctrl: dict[str, Any] = {"timeStampNs": stamp}
        if tracking.left_controller is not None:
            ctrl["left"] = _encode_controller(tracking.left_controller)
        if tracking.right_controller is not None:
            ctrl["right"] = _encode_controller(tracking.right_controller)
        out["Controller"] = ctrl
    out["timeStampNs"] = stamp
    return out
