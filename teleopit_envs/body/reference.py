"""What the body retargeter produces each step: one G1 reference pose."""

from __future__ import annotations

from dataclasses import dataclass

from teleopit_envs.robots.g1_kinematics import G1Pose


@dataclass(frozen=True, eq=False)
class G1Reference(G1Pose):
    """A G1 reference pose (:class:`~teleopit_envs.robots.g1_kinematics.G1Pose`) and the time it is of.

    Attributes:
        root_pos_w: (3,) pelvis position in the world (m, Z up, feet on z = 0).
        root_quat_w: (4,) pelvis orientation (w, x, y, z).
        joint_pos: (29,) joint positions in the G1 model order (rad).
        timestamp_s: time of the human frame it came from (s).
    """

    timestamp_s: float
