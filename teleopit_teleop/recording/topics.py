"""Recorded topics: names, JSON schemas and payload builders.

All channels use ``message_encoding="json"`` with a ``jsonschema`` schema, which
Foxglove displays directly; the recorder adds Foxglove views of ``/events`` and ``/robot/state``
(:mod:`teleopit_teleop.recording.foxglove`). Sizes follow the configured hands: with the G1's 29 body
joints, two 6-DoF hands (12) and the 2-DoF neck, ``/robot/state.joint_pos`` has 43
entries and ``/reference/action.action`` 50 (root position 3, root quaternion w,x,y,z 4,
then the 43 joints).
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from teleopit_envs.xr.tracking import XR_RAW_TOPIC, TrackingError, parse_tracking

ROBOT_STATE = "/robot/state"
REFERENCE_ACTION = "/reference/action"
XR_RAW = XR_RAW_TOPIC
CAMERA_NECK = "/camera/neck/compressed"
EVENTS = "/events"

_NUM_ARRAY = {"type": "array", "items": {"type": "number"}}
_XYZ = {k: {"type": "number"} for k in "xyz"}
_POSE = {
    "type": "object",
    "title": "foxglove.Pose",
    "properties": {
        "position": {"type": "object", "title": "foxglove.Vector3", "properties": _XYZ},
        "orientation": {"type": "object", "title": "foxglove.Quaternion", "properties": {**_XYZ, "w": {"type": "number"}}},
    },
}
_POSES = {"type": "array", "items": _POSE}


@dataclass(frozen=True)
class TopicSpec:
    """One recorded topic.

    Attributes:
        topic: Topic name.
        schema_name: Schema name shown in viewers.
        schema: JSON schema of a message.
    """

    topic: str
    schema_name: str
    schema: dict[str, Any]

    @property
    def schema_bytes(self) -> bytes:
        """The schema as UTF-8 JSON."""
        return json.dumps(self.schema, sort_keys=True).encode("utf-8")


TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(
        ROBOT_STATE,
        "teleopit.RobotState",
        {
            "type": "object",
            "title": "teleopit.RobotState",
            "description": "Measured state: 29 body, active hand joints, 2 neck (43 with two 6-DoF hands).",
            "properties": {
                "timestamp_ns": {"type": "integer"},
                "joint_pos": _NUM_ARRAY,
                "joint_vel": _NUM_ARRAY,
                "root_pos_w": _NUM_ARRAY,
                "root_quat_w": _NUM_ARRAY,
                "mode": {"type": "string"},
            },
            "required": ["timestamp_ns", "joint_pos"],
        },
    ),
    TopicSpec(
        REFERENCE_ACTION,
        "teleopit.ReferenceAction",
        {
            "type": "object",
            "title": "teleopit.ReferenceAction",
            "description": "Absolute reference: root pos 3, root quat w,x,y,z 4, 29 body, hand, 2 neck (50).",
            "properties": {"timestamp_ns": {"type": "integer"}, "action": _NUM_ARRAY, "fresh": {"type": "boolean"}},
            "required": ["timestamp_ns", "action"],
        },
    ),
    TopicSpec(
        XR_RAW,
        "teleopit.XRRaw",
        {
            "type": "object",
            "title": "teleopit.XRRaw",
            "description": "The headset's Tracking object as received, and its poses as numbers (both in Unity space: "
            "x right, y up, z back).",
            "properties": {
                "timestamp_ns": {"type": "integer"},
                "source_timestamp_ns": {"type": "integer"},
                "tracking": {
                    "type": "object",
                    "description": "The wire object (poses as 'x,y,z,qx,qy,qz,qw' strings); replays parse this.",
                },
                "poses_u": {
                    "type": "object",
                    "description": "The tracking's poses as numbers, sections the headset did not send absent.",
                    "properties": {
                        "head": _POSE,
                        "body": {**_POSES, "description": "24 SMPL joints"},
                        "left_hand": {**_POSES, "description": "26 OpenXR hand joints"},
                        "right_hand": {**_POSES, "description": "26 OpenXR hand joints"},
                        "left_controller": _POSE,
                        "right_controller": _POSE,
                    },
                },
            },
            "required": ["timestamp_ns", "tracking"],
        },
    ),
    TopicSpec(
        CAMERA_NECK,
        "foxglove.CompressedImage",
        {
            "type": "object",
            "title": "foxglove.CompressedImage",
            "properties": {
                "timestamp": {
                    "type": "object",
                    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
                },
                "frame_id": {"type": "string"},
                "data": {"type": "string", "contentEncoding": "base64"},
                "format": {"type": "string"},
            },
            "required": ["timestamp", "frame_id", "data", "format"],
        },
    ),
    TopicSpec(
        EVENTS,
        "teleopit.Event",
        {
            "type": "object",
            "title": "teleopit.Event",
            "description": "Mode changes, staleness, process restarts, recording errors.",
            "properties": {"timestamp_ns": {"type": "integer"}, "kind": {"type": "string"}, "detail": {"type": "string"}},
            "required": ["timestamp_ns", "kind"],
        },
    ),
)

TOPIC_BY_NAME: dict[str, TopicSpec] = {t.topic: t for t in TOPICS}


def _floats(values: np.ndarray | list[float]) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=np.float64).ravel()]


def robot_state_msg(
    timestamp_ns: int,
    joint_pos: np.ndarray,
    joint_vel: np.ndarray | None = None,
    root_pos_w: np.ndarray | None = None,
    root_quat_w: np.ndarray | None = None,
    mode: str | None = None,
) -> dict[str, Any]:
    """A ``/robot/state`` message."""
    msg: dict[str, Any] = {"timestamp_ns": int(timestamp_ns), "joint_pos": _floats(joint_pos)}
    if joint_vel is not None:
        msg["joint_vel"] = _floats(joint_vel)
    if root_pos_w is not None:
        msg["root_pos_w"] = _floats(root_pos_w)
    if root_quat_w is not None:
        msg["root_quat_w"] = _floats(root_quat_w)
    if mode is not None:
        msg["mode"] = mode
    return msg


def reference_action_msg(timestamp_ns: int, action: np.ndarray, fresh: bool = True) -> dict[str, Any]:
    """A ``/reference/action`` message."""
    return {"timestamp_ns": int(timestamp_ns), "action": _floats(action), "fresh": bool(fresh)}


def _pose(p7: np.ndarray) -> dict[str, dict[str, float]]:
    x, y, z, qx, qy, qz, qw = (float(v) for v in p7)
    return {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


def tracking_poses(tracking: dict[str, Any]) -> dict[str, Any] | None:
    """The numeric ``poses_u`` of a wire Tracking object (``None`` if it does not parse)."""
    try:
        t = parse_tracking(tracking)
    except (TrackingError, ValueError, TypeError):
        return None
    out: dict[str, Any] = {}
    if t.head_pose7_u is not None:
        out["head"] = _pose(t.head_pose7_u)
    if t.body_pose7_u is not None:
        out["body"] = [_pose(p) for p in t.body_pose7_u]
    for side, hand in (("left", t.left_hand), ("right", t.right_hand)):
        if hand is not None:
            out[f"{side}_hand"] = [_pose(p) for p in hand.joints_pose7_u]
    for side, ctrl in (("left", t.left_controller), ("right", t.right_controller)):
        if ctrl is not None:
            out[f"{side}_controller"] = _pose(ctrl.pose7_u)
    return out


def xr_raw_msg(timestamp_ns: int, tracking: dict[str, Any], source_timestamp_ns: int = 0) -> dict[str, Any]:
    """A ``/xr/raw`` message: ``tracking`` as on the wire, plus its poses as numbers (``poses_u``)."""
    msg = {"timestamp_ns": int(timestamp_ns), "source_timestamp_ns": int(source_timestamp_ns), "tracking": tracking}
    poses = tracking_poses(tracking)
    if poses is not None:
        msg["poses_u"] = poses
    return msg


def compressed_image_msg(timestamp_ns: int, data: bytes, fmt: str = "jpeg", frame_id: str = "neck_camera") -> dict[str, Any]:
    """A ``foxglove.CompressedImage`` message."""
    sec, nsec = divmod(int(timestamp_ns), 1_000_000_000)
    return {
        "timestamp": {"sec": sec, "nsec": nsec},
        "frame_id": frame_id,
        "data": base64.b64encode(data).decode("ascii"),
        "format": fmt,
    }


def event_msg(timestamp_ns: int, kind: str, detail: str = "") -> dict[str, Any]:
    """An ``/events`` message."""
    return {"timestamp_ns": int(timestamp_ns), "kind": kind, "detail": detail}
