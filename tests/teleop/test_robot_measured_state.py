"""The robot links' measured body state (teleopit_envs.robots.g1_kinematics) against independent answers."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from teleopit_envs.math import quat as qm
from teleopit_envs.robots import g1_constants as g1


def _tracked_poses(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's own FK of ``qpos`` on a fresh MjData, the tracked bodies looked up by name."""
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(model, d)
    return np.array([d.body(n).xpos for n in g1.TRACKED_BODIES]), np.array([d.body(n).xquat for n in g1.TRACKED_BODIES])


def _finite_difference_velocities(model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray, h: float = 1e-6):
    """World (14, 3) linear velocities of the tracked bodies' origins and (14, 3) angular velocities, by central differences."""
    ends = []
    for sign in (-1.0, 1.0):
        q = qpos.copy()
        mujoco.mj_integratePos(model, q, qvel, sign * h)
        ends.append(_tracked_poses(model, q))
    (p0, r0), (p1, r1) = ends
    return (p1 - p0) / (2 * h), qm.angular_velocity(r0, r1, 2 * h)


def test_sim_robot_read_equals_mujoco_and_finite_differences(data_root):
    """The simulated G1 (hands, neck) mid-motion: poses are MuJoCo's, body velocities d/dt of them."""
    from teleopit_teleop.robot.base import JointCommand
    from teleopit_teleop.robot.sim import SimRobot

    robot = SimRobot()
    rng = np.random.default_rng(0)
    robot.data.qvel[:] = rng.normal(scale=0.5, size=robot.model.nv)
    target = g1.default_joint_pos() + rng.uniform(-0.3, 0.3, 29)
    robot.send(JointCommand(body_q=target, hand_q=np.zeros(0), neck_q=np.zeros(2), kp_scale=1.0))
    for _ in range(20):
        robot.step()
    d = robot.data
    m = robot.read()  # no mj_forward here: SimRobot.step leaves the poses and cvel of the qpos it produced
    pos, quat = _tracked_poses(robot.model, d.qpos)
    np.testing.assert_allclose(m.body_pos_w, pos, atol=1e-12)
    np.testing.assert_allclose(m.body_quat_w, quat, atol=1e-12)
    lin, ang = _finite_difference_velocities(robot.model, d.qpos.copy(), d.qvel.copy())
    assert np.abs(m.body_lin_vel_w).max() > 0.1  # moving
    np.testing.assert_allclose(m.body_lin_vel_w, lin, atol=1e-6)
    np.testing.assert_allclose(m.body_ang_vel_w, ang, atol=1e-6)


def test_sim_robot_steps_and_reads_as_the_tracking_env(data_root):
    """SimRobot and a batch stepped as TrackingCore steps it (``stage=mjSTAGE_VEL``), from one state with one
    command: the same trajectory, and ``read()`` is, bit for bit, what ``TrackingCore.robot_state`` reads from
    the batch (joints, tracked-body poses and velocities, gyro and velocimeter of the same qpos/qvel)."""
    from types import SimpleNamespace

    import mujoco.batch

    from teleopit_envs.tracking.core import TrackingCore
    from teleopit_teleop.robot.base import JointCommand
    from teleopit_teleop.robot.sim import SimRobot

    robot = SimRobot()
    model, d = robot.model, robot.data
    rng = np.random.default_rng(2)
    d.qvel[:] = rng.normal(scale=0.5, size=model.nv)
    mujoco.mj_forward(model, d)
    target = g1.default_joint_pos() + rng.uniform(-0.3, 0.3, 29)
    robot.send(JointCommand(body_q=target, hand_q=np.zeros(0), neck_q=np.zeros(2), kp_scale=1.0))  # Kp set: then copy
    batch = mujoco.batch.Batch(model, nsim=1, nthread=1, persistent=True)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    row = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, d, row, spec)
    batch.state[0] = row
    batch.forward()
    bound = {f: batch.bind(f) for f in ("qpos", "qvel", "xpos", "xquat", "cvel", "subtree_com", "sensordata")}
    env = SimpleNamespace(
        **bound,
        last_action=np.zeros((1, 29)),
        default_q=g1.default_joint_pos()[None],
        _bodies=robot.idx.tracked_body_ids,
        _root_body=robot.idx.root_body_id,
        _qadr=robot.idx.qpos_adr,
        _dadr=robot.idx.dof_adr,
        _gyro=robot._gyro,
        _velocimeter=robot._velo,
    )
    for _ in range(10):
        robot.step()
        batch.step(nstep=1, stage=mujoco.mjtStage.mjSTAGE_VEL)
        np.testing.assert_array_equal(d.qpos, bound["qpos"][0])
        np.testing.assert_array_equal(d.qvel, bound["qvel"][0])
        want = TrackingCore.robot_state(env)
        got = robot.read().robot_state(env.last_action[0], env.default_q[0])
        for name in ("joint_pos", "joint_vel", "body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w",
                     "base_lin_vel_b", "base_ang_vel_b", "pelvis_quat_w"):  # fmt: skip
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    assert np.abs(got.body_lin_vel_w).max() > 0.1  # moving


@pytest.mark.usefixtures("data_root")
def test_unitree_kinematics_puts_the_lower_foot_at_standing_height_and_rotates_the_gyro():
    """Joints + IMU: the pelvis height puts the lower foot where it stands at the default pose; pelvis velocity from the gyro."""
    from teleopit_envs.robots.g1_model import build_kinematic_model
    from teleopit_teleop.robot.unitree import _Kinematics

    model = build_kinematic_model()
    feet = [model.body(n).id for n in g1.FEET_BODIES]
    rest = model.qpos0.copy()
    rest[2], rest[3:7] = g1.DEFAULT_ROOT_HEIGHT, (1.0, 0.0, 0.0, 0.0)
    for name, value in zip(g1.JOINT_NAMES, g1.default_joint_pos(), strict=True):
        rest[model.joint(name).qposadr[0]] = value
    d = mujoco.MjData(model)
    d.qpos[:] = rest
    mujoco.mj_kinematics(model, d)
    standing_foot_z = d.xpos[feet, 2].min()

    kin = _Kinematics()
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = g1.default_joint_pos() + rng.uniform(-0.3, 0.3, 29)
        quat = qm.normalize(np.array([1.0, 0.0, 0.0, 0.0]) + rng.normal(scale=0.1, size=4))
        gyro, dq = rng.normal(size=3), rng.normal(size=29)
        pos, bquat, lin, ang, root = kin(q, dq, quat, gyro)
        qpos = rest.copy()
        qpos[:3], qpos[3:7] = root, quat
        for name, value in zip(g1.JOINT_NAMES, q, strict=True):
            qpos[model.joint(name).qposadr[0]] = value
        d.qpos[:] = qpos
        mujoco.mj_kinematics(model, d)
        assert root[:2].tolist() == [0.0, 0.0]
        assert d.xpos[feet, 2].min() == pytest.approx(standing_foot_z, abs=1e-12)
        ref_pos, ref_quat = _tracked_poses(model, qpos)
        np.testing.assert_allclose(pos, ref_pos, atol=1e-12)
        np.testing.assert_allclose(bquat, ref_quat, atol=1e-12)
        qvel = np.zeros(model.nv)
        qvel[3:6] = gyro
        for name, value in zip(g1.JOINT_NAMES, dq, strict=True):
            qvel[model.joint(name).dofadr[0]] = value
        fd_lin, fd_ang = _finite_difference_velocities(model, qpos, qvel)
        np.testing.assert_allclose(lin, fd_lin, atol=1e-6)
        np.testing.assert_allclose(ang, fd_ang, atol=1e-6)
        pelvis = g1.TRACKED_BODIES.index(g1.ROOT_BODY)
        np.testing.assert_allclose(ang[pelvis], qm.apply(quat, gyro), atol=1e-12)
        np.testing.assert_allclose(lin[pelvis], 0.0, atol=1e-12)  # the pelvis's linear velocity is not measured
