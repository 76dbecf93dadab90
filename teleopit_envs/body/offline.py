"""Offline retargeting of a whole human motion (a BVH file) into a G1 clip.

The frames go through the same :class:`~teleopit_envs.body.retargeter.BodyRetargeter` as the
live stream, at the source rate (warm starts stay small); the clip is then resampled to the
output rate with the motion library's resampler.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teleopit_envs.body.frame import HumanMotion
from teleopit_envs.body.mapping import SkeletonMapping
from teleopit_envs.body.report import BodyReport, clip_report
from teleopit_envs.body.retargeter import BodyRetargeter, RetargetConfig, RetargetStats
from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.motion.resample import resample
from teleopit_envs.paths import require_data
from teleopit_envs.robots.g1_constants import JOINT_NAMES


@dataclass(frozen=True, eq=False)
class OfflineResult:
    """A retargeted motion.

    Attributes:
        clip: the G1 clip at the output rate.
        source_clip: the G1 clip at the source rate.
        report: quality figures (on ``clip``) and speed.
        stats: the retargeter's counters.
        human_height: the height (m) used for the scale.
    """

    clip: MotionClip
    source_clip: MotionClip
    report: BodyReport
    stats: RetargetStats
    human_height: float


def retarget_motion(
    motion: HumanMotion,
    mapping: SkeletonMapping,
    config: RetargetConfig | None = None,
    human_height: float | None = None,
    fps: float | None = None,
    max_frames: int | None = None,
) -> OfflineResult:
    """Retarget ``motion`` frame by frame.

    Args:
        motion: the human motion (Z up, metres).
        mapping: its skeleton mapping.
        config: solver settings.
        human_height: actor height (m); default the rest pose's height for ``calibration = "rest"``,
            else the mapping's ``nominal_height``.
        fps: output rate (default: the source rate).
        max_frames: retarget only the first frames (benchmarks).
    """
    config = config or RetargetConfig()
    mapping.check_joints(motion.joint_names, motion.source or motion.name)
    if human_height is None:
        human_height = motion.rest_height() if mapping.calibration == "rest" else mapping.nominal_height
    rt = BodyRetargeter(mapping, human_height, motion.rest, config)
    n = motion.num_frames if max_frames is None else min(max_frames, motion.num_frames)
    root_pos, root_quat, joints = np.empty((n, 3)), np.empty((n, 4)), np.empty((n, len(JOINT_NAMES)))
    t0 = time.perf_counter()
    for k in range(n):
        ref = rt.step(motion.frame(k))
        assert ref is not None  # BVH frames are finite by construction
        root_pos[k], root_quat[k], joints[k] = ref.root_pos_w, ref.root_quat_w, ref.joint_pos
    elapsed = time.perf_counter() - t0
    source = MotionClip(
        motion.name, motion.fps, root_pos, root_quat, joints, JOINT_NAMES, f"{motion.source} (retargeted: {mapping.name})"
    )
    clip = source if fps is None or abs(fps - motion.fps) < 1e-9 else resample(source, fps)
    report = clip_report(clip, rt.ik, rt.stats.mean_keypoint_error, rt.stats.dropped_nan, n / max(elapsed, 1e-9))
    return OfflineResult(clip, source, report, rt.stats, float(human_height))


def default_bvh_path() -> Path:
    """The shared Xsens take used by tests and the benchmark."""

    return require_data("motions/human_bvh/251021_04_boxing_120Hz_cm_3DsMax.bvh")
