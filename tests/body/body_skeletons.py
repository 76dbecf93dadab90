"""Constructed skeletons for the body tests (written as BVH text by the tests themselves)."""

from __future__ import annotations

import numpy as np

from teleopit_envs.body.bvh import BvhJoint

ROOT_CH = ("Xposition", "Yposition", "Zposition", "Yrotation", "Xrotation", "Zrotation")
ROT_CH = ("Yrotation", "Xrotation", "Zrotation")

# name, parent, offset (cm, Y up, facing +Z): the Xsens hierarchy with round numbers.
_XSENS = (
    ("Hips", "", (0, 0, 0)),
    ("Chest", "Hips", (0, 10, 0)),
    ("Chest2", "Chest", (0, 11, 0)),
    ("Chest3", "Chest2", (0, 10, 0)),
    ("Chest4", "Chest3", (0, 10, 0)),
    ("Neck", "Chest4", (0, 14, 0)),
    ("Head", "Neck", (0, 10, 0)),
    ("RightCollar", "Chest4", (-3, 8, 0)),
    ("RightShoulder", "RightCollar", (-15, 0, 0)),
    ("RightElbow", "RightShoulder", (0, -31, 0)),
    ("RightWrist", "RightElbow", (0, -26, 0)),
    ("LeftCollar", "Chest4", (3, 8, 0)),
    ("LeftShoulder", "LeftCollar", (15, 0, 0)),
    ("LeftElbow", "LeftShoulder", (0, -31, 0)),
    ("LeftWrist", "LeftElbow", (0, -26, 0)),
    ("RightHip", "Hips", (-8, 0, 0)),
    ("RightKnee", "RightHip", (0, -43, 0)),
    ("RightAnkle", "RightKnee", (0, -42, 0)),
    ("RightToe", "RightAnkle", (0, -8, 17)),
    ("LeftHip", "Hips", (8, 0, 0)),
    ("LeftKnee", "LeftHip", (0, -43, 0)),
    ("LeftAnkle", "LeftKnee", (0, -42, 0)),
    ("LeftToe", "LeftAnkle", (0, -8, 17)),
)
_ENDS = {"Head": (0, 18, 0), "RightWrist": (0, -19, 0), "LeftWrist": (0, -19, 0), "RightToe": (0, -1, 7), "LeftToe": (0, -1, 7)}
HIP_HEIGHT_CM = 94.0  # 43 + 42 + 8 + 1 above the toe-tip end sites


def xsens_like() -> tuple[BvhJoint, ...]:
    """A 23-joint skeleton with the Xsens names and channel layout, in parse (depth-first) order."""
    names = [n for n, _, _ in _XSENS]
    joints = []
    for name, parent, off in _XSENS:
        ends = (np.array(_ENDS[name], float),) if name in _ENDS else ()
        joints.append(
            BvhJoint(name, names.index(parent) if parent else -1, np.array(off, float), ROOT_CH if not parent else ROT_CH, ends)
        )
    # depth-first order as a file lists it: children of a joint follow it
    order: list[int] = []

    def visit(i: int) -> None:
        order.append(i)
        for c, j in enumerate(joints):
            if j.parent == i:
                visit(c)

    visit(0)
    remap = {old: new for new, old in enumerate(order)}
    return tuple(
        BvhJoint(
            joints[i].name,
            remap[joints[i].parent] if joints[i].parent >= 0 else -1,
            joints[i].offset,
            joints[i].channels,
            joints[i].end_offsets,
        )
        for i in order
    )


def channel_values(
    joints: tuple[BvhJoint, ...], frames: int, root_pos_cm: np.ndarray, rot_deg: dict[str, np.ndarray]
) -> np.ndarray:
    """(T, C) values: root translation (T, 3) and per-joint (T, 3) Y, X, Z rotations (others zero)."""
    cols = []
    for j in joints:
        if j.parent < 0:
            cols.append(root_pos_cm)
        cols.append(rot_deg.get(j.name, np.zeros((frames, 3))))
    return np.concatenate(cols, axis=1)


def xsens_walk_bvh(seconds: float = 2.0, fps: float = 60.0, speed_cm_s: float = 100.0, scale: float = 1.0) -> str:
    """BVH text: the Xsens-like skeleton walking straight ahead (BVH +Z) at ``speed_cm_s``."""
    from teleopit_envs.body.bvh import BvhJoint, format_bvh

    joints = tuple(
        BvhJoint(j.name, j.parent, j.offset * scale, j.channels, tuple(e * scale for e in j.end_offsets)) for j in xsens_like()
    )
    t = np.arange(int(seconds * fps) + 1) / fps
    n = t.size
    swing = 20.0 * np.sin(2 * np.pi * t)
    z3 = np.zeros(n)
    root = np.stack([z3, np.full(n, HIP_HEIGHT_CM * scale), speed_cm_s * t * scale], axis=1)
    rots = {
        "LeftHip": np.stack([z3, swing, z3], axis=1),
        "RightHip": np.stack([z3, -swing, z3], axis=1),
        "LeftKnee": np.stack([z3, 10 + 10 * np.cos(2 * np.pi * t), z3], axis=1),
        "RightKnee": np.stack([z3, 10 - 10 * np.cos(2 * np.pi * t), z3], axis=1),
        "LeftShoulder": np.stack([z3, -swing, z3], axis=1),
        "RightShoulder": np.stack([z3, swing, z3], axis=1),
    }
    return format_bvh(joints, 1.0 / fps, channel_values(joints, n, root, rots))


def xsens_squat_bvh(seconds: float = 2.0, fps: float = 60.0, depth_deg: float = 45.0) -> tuple[str, np.ndarray]:
    """BVH text of a squat (feet flat and fixed) and the (T,) hip height in cm."""
    from teleopit_envs.body.bvh import format_bvh

    joints = xsens_like()
    t = np.arange(int(seconds * fps) + 1) / fps
    n = t.size
    theta = depth_deg * np.sin(np.pi * t / seconds) ** 2
    z3 = np.zeros(n)
    hip_h = HIP_HEIGHT_CM - 85.0 * (1.0 - np.cos(np.radians(theta)))
    # thigh 43, shin 42: the ankle stays (nearly) under the hip
    root = np.stack([z3, hip_h, z3], axis=1)
    rots = {}
    for side in ("Left", "Right"):
        rots[f"{side}Hip"] = np.stack([z3, -theta, z3], axis=1)
        rots[f"{side}Knee"] = np.stack([z3, 2 * theta, z3], axis=1)
        rots[f"{side}Ankle"] = np.stack([z3, -theta, z3], axis=1)
    return format_bvh(joints, 1.0 / fps, channel_values(joints, n, root, rots)), hip_h
