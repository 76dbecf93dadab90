"""Forward kinematics of a clip's tracked links, precomputed once and cached by content."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.motion.resample import angular_velocity_from_quats, finite_difference, resample, smooth
from teleopit_envs.paths import cache_dir

_FK_VERSION = 1


@lru_cache(maxsize=1)
def _kinematic_model() -> tuple[mujoco.MjModel, np.ndarray, np.ndarray, np.ndarray]:
    from teleopit_envs.robots.g1_model import G1Indices, build_kinematic_model

    model = build_kinematic_model()
    idx = G1Indices.from_model(model)
    feet = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in ("left_foot", "right_foot")])
    return model, idx.qpos_adr, idx.tracked_body_ids, feet


def _run_fk(clip: MotionClip) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T,14,3) body positions, (T,14,4) body quats, (T,2) foot-site heights in the world."""
    model, qadr, bodies, feet = _kinematic_model()
    clip = clip.in_model_order()
    data = mujoco.MjData(model)
    t = clip.num_frames
    pos = np.empty((t, len(bodies), 3))
    quat = np.empty((t, len(bodies), 4))
    foot = np.empty((t, 2))
    for k in range(t):
        data.qpos[:3] = clip.root_pos[k]
        data.qpos[3:7] = clip.root_quat_wxyz[k]
        data.qpos[qadr] = clip.joint_pos[k]
        mujoco.mj_kinematics(model, data)
        pos[k] = data.xpos[bodies]
        quat[k] = data.xquat[bodies]
        foot[k] = data.site_xpos[feet, 2]
    return pos, quat, foot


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
