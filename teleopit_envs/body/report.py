"""Quality figures of a retargeted clip: joint limits, foot penetration, foot skating, keypoint error.

* joint-limit violations: (frame, joint) pairs outside the G1 range by more than 1e-6 rad.
* foot penetration: the deepest point of any foot capsule below z = 0 (cm), over the clip.
* foot skating: mean horizontal speed (cm/s) of a foot site over the frame pairs where that foot is
  in contact (its lowest capsule point below ``contact_height`` in both frames).
* keypoint error: mean distance (cm) between the scaled human targets and the G1's task points,
  over the position tasks, as the retargeter measured it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from teleopit_envs.body.ik_model import IkModel
from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.robots.g1_kinematics import G1Kinematics

CONTACT_HEIGHT_M = 0.02


@dataclass(frozen=True)
class BodyReport:
    """The figures ``teleopit retarget-body`` prints and the benchmark records."""

    frames: int
    fps: float
    joint_limit_violations: int
    max_foot_penetration_cm: float
    foot_skate_cm_per_s: float
    contact_fraction: float
    mean_keypoint_error_cm: float
    dropped_nan_frames: int = 0
    frames_per_s: float = 0.0

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)

    def lines(self) -> list[str]:
        """Human-readable report lines."""
        return [
            f"frames: {self.frames} at {self.fps:g} fps",
            f"joint-limit violations: {self.joint_limit_violations}",
            f"max foot penetration: {self.max_foot_penetration_cm:.2f} cm",
            f"foot skating: {self.foot_skate_cm_per_s:.2f} cm/s in contact ({100 * self.contact_fraction:.0f}% of foot-frames)",
            f"mean keypoint error (after scaling): {self.mean_keypoint_error_cm:.2f} cm",
            f"dropped NaN frames: {self.dropped_nan_frames}",
            f"speed: {self.frames_per_s:.0f} frames/s",
        ]


def foot_kinematics(clip: MotionClip, ik: IkModel) -> tuple[np.ndarray, np.ndarray]:
    """Per foot: lowest capsule height (T, 2) and foot-site positions (T, 2, 3), world frame."""
    kin = G1Kinematics(ik.model)
    clip = clip.in_model_order()
    names = [ik.model.geom(int(g)).name for g in ik.foot_geom_ids]
    left = np.array([n.startswith("left") for n in names])
    low = np.empty((clip.num_frames, 2))
    sites = np.empty((clip.num_frames, 2, 3))
    for k, data in enumerate(kin.frames(clip.root_pos, clip.root_quat_wxyz, clip.joint_pos)):
        z = ik.foot_capsule_bottom_z(data)
        low[k] = z[left].min(), z[~left].min()
        sites[k] = data.site_xpos[ik.foot_site_ids]
    return low, sites


def clip_report(
    clip: MotionClip, ik: IkModel, mean_keypoint_error_m: float, dropped_nan: int = 0, frames_per_s: float = 0.0
) -> BodyReport:
    """Compute the report of ``clip``."""
    clip = clip.in_model_order()
    lo, hi = ik.joint_lower, ik.joint_upper
    q = clip.joint_pos
    violations = int(np.count_nonzero((q < lo - 1e-6) | (q > hi + 1e-6)))
    low, sites = foot_kinematics(clip, ik)
    contact = (low[:-1] < CONTACT_HEIGHT_M) & (low[1:] < CONTACT_HEIGHT_M)  # (T-1, 2)
    speed = np.linalg.norm(np.diff(sites[..., :2], axis=0), axis=-1) * clip.fps  # (T-1, 2)
    skate = float(speed[contact].mean()) * 100 if contact.any() else 0.0
    return BodyReport(
        frames=clip.num_frames,
        fps=clip.fps,
        joint_limit_violations=violations,
        max_foot_penetration_cm=float(max(0.0, -low.min())) * 100,
        foot_skate_cm_per_s=skate,
        contact_fraction=float(contact.mean()),
        mean_keypoint_error_cm=mean_keypoint_error_m * 100,
        dropped_nan_frames=dropped_nan,
        frames_per_s=frames_per_s,
    )
