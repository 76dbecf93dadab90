"""``RobotLink``: what the runtime's 200 Hz loop talks to (a simulated G1, the real one, or a fake).

One period of the loop is ``send(command)`` then ``step()`` then ``read()``. Commands are absolute
joint targets for the position PD (body 29, hand active joints, neck 2) with a Kp scale (the ramp on
entering control; 0 = damping only). The measurement carries what the tracking observation needs.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.tracking.state import RobotState


@dataclass(frozen=True)
class JointCommand:
    """One PD command.

    Attributes:
        body_q: (29,) body joint targets (rad, G1 model order).
        hand_q: (H,) hand active joint targets, left hand then right hand.
        neck_q: (2,) neck yaw, pitch targets.
        kp_scale: Multiplier of the body position gains in [0, 1] (0: damping only).
    """

    body_q: np.ndarray
    hand_q: np.ndarray
    neck_q: np.ndarray
    kp_scale: float = 1.0


@dataclass(frozen=True)
class RobotMeasurement:
    """Measured state at ``time_s``. Shapes: B = 14 tracked bodies (``g1.TRACKED_BODIES`` order)."""

    time_s: float
    joint_pos: np.ndarray  # (29,)
    joint_vel: np.ndarray  # (29,)
    hand_pos: np.ndarray  # (H,)
    neck_pos: np.ndarray  # (2,)
    root_pos_w: np.ndarray  # (3,) pelvis
    root_quat_w: np.ndarray  # (4,) pelvis (IMU)
    body_pos_w: np.ndarray  # (B, 3)
    body_quat_w: np.ndarray  # (B, 4)
    body_lin_vel_w: np.ndarray  # (B, 3)
    body_ang_vel_w: np.ndarray  # (B, 3)
    base_ang_vel_b: np.ndarray  # (3,) pelvis gyro
    base_lin_vel_b: np.ndarray  # (3,) pelvis velocimeter
    stale: bool = False  # the backend's state is old (hardware link lost): the robot link loop damps

    def robot_state(self, last_action: np.ndarray, default_joint_pos: np.ndarray) -> RobotState:
        """The batch-1 :class:`RobotState` the observation terms read."""
        return RobotState(
            joint_pos=self.joint_pos[None], joint_vel=self.joint_vel[None],
            body_pos_w=self.body_pos_w[None], body_quat_w=self.body_quat_w[None],
            body_lin_vel_w=self.body_lin_vel_w[None], body_ang_vel_w=self.body_ang_vel_w[None],
            base_lin_vel_b=self.base_lin_vel_b[None], base_ang_vel_b=self.base_ang_vel_b[None],
            pelvis_quat_w=self.root_quat_w[None], last_action=np.asarray(last_action, float)[None],
            default_joint_pos=np.asarray(default_joint_pos, float)[None],
        )  # fmt: skip

    def state_vector(self) -> np.ndarray:
        """``/robot/state`` joints: 29 body, hands, 2 neck (43 with two 6-DoF hands)."""
        return np.concatenate([self.joint_pos, self.hand_pos, self.neck_pos])

    def velocity_vector(self) -> np.ndarray:
        """Body joint velocities padded with zeros for hands and neck (same layout as :meth:`state_vector`)."""
        return np.concatenate([self.joint_vel, np.zeros(len(self.hand_pos) + len(self.neck_pos))])


class RobotLink(ABC):
    """A robot the runtime drives at ``1 / period_s``.

    Attributes:
        period_s: Control period of the PD link (0.005 s: 200 Hz).
        hand_joint_names: Active hand joints, ``left_hand_*`` then ``right_hand_*``.
        joint_lower, joint_upper: (29,) body joint limits.
    """

    period_s: float = 0.005
    hand_joint_names: tuple[str, ...] = ()
    hand_lower: np.ndarray = np.zeros(0)
    hand_upper: np.ndarray = np.zeros(0)
    joint_lower: np.ndarray = np.full(g1.NUM_JOINTS, -np.inf)
    joint_upper: np.ndarray = np.full(g1.NUM_JOINTS, np.inf)

    @property
    def num_hand_joints(self) -> int:
        return len(self.hand_joint_names)

    def start(self) -> None:
        """Connect / initialise."""

    def stop(self) -> None:
        """Disconnect (after :meth:`damp`)."""

    @abstractmethod
    def send(self, command: JointCommand) -> None:
        """Set the PD targets and gains used from the next :meth:`step` on."""

    @abstractmethod
    def damp(self) -> None:
        """Kp = 0 at once (damping only) until the next :meth:`send` with ``kp_scale > 0``."""

    @abstractmethod
    def step(self) -> None:
        """Advance one period (simulation: physics steps; hardware: write the command)."""

    @abstractmethod
    def read(self) -> RobotMeasurement:
        """The latest measurement."""

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.damp()
        self.stop()
