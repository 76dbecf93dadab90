"""Retargeting behaviour against independent answers: identity round trip, scale invariance,
walking direction and speed, squat depth, ground handling."""

from __future__ import annotations

import numpy as np
import pytest
from body_skeletons import xsens_squat_bvh, xsens_walk_bvh

from teleopit_envs.body.bvh import bvh_to_motion, parse_bvh
from teleopit_envs.body.g1_source import clip_to_human_motion
from teleopit_envs.body.mapping import load_mapping
from teleopit_envs.body.offline import retarget_motion
from teleopit_envs.body.retargeter import RetargetConfig
from teleopit_envs.math import quat as qm


def _motion(text: str):
    return bvh_to_motion(parse_bvh(text, "constructed.bvh"), "y", 0.01)


@pytest.fixture(scope="module")
def walk():
    motion = _motion(xsens_walk_bvh())
    return motion, retarget_motion(motion, load_mapping("xsens"))


def test_g1_clip_fk_retargets_back_to_the_clip():
    from teleopit_envs.motion.synthetic import builtin_clips

    clip = next(c for c in builtin_clips() if c.name == "stepping").slice_frames(0, 150).in_model_order()
    cfg = RetargetConfig(max_iterations=20, posture_cost=0.0, tolerance=1e-7)
    out = retarget_motion(clip_to_human_motion(clip), load_mapping("g1_keypoints"), cfg, human_height=1.32).clip
    np.testing.assert_allclose(out.joint_pos, clip.joint_pos, atol=1e-5)
    np.testing.assert_allclose(out.root_pos[:, :2], clip.root_pos[:, :2], atol=1e-5)
    # the clip puts the foot sites at z = 0; the retargeter puts the lowest capsule point there (< 2 mm apart)
    np.testing.assert_allclose(out.root_pos[:, 2], clip.root_pos[:, 2], atol=2e-3)
    assert np.all(qm.geodesic_angle(out.root_quat_wxyz, clip.root_quat_wxyz) < 1e-5)


def test_bigger_human_gives_the_same_joint_angles(walk):
    motion, small = walk
    big_motion = _motion(xsens_walk_bvh(scale=1.2))
    assert big_motion.rest_height() == pytest.approx(1.2 * motion.rest_height())
    big = retarget_motion(big_motion, load_mapping("xsens"))
    np.testing.assert_allclose(big.clip.joint_pos, small.clip.joint_pos, atol=1e-6)
    np.testing.assert_allclose(big.clip.root_pos, small.clip.root_pos, atol=1e-6)


def test_walking_straight_moves_the_robot_the_same_way_at_the_scaled_speed(walk):
    motion, res = walk
    clip = res.clip
    mapping = load_mapping("xsens")
    human_v = (motion.joint_pos_w[-1, 0] - motion.joint_pos_w[0, 0]) / (motion.num_frames - 1) * motion.fps
    robot_v = (clip.root_pos[-1] - clip.root_pos[0]) / clip.duration
    np.testing.assert_allclose(human_v, [0.0, -1.0, 0.0], atol=1e-9)  # BVH +Z is -Y here
    s_root = mapping.root.scale * mapping.nominal_height / motion.rest_height()
    cos = np.dot(robot_v[:2], human_v[:2]) / np.linalg.norm(robot_v[:2]) / np.linalg.norm(human_v[:2])
    assert cos > 0.999
    assert np.linalg.norm(robot_v[:2]) == pytest.approx(s_root * 1.0, rel=0.03)
    heading = qm.apply(clip.root_quat_wxyz, np.array([1.0, 0.0, 0.0]))
    assert np.all(heading[:, 1] < -0.95)  # the robot faces where it walks
    assert res.report.joint_limit_violations == 0
    assert res.report.max_foot_penetration_cm < 1.0


def test_squat_keeps_its_vertical_motion():
    text, hip_cm = xsens_squat_bvh()
    motion = _motion(text)
    res = retarget_motion(motion, load_mapping("xsens"))
    z = res.clip.root_pos[:, 2]
    deepest = int(np.argmin(hip_cm))
    human_drop = (hip_cm[0] - hip_cm[deepest]) / 100
    mapping = load_mapping("xsens")
    s_root = mapping.root.scale * mapping.nominal_height / motion.rest_height()
    assert z[0] - z[deepest] == pytest.approx(s_root * human_drop, rel=0.1)
    from teleopit_envs.body.report import foot_kinematics

    low, _ = foot_kinematics(res.clip, res_ik(res))
    assert np.all(low.min(axis=1) > -1e-3) and np.all(low.min(axis=1) < 0.03)  # feet stay on the floor
    knee = res.clip.joint_pos[:, res.clip.joint_names.index("left_knee_joint")]
    assert knee[deepest] > knee[0] + 0.8


def res_ik(res):
    from teleopit_envs.body.ik_model import build_ik_model

    return build_ik_model(load_mapping("xsens"))


def test_foot_capsule_bottom_is_the_lower_end_cap():
    """The one foot-height formula (retargeter ground and report): lower capsule end minus the radius."""
    import mujoco

    from teleopit_envs.body.ik_model import build_ik_model

    ik = build_ik_model(load_mapping("xsens"))
    data = mujoco.MjData(ik.model)
    rng = np.random.default_rng(4)
    data.qpos[:] = ik.rest_qpos()
    data.qpos[3:7] = qm.normalize(rng.normal(size=4))
    data.qpos[7:] = rng.uniform(-0.5, 0.5, ik.model.nq - 7)
    mujoco.mj_kinematics(ik.model, data)
    g = ik.foot_geom_ids
    axis = data.geom_xmat[g].reshape(-1, 3, 3)[:, :, 2]  # capsule axis: the geom frame's z
    ends_z = np.stack([data.geom_xpos[g] + s * axis * ik.foot_geom_halflen[:, None] for s in (-1.0, 1.0)])[..., 2]
    expected = ends_z.min(axis=0) - ik.foot_geom_radius
    np.testing.assert_allclose(ik.foot_capsule_bottom_z(data), expected, atol=1e-12)
    assert ik.lowest_foot_z(data) == pytest.approx(expected.min(), abs=1e-12)
