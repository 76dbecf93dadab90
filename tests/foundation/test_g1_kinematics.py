"""The one G1 kinematics module against independent answers: a tree walk, MuJoCo on another model, finite differences."""

import mujoco
import numpy as np
import pytest

from teleopit_envs.math import quat as qm
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots.g1_kinematics import FOOT_SITES, G1Kinematics, body_velocity_w, tracked_body_state_w


@pytest.fixture(scope="module")
def kin(data_root):
    return G1Kinematics()


def _random_configuration(rng: np.random.Generator, kin: G1Kinematics):
    lo, hi = kin.idx.joint_range.T
    root_pos = rng.uniform(-1.0, 1.0, 3) + np.array([0.0, 0.0, 0.8])
    root_quat = qm.normalize(rng.normal(size=4))
    return root_pos, root_quat, rng.uniform(lo, hi)


def _tree_walk(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World (nbody, 3) positions and (nbody, 4) orientations composed body by body from the model's fields."""
    pos, quat = np.zeros((model.nbody, 3)), np.tile([1.0, 0.0, 0.0, 0.0], (model.nbody, 1))
    for b in range(1, model.nbody):
        p = model.body_parentid[b]
        x, q = pos[p] + qm.apply(quat[p], model.body_pos[b]), qm.multiply(quat[p], model.body_quat[b])
        for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
            a = model.jnt_qposadr[j]
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                x, q = qpos[a : a + 3].copy(), qm.normalize(qpos[a + 3 : a + 7])
                continue
            assert model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
            anchor = x + qm.apply(q, model.jnt_pos[j])
            q = qm.multiply(q, qm.from_axis_angle(model.jnt_axis[j], qpos[a] - model.qpos0[a]))
            x = anchor - qm.apply(q, model.jnt_pos[j])
        pos[b], quat[b] = x, q
    return pos, quat


def _same_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.minimum(np.abs(a - b).max(-1), np.abs(a + b).max(-1))


def test_tracked_body_poses_equal_an_independent_tree_walk(kin):
    rng = np.random.default_rng(0)
    for _ in range(20):
        root_pos, root_quat, q = _random_configuration(rng, kin)
        pos, quat = kin.tracked_body_poses(root_pos, root_quat, q)
        qpos = kin.model.qpos0.copy()
        qpos[:3], qpos[3:7], qpos[kin.idx.qpos_adr] = root_pos, root_quat, q
        walk_pos, walk_quat = _tree_walk(kin.model, qpos)
        b = kin.idx.tracked_body_ids
        assert pos.shape == (14, 3) and quat.shape == (14, 4)
        np.testing.assert_allclose(pos, walk_pos[b], atol=1e-12)
        assert _same_rotation(quat, walk_quat[b]).max() < 1e-12


def test_tracked_body_poses_equal_mujoco_on_the_tracking_scene(kin):
    """By name on another compiled model (floor, actuators, sensors): the same world poses."""
    from teleopit_envs.robots.g1_model import build_g1_model

    scene = build_g1_model()
    data = mujoco.MjData(scene)
    rng = np.random.default_rng(1)
    for _ in range(10):
        root_pos, root_quat, q = _random_configuration(rng, kin)
        data.qpos[scene.joint("floating_base_joint").qposadr[0] + np.arange(7)] = np.r_[root_pos, root_quat]
        for name, value in zip(g1.JOINT_NAMES, q, strict=True):
            data.qpos[scene.joint(name).qposadr[0]] = value
        mujoco.mj_forward(scene, data)
        pos, quat = kin.tracked_body_poses(root_pos, root_quat, q)
        for i, name in enumerate(g1.TRACKED_BODIES):
            np.testing.assert_allclose(pos[i], data.body(name).xpos, atol=1e-12)
            np.testing.assert_allclose(quat[i], data.body(name).xquat, atol=1e-12)


def test_poses_over_time_equal_per_frame_poses_and_sites(kin):
    rng = np.random.default_rng(2)
    frames = [_random_configuration(rng, kin) for _ in range(5)]
    root_pos, root_quat, q = (np.stack(x) for x in zip(*frames, strict=True))
    feet = kin.site_ids()
    pos, quat, sites = kin.poses_over_time(root_pos, root_quat, q, site_ids=feet)
    assert pos.shape == (5, 14, 3) and quat.shape == (5, 14, 4) and sites.shape == (5, 2, 3)
    for k in range(5):
        p, r = kin.tracked_body_poses(root_pos[k], root_quat[k], q[k])
        np.testing.assert_array_equal(pos[k], p)
        np.testing.assert_array_equal(quat[k], r)
        np.testing.assert_array_equal(sites[k], [kin.data.site(n).xpos for n in FOOT_SITES])
    every, _, none = kin.poses_over_time(root_pos, root_quat, q, body_ids=np.arange(kin.model.nbody))
    assert every.shape == (5, kin.model.nbody, 3) and none.shape == (5, 0, 3)


def test_body_velocities_equal_finite_differences(kin):
    """d/dt of the FK poses along qvel (MuJoCo's free-joint convention: linear world, angular pelvis frame)."""
    rng = np.random.default_rng(3)
    m, h = kin.model, 1e-6
    for _ in range(10):
        root_pos, root_quat, q = _random_configuration(rng, kin)
        v_lin, w_b, dq = rng.normal(size=3), rng.normal(size=3), rng.normal(size=29)
        pos, quat, lin, ang = tracked_body_state_w(kin.set_state(root_pos, root_quat, q, v_lin, w_b, dq), kin.idx)
        qvel = kin.data.qvel.copy()
        qpos = kin.data.qpos.copy()
        ends = []
        for sign in (-1.0, 1.0):
            qp = qpos.copy()
            mujoco.mj_integratePos(m, qp, qvel, sign * h)
            ends.append(kin.tracked_body_poses(qp[:3], qp[3:7], qp[kin.idx.qpos_adr]))
        (p0, r0), (p1, r1) = ends
        np.testing.assert_allclose(lin, (p1 - p0) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(ang, qm.angular_velocity(r0, r1, 2 * h), atol=1e-6)
        pelvis = g1.TRACKED_BODIES.index(g1.ROOT_BODY)
        np.testing.assert_allclose(lin[pelvis], v_lin, atol=1e-12)
        np.testing.assert_allclose(ang[pelvis], qm.apply(root_quat, w_b), atol=1e-12)
        still = kin.tracked_body_poses(root_pos, root_quat, q)
        np.testing.assert_array_equal(pos, still[0])
        np.testing.assert_array_equal(quat, still[1])


def test_body_velocity_w_broadcasts_over_a_batch_and_reads_mjdata(kin):
    rng = np.random.default_rng(4)
    rows = []
    for _ in range(3):
        root_pos, root_quat, q = _random_configuration(rng, kin)
        d = kin.set_state(root_pos, root_quat, q, rng.normal(size=3), rng.normal(size=3), rng.normal(size=29))
        b = kin.idx.tracked_body_ids
        rows.append((d.xpos[b].copy(), d.cvel[b].copy(), d.subtree_com[kin.idx.root_body_id].copy()))
        pos, quat, lin, ang = tracked_body_state_w(d, kin.idx)
        expect = body_velocity_w(*rows[-1])
        np.testing.assert_array_equal(pos, rows[-1][0])
        np.testing.assert_array_equal(quat, d.xquat[b])
        np.testing.assert_array_equal(lin, expect[0])
        np.testing.assert_array_equal(ang, expect[1])
    xpos, cvel, com = (np.stack(x) for x in zip(*rows, strict=True))
    lin, ang = body_velocity_w(xpos, cvel, com[:, None])
    assert lin.shape == ang.shape == (3, 14, 3)
    for i, row in enumerate(rows):
        one = body_velocity_w(*row)
        np.testing.assert_array_equal(lin[i], one[0])
        np.testing.assert_array_equal(ang[i], one[1])


def test_one_pose_container():
    """G1Reference (retargeter output) and the reference processor's RefPose are G1Pose."""
    from teleopit_envs.body.reference import G1Reference
    from teleopit_envs.robots.g1_kinematics import G1Pose
    from teleopit_teleop.reference_processor import RefPose

    assert RefPose is G1Pose and issubclass(G1Reference, G1Pose)
    ref = G1Reference(root_pos_w=np.zeros(3), root_quat_w=np.array([1.0, 0, 0, 0]), joint_pos=np.zeros(29), timestamp_s=0.5)
    assert ref.timestamp_s == 0.5 and ref.joint_pos.shape == (29,)
