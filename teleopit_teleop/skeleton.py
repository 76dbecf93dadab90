"""Re-export: the XR joint layouts live in :mod:`teleopit_envs.xr.skeleton` (the body retargeter reads them too)."""

from teleopit_envs.xr.skeleton import (
    BODY_INDEX,
    HAND_INDEX,
    HAND_JOINT_NAMES,
    NUM_BODY_JOINTS,
    NUM_HAND_JOINTS,
    SMPL_JOINT_NAMES,
    SMPL_PARENTS,
)

__all__ = [
    "BODY_INDEX",
    "HAND_INDEX",
    "HAND_JOINT_NAMES",
    "NUM_BODY_JOINTS",
    "NUM_HAND_JOINTS",
    "SMPL_JOINT_NAMES",
    "SMPL_PARENTS",
]
