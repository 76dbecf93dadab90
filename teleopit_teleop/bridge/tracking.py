"""Re-export: the ``Tracking`` payload parser lives in :mod:`teleopit_envs.xr.tracking`.

``from teleopit_teleop.bridge.tracking import parse_tracking`` (the documented path) keeps working; the hand
recordings reader in :mod:`teleopit_envs` parses session files with the same code.
"""

from teleopit_envs.xr.tracking import (
    INACTIVE_KINDS,
    MAX_ABS_NUMBER,
    MAX_TIMESTAMP_NS,
    POSE7_SIZE,
    XR_RAW_TOPIC,
    TrackingError,
    UnityController,
    UnityHand,
    UnityTracking,
    encode_tracking,
    format_pose7,
    parse_pose7,
    parse_tracking,
)

__all__ = [
    "INACTIVE_KINDS",
    "MAX_ABS_NUMBER",
    "MAX_TIMESTAMP_NS",
    "POSE7_SIZE",
    "XR_RAW_TOPIC",
    "TrackingError",
    "UnityController",
    "UnityHand",
    "UnityTracking",
    "encode_tracking",
    "format_pose7",
    "parse_pose7",
    "parse_tracking",
]
