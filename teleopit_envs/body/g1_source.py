"""The G1's own links as a "human" skeleton (joint names = G1 body names).

Used to retarget G1 keypoints (e.g. another G1 dataset's link poses) and to check the retargeter:
a clip's own forward kinematics retargeted with ``assets/body/g1_keypoints.toml`` must give the clip back.
The rest pose is the G1 with identity root and zero joints (facing +X).
"""

from __future__ import annotations

import numpy as np

from teleopit_envs.body.frame import HumanFrame, HumanMotion
from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.robots.g1_kinematics import G1Kinematics


def clip_to_human_motion(clip: MotionClip) -> HumanMotion:
    """FK of every G1 body of ``clip`` as a :class:`HumanMotion` (bodies 1.. as joints)."""
    kin = G1Kinematics()
    model = kin.model
    clip = clip.in_model_order()
    bodies = np.arange(1, model.nbody)
    names = tuple(model.body(int(i)).name for i in bodies)
    pos, quat, _ = kin.poses_over_time(clip.root_pos, clip.root_quat_wxyz, clip.joint_pos, body_ids=bodies)
    d = kin.set_pose(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(len(kin.idx.qpos_adr)))
    rest = HumanFrame(0.0, names, d.xpos[1:].copy(), d.xquat[1:].copy(), np.ones(len(names), dtype=bool))
    return HumanMotion(clip.name, clip.fps, names, pos, quat, rest, np.zeros((0, 3)), clip.source)
