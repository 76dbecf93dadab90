"""Forward kinematics of a clip's tracked links, precomputed once and cached by content."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.motion.resample import angular_velocity_from_quats, finite_difference, resample, smooth
from teleopit_envs.paths import cache_dir
from teleopit_envs.robots.g1_kinematics import G1Kinematics

_FK_VERSION = 1


def _run_fk(clip: MotionClip) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T,14,3) tracked-body positions, (T,14,4) their quats, (T,2) foot-site heights, in the world."""
    kin = G1Kinematics()
    clip = clip.in_model_order()
    pos, quat, feet = kin.poses_over_time(clip.root_pos, clip.root_quat_wxyz, clip.joint_pos, site_ids=kin.site_ids())
    return pos, quat, feet[..., 2]


def foot_heights(clip: MotionClip) -> np.ndarray:
    """(T, 2) heights of the left and right foot sites (≈ soles) above z = 0."""
    return _run_fk(clip)[2]


@dataclass(frozen=True, eq=False)
class ReferenceMotion:
    """A clip at the control rate with everything the tracking MDP reads, all in the world frame.

    Shapes: T frames; B = 14 tracked bodies (:data:`g1_constants.TRACKED_BODIES` order).
    """

    name: str
    fps: float
    joint_pos: np.ndarray  # (T, 29)
    joint_vel: np.ndarray  # (T, 29)
    root_pos: np.ndarray  # (T, 3)
    root_quat: np.ndarray  # (T, 4)
    root_lin_vel: np.ndarray  # (T, 3)
    root_ang_vel: np.ndarray  # (T, 3)
    body_pos_w: np.ndarray  # (T, B, 3)
    body_quat_w: np.ndarray  # (T, B, 4)
    body_lin_vel_w: np.ndarray  # (T, B, 3)
    body_ang_vel_w: np.ndarray  # (T, B, 4 -> 3)
    source: str = ""

    @property
    def num_frames(self) -> int:
        return int(self.joint_pos.shape[0])

    @property
    def duration(self) -> float:
        return (self.num_frames - 1) / self.fps


def build_reference(clip: MotionClip, fps: float = 50.0, smoothing_window: int = 1, use_cache: bool = True) -> ReferenceMotion:
    """Resample ``clip`` to ``fps`` and precompute FK and velocities (cached by content).

    Velocities are finite differences (central inside, one-sided at the ends), optionally smoothed by a
    centred moving average of ``smoothing_window`` frames.
    """
    clip = resample(clip.in_model_order(), fps)
    key = f"{clip.content_hash()[:32]}_w{smoothing_window}_v{_FK_VERSION}"
    path = cache_dir("fk") / f"{key}.npz"
    arrays: dict[str, np.ndarray] | None = None
    if use_cache and path.exists():
        try:
            with np.load(path) as z:
                arrays = {k: z[k] for k in z.files}
        except Exception:  # noqa: BLE001 - a corrupt or partial cache file of any kind is recomputed
            arrays = None
    if arrays is None:
        dt = 1.0 / fps
        pos, quat, _ = _run_fk(clip)
        arrays = {
            "joint_vel": smooth(finite_difference(clip.joint_pos, dt), smoothing_window),
            "root_lin_vel": smooth(finite_difference(clip.root_pos, dt), smoothing_window),
            "root_ang_vel": smooth(angular_velocity_from_quats(clip.root_quat_wxyz, dt), smoothing_window),
            "body_pos_w": pos,
            "body_quat_w": quat,
            "body_lin_vel_w": smooth(finite_difference(pos, dt), smoothing_window),
            "body_ang_vel_w": smooth(angular_velocity_from_quats(quat, dt), smoothing_window),
        }
        if use_cache:
            tmp = path.with_suffix(".tmp.npz")
            np.savez(tmp, **arrays)
            tmp.replace(path)
    return ReferenceMotion(
        name=clip.name,
        fps=fps,
        joint_pos=clip.joint_pos,
        root_pos=clip.root_pos,
        root_quat=clip.root_quat_wxyz,
        source=clip.source,
        **arrays,
    )
