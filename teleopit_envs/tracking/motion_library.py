"""All reference clips of an env, concatenated at the control rate for batched lookup."""

from __future__ import annotations

import numpy as np

from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.motion.fk import ReferenceMotion, build_reference
from teleopit_envs.tracking.state import ReferenceFrame


class MotionLibrary:
    """Reference motions indexed by (clip, frame); frame k is time k / fps."""

    def __init__(self, clips: list[MotionClip], fps: float = 50.0):
        if not clips:
            raise ValueError("MotionLibrary needs at least one clip")
        self.fps = fps
        self.references: list[ReferenceMotion] = [build_reference(c, fps) for c in clips]
        self.names = [r.name for r in self.references]
        self.num_frames = np.array([r.num_frames for r in self.references])
        self.offsets = np.concatenate([[0], np.cumsum(self.num_frames)[:-1]])
        self.durations = (self.num_frames - 1) / fps
        cat = lambda f: np.concatenate([getattr(r, f) for r in self.references], axis=0)
        self.joint_pos = cat("joint_pos")
        self.joint_vel = cat("joint_vel")
        self.root_pos = cat("root_pos")
        self.root_quat = cat("root_quat")
        self.root_lin_vel = cat("root_lin_vel")
        self.root_ang_vel = cat("root_ang_vel")
        self.body_pos_w = cat("body_pos_w")
        self.body_quat_w = cat("body_quat_w")
        self.body_lin_vel_w = cat("body_lin_vel_w")
        self.body_ang_vel_w = cat("body_ang_vel_w")

    @property
    def num_clips(self) -> int:
        return len(self.references)

    def last_frame(self, clip: np.ndarray) -> np.ndarray:
        return self.num_frames[clip] - 1

    def global_index(self, clip: np.ndarray, frame: np.ndarray) -> np.ndarray:
        frame = np.clip(frame, 0, self.num_frames[clip] - 1)
        return self.offsets[clip] + frame

    def frame(self, clip: np.ndarray, frame: np.ndarray) -> ReferenceFrame:
        """The reference at (clip, frame) for each env (frame clamped to the clip)."""
        g = self.global_index(np.asarray(clip), np.asarray(frame))
        return ReferenceFrame(
            self.joint_pos[g],
            self.joint_vel[g],
            self.body_pos_w[g],
            self.body_quat_w[g],
            self.body_lin_vel_w[g],
            self.body_ang_vel_w[g],
        )

    def sample_clip_and_time(self, rng: np.random.Generator) -> tuple[int, float]:
        """A clip with probability proportional to its duration, and a uniform time inside it."""
        p = self.durations / self.durations.sum()
        clip = int(rng.choice(self.num_clips, p=p))
        return clip, float(rng.uniform(0.0, self.durations[clip]))
