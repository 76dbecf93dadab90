"""Re-export: the Unity -> project conversion lives in :mod:`teleopit_envs.xr.unity` (done once, there).

The body retargeter and the hand recordings reader in :mod:`teleopit_envs` convert with it too.
"""

from teleopit_envs.xr.unity import (
    UNITY_TO_ZUP,
    unity_pos_to_zup,
    unity_pose7_to_zup,
    unity_quat_xyzw_to_zup_wxyz,
    unity_to_xr_frame,
    zup_pos_to_unity,
    zup_quat_wxyz_to_unity_xyzw,
    zup_to_unity_pose7,
)

__all__ = [
    "UNITY_TO_ZUP",
    "unity_pos_to_zup",
    "unity_pose7_to_zup",
    "unity_quat_xyzw_to_zup_wxyz",
    "unity_to_xr_frame",
    "zup_pos_to_unity",
    "zup_quat_wxyz_to_unity_xyzw",
    "zup_to_unity_pose7",
]
