"""The LAFAN1 mapping on a small BVH with the LAFAN1 hierarchy that the test writes itself.

The skeleton is built from the G1's own geometry (so the answer is known): each LAFAN1 joint sits
on a G1 body, its global orientation is the body's times the mapping's offset inverse, and the
file stores local Z-Y-X Euler angles in centimetres, Y up, like LAFAN1. Retargeting must give the
G1 poses back (up to the small non-rigidity of skipping G1 links between joints).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from teleopit_envs.body.bvh import UP_AXIS_TO_ZUP, BvhJoint, format_bvh, load_bvh
from teleopit_envs.body.calibration import calibrate
from teleopit_envs.body.ik_model import build_ik_model
from teleopit_envs.body.mapping import load_mapping
from teleopit_envs.body.offline import retarget_motion
from teleopit_envs.body.retargeter import RetargetConfig

# LAFAN1 joint -> parent, G1 body it sits on
LAFAN1 = (
    ("Hips", "", "pelvis"),
    ("LeftUpLeg", "Hips", "left_hip_yaw_link"),
    ("LeftLeg", "LeftUpLeg", "left_knee_link"),
    ("LeftFoot", "LeftLeg", "left_ankle_roll_link"),
    ("LeftToe", "LeftFoot", "left_ankle_roll_link"),
    ("RightUpLeg", "Hips", "right_hip_yaw_link"),
    ("RightLeg", "RightUpLeg", "right_knee_link"),
    ("RightFoot", "RightLeg", "right_ankle_roll_link"),
    ("RightToe", "RightFoot", "right_ankle_roll_link"),
    ("Spine", "Hips", "torso_link"),
    ("Spine1", "Spine", "torso_link"),
    ("Spine2", "Spine1", "torso_link"),
    ("Neck", "Spine2", "torso_link"),
    ("Head", "Neck", "torso_link"),
    ("LeftShoulder", "Spine2", "torso_link"),
    ("LeftArm", "LeftShoulder", "left_shoulder_yaw_link"),
    ("LeftForeArm", "LeftArm", "left_elbow_link"),
    ("LeftHand", "LeftForeArm", "left_wrist_yaw_link"),
    ("RightShoulder", "Spine2", "torso_link"),
    ("RightArm", "RightShoulder", "right_shoulder_yaw_link"),
    ("RightForeArm", "RightArm", "right_elbow_link"),
    ("RightHand", "RightForeArm", "right_wrist_yaw_link"),
)
EXTRA_OFFSET_M = {
    "LeftToe": (0.12, 0, -0.03),
    "RightToe": (0.12, 0, -0.03),
    "Spine": (0, 0, 0.05),
    "Spine1": (0, 0, 0.1),
    "Spine2": (0, 0, 0.2),
    "Neck": (0, 0, 0.35),
    "Head": (0, 0, 0.45),
    "LeftShoulder": (0, 0.05, 0.25),
    "RightShoulder": (0, -0.05, 0.25),
}


def _write_lafan1_bvh(path, clip, mapping):
    ik = build_ik_model(mapping)
    calib = calibrate(mapping, ik, mapping.nominal_height)
    offset_by_joint = {t.orientation_joint: calib.rot_offset_wxyz[i] for i, t in enumerate(calib.tasks)}
    model = ik.model
    data = mujoco.MjData(model)
    m = UP_AXIS_TO_ZUP["y"]
    names = [n for n, _, _ in LAFAN1]

    def poses(q):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        rots, pos = [], []
        for name, _, body in LAFAN1:
            b = model.body(body).id
            r_body = data.xmat[b].reshape(3, 3)
            c = offset_by_joint.get(name, np.array([1.0, 0, 0, 0]))
            r_h = r_body @ Rotation.from_quat(np.r_[c[1:], c[0]]).as_matrix().T  # R_h = R_body C^-1
            rots.append(m.T @ r_h)  # source frame: R_src = M^T R_zup
            pos.append(m.T @ (data.xpos[b] + r_body @ np.array(EXTRA_OFFSET_M.get(name, (0, 0, 0)))))
        return np.array(rots), np.array(pos) * 100.0

    q_zero = ik.rest_qpos()
    rot0, pos0 = poses(q_zero)
    joints = []
    for i, (name, parent, _) in enumerate(LAFAN1):
        p = names.index(parent) if parent else -1
        off = pos0[i] if p < 0 else rot0[p].T @ (pos0[i] - pos0[p])
        ch = (
            ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
            if p < 0
            else ("Zrotation", "Yrotation", "Xrotation")
        )
        joints.append(BvhJoint(name, p, np.zeros(3) if p < 0 else off, ch))
    rows = []
    for k in range(clip.num_frames):
        q = q_zero.copy()
        q[:3], q[3:7], q[ik.qpos_adr] = clip.root_pos[k], clip.root_quat_wxyz[k], clip.joint_pos[k]
        rot, pos = poses(q)
        row = list(pos[0])
        for i, (_, parent, _) in enumerate(LAFAN1):
            local = rot[i] if not parent else rot[names.index(parent)].T @ rot[i]
            row += list(Rotation.from_matrix(local).as_euler("ZYX", degrees=True))
        rows.append(row)
    path.write_text(format_bvh(tuple(joints), 1.0 / clip.fps, np.array(rows)))


@pytest.mark.filterwarnings("ignore:Gimbal lock")
def test_lafan1_hierarchy_bvh_retargets_to_the_pose_it_was_made_from(tmp_path):
    from teleopit_envs.motion.synthetic import builtin_clips

    clip = next(c for c in builtin_clips() if c.name == "squat").slice_frames(0, 200).in_model_order()
    mapping = load_mapping("lafan1")
    # the constructed skeleton is G1-sized: unit segment scales
    mapping = dataclasses.replace(
        mapping,
        tasks=tuple(dataclasses.replace(t, scale=1.0, robot_offset=(0.0, 0.0, 0.0)) for t in mapping.tasks),
        nominal_height=1.0,
    )
    path = tmp_path / "lafan1_like.bvh"
    _write_lafan1_bvh(path, clip, mapping)
    motion = load_bvh(path, "y", 0.01)
    assert motion.joint_names[:5] == ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToe")
    res = retarget_motion(motion, mapping, RetargetConfig(max_iterations=10, posture_cost=0.0), human_height=1.0)
    err = np.abs(res.clip.joint_pos - clip.joint_pos)
    assert err.mean() < 0.03 and np.percentile(err, 99) < 0.15
    # the skipped G1 links (hip pitch -> yaw) move the constructed hips by a few cm in the squat
    root_err = np.linalg.norm(res.clip.root_pos[:, :2] - clip.root_pos[:, :2], axis=1)
    assert root_err.mean() < 0.03 and root_err.max() < 0.07
    assert res.report.joint_limit_violations == 0
