"""The live runtime runs TWIST2 from its contract: torque PD sim robot, its observation, mismatches refused by name."""

from __future__ import annotations

import numpy as np
import pytest

from teleopit_envs.tracking import twist2 as tw
from teleopit_teleop.hands_driver import MockHandDriver
from teleopit_teleop.robot.base import JointCommand
from teleopit_teleop.robot.fake import FakeRobot
from teleopit_teleop.runtime.policy_step import PaperPolicyStep, Twist2PolicyStep, make_policy_step
from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopError, TeleopRuntime
from teleopit_teleop.sources import ReplaySource


class FakeTwist2:
    """The TWIST2 contract without the network: records the observations it is given."""

    def __init__(self):
        self.contract = tw.contract_g1_mjlab()
        self.seen: list[np.ndarray] = []

    def __call__(self, obs):
        assert obs.shape == (1, tw.OBS_DIM)
        self.seen.append(obs.copy())
        return np.full((1, 29), 30.0)  # beyond the clip: targets saturate, the raw value goes back in


def test_policy_step_follows_the_contract():
    from teleopit_envs.tracking.state import ReferenceFrame, RobotState

    pol = FakeTwist2()
    step = make_policy_step(pol)
    assert isinstance(step, Twist2PolicyStep) and isinstance(
        make_policy_step(lambda o, h=None: np.zeros((1, 29))), PaperPolicyStep
    )
    z = lambda *s: np.zeros((1, *s))
    quat = np.tile([1.0, 0, 0, 0], (1, 14, 1))
    robot = RobotState(z(29), z(29), z(14, 3), quat, z(14, 3), z(14, 3), z(3), z(3), np.array([[1.0, 0, 0, 0]]), z(29), z(29))
    ref = ReferenceFrame(z(29), z(29), np.full((1, 14, 3), 0.75), quat, z(14, 3), z(14, 3))
    action, target = step(robot, ref, np.zeros(29))
    assert target == pytest.approx(np.asarray(tw.DEFAULT_POSE) + 0.5 * 10.0)  # default + 0.5 clip(a, +-10)
    step(robot, ref, action)
    assert pol.seen[1][0, 35 + 63 : 35 + 92] == pytest.approx(30.0)  # the raw previous action
    assert pol.seen[1][0, 2] == pytest.approx(0.75) and pol.seen[1][0, 1397 + 2] == pytest.approx(0.75)  # both mimic slots live


def test_sim_robot_torque_pd_holds_the_default_pose(data_root):
    from teleopit_teleop.robot.sim import SimRobot

    c = tw.contract_g1_mjlab()
    robot = SimRobot(None, physics_dt=c.physics_dt, actuation=c.actuation, period_s=0.005)
    assert robot.substeps == 5 and robot.period_s == pytest.approx(0.005)
    arm = robot.model.dof_armature[robot.idx.dof_adr]
    assert arm == pytest.approx(np.asarray(tw.ARMATURE_TRAIN))
    target = np.asarray(tw.DEFAULT_POSE)
    for _ in range(200):  # 1 s at 200 Hz, full Kp
        robot.send(JointCommand(target, np.zeros(0), np.zeros(2), 1.0))
        robot.step()
    m = robot.read()
    # Legs carry the weight (knee/hip offsets under gravity); the arms and waist sit on their targets.
    assert np.abs(m.joint_pos[12:] - target[12:]).max() < 0.1
    assert m.root_pos_w[2] > 0.6  # standing


def test_runtime_refuses_a_wrong_rate_by_name(tiny_session):
    cfg = TeleopConfig(robot="fake", hands_process=False, camera=False, control_hz=100.0)
    with pytest.raises(TeleopError, match="'control_dt'"):
        TeleopRuntime(
            cfg,
            policy=FakeTwist2(),
            robot=FakeRobot(),
            hand_driver=MockHandDriver(12),
            source=ReplaySource(tiny_session, transport="inproc"),
        )


def test_runtime_refuses_a_wrong_model_hash_by_name(tiny_session, monkeypatch):
    import teleopit_envs.tracking.contract as ct

    monkeypatch.setattr(ct, "robot_xml_sha256", lambda name: "f" * 64)
    monkeypatch.setattr("teleopit_teleop.runtime.wiring.robot_xml_sha256", ct.robot_xml_sha256)  # check_contract's
    cfg = TeleopConfig(robot="sim", hands_process=False, camera=False)
    with pytest.raises(TeleopError, match="'robot.xml_sha256'"):
        TeleopRuntime(
            cfg, policy=FakeTwist2(), hand_driver=MockHandDriver(12), source=ReplaySource(tiny_session, transport="inproc")
        )


def test_twist2_on_the_real_robot_is_refused(tiny_session):
    cfg = TeleopConfig(robot="g1", hands_process=False, camera=False)
    with pytest.raises(TeleopError, match="torque PD"):
        TeleopRuntime(
            cfg, policy=FakeTwist2(), hand_driver=MockHandDriver(12), source=ReplaySource(tiny_session, transport="inproc")
        )


def test_default_policy_is_twist2_in_sim_when_the_data_has_it(data_root, tmp_path, monkeypatch):
    from teleopit_teleop.runtime.runtime import DEFAULT_POLICY, resolve_policy

    assert resolve_policy("default", "sim") == "twist2"
    assert resolve_policy("default", "g1") == str(DEFAULT_POLICY)  # the real link sends position-PD targets
    assert resolve_policy("assets/policies/g1track.pt", "sim") == "assets/policies/g1track.pt"
    monkeypatch.setenv("TELEOPIT_DATA", str(tmp_path))  # a data root without the ONNX
    assert resolve_policy("default", "sim") == str(DEFAULT_POLICY)
