"""``FakeRobot``: a pure-Python ``RobotLink`` for tests (no MuJoCo, no SDK).

Joints follow their targets with a first-order lag whose rate scales with the Kp scale; the body
stays upright at the default height unless a test tips it (:meth:`tip`). Every command is kept.
"""

from __future__ import annotations

import numpy as np

from teleopit_envs.robots import g1_constants as g1
from teleopit_teleop.robot.base import JointCommand, RobotLink, RobotMeasurement

TORSO_HEIGHT = 0.8


class FakeRobot(RobotLink):
    """A fake robot with ``num_hand_joints`` hand joints (12: two 6-DoF hands)."""

    def __init__(self, num_hand_joints: int = 12, period_s: float = 0.005, tau_s: float = 0.05) -> None:
        self.period_s = period_s
        self.tau_s = tau_s
        self.hand_joint_names = tuple(
            f"{'left' if i < num_hand_joints // 2 else 'right'}_hand_j{i}" for i in range(num_hand_joints)
        )
        self.hand_lower = np.zeros(num_hand_joints)
        self.hand_upper = np.full(num_hand_joints, 1.6)
        self.joint_lower = np.full(g1.NUM_JOINTS, -2.5)
        self.joint_upper = np.full(g1.NUM_JOINTS, 2.5)
        self.q = g1.default_joint_pos()
        self.qd = np.zeros(g1.NUM_JOINTS)
        self.hand = np.zeros(num_hand_joints)
        self.neck = np.zeros(2)
        self.time_s = 0.0
        self.kp_scale = 0.0
        self.tilt_rad = 0.0
        self.command: JointCommand | None = None
        self.commands: list[JointCommand] = []
        self.damp_calls = 0
        self.damp_times: list[float] = []
        self.started = self.stopped = False

    def start(self) -> None:
        self.started = True

    def stop(self) -> None:
        self.stopped = True

    def send(self, command: JointCommand) -> None:
        self.command = command
        self.commands.append(command)
        self.kp_scale = float(np.clip(command.kp_scale, 0.0, 1.0))

    def damp(self) -> None:
        import time

        if self.damp_calls == 0 or self.kp_scale > 0:
            self.damp_times.append(time.monotonic())  # when damping (re)started
        self.kp_scale = 0.0
        self.damp_calls += 1

    def tip(self, angle_rad: float) -> None:
        """Tilt the torso (about x) by ``angle_rad``: a fall for the fall detector."""
        self.tilt_rad = angle_rad

    def step(self) -> None:
        self.time_s += self.period_s
        c = self.command
        if c is None:
            return
        a = min(1.0, self.period_s / self.tau_s) * self.kp_scale
        q_new = self.q + a * (np.clip(c.body_q, self.joint_lower, self.joint_upper) - self.q)
        self.qd = (q_new - self.q) / self.period_s
        self.q = q_new
        if len(c.hand_q) == len(self.hand):
            self.hand = self.hand + a * (c.hand_q - self.hand)
        self.neck = self.neck + a * (np.asarray(c.neck_q) - self.neck)

    def read(self) -> RobotMeasurement:
        b = len(g1.TRACKED_BODIES)
        h = self.tilt_rad / 2
        quat = np.array([np.cos(h), np.sin(h), 0.0, 0.0])
        pos = np.zeros((b, 3))
        pos[:, 2] = TORSO_HEIGHT * np.cos(self.tilt_rad)
        return RobotMeasurement(
            time_s=self.time_s, joint_pos=self.q.copy(), joint_vel=self.qd.copy(), hand_pos=self.hand.copy(),
            neck_pos=self.neck.copy(), root_pos_w=np.array([0.0, 0.0, g1.DEFAULT_ROOT_HEIGHT]), root_quat_w=quat,
            body_pos_w=pos, body_quat_w=np.tile(quat, (b, 1)), body_lin_vel_w=np.zeros((b, 3)),
            body_ang_vel_w=np.zeros((b, 3)), base_ang_vel_b=np.zeros(3), base_lin_vel_b=np.zeros(3),
        )  # fmt: skip
