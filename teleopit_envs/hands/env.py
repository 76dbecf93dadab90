"""``Teleopit/HandRetarget-v0``: retarget a replayed human hand recording, one frame a step.

Observation (Dict): ``keypoints`` — the current wrist-frame human keypoints ``(21, 3)``;
``q_prev`` — the previous robot configuration (independent joints). Action: independent
joint targets normalised to ``[-1, 1]`` over the joint limits,
``q = q_lo + (a + 1)/2 (q_hi - q_lo)``. Reward: ``-(L_dir + L_dist + L_frame)`` with the
shared weights (no smoothing term). Episodes replay the recording from its start; ``info``
carries the terms and the benchmark's metrics for the frame.

Example::

    import gymnasium as gym
    from teleopit_envs.hands.registration import register_hand_envs
    register_hand_envs()
    env = gym.make("Teleopit/HandRetarget-v0", hand="sharpa_wave_right")
    obs, info = env.reset(seed=0)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from teleopit_envs.hands.keypoints import KEYPOINT_INDEX, to_wrist_frame
from teleopit_envs.hands.kinematics import HandKinematics
from teleopit_envs.hands.metrics import frame_metrics
from teleopit_envs.hands.model import HandModel, load_hand
from teleopit_envs.hands.objective import ObjectiveWeights, RetargetObjective
from teleopit_envs.hands.recordings import load_recording
from teleopit_envs.hands.synthetic import synthetic_recording

DEFAULT_HAND = "sharpa_wave_right"


def observe_keypoints(kp_wrist: np.ndarray) -> np.ndarray:
    """The ``keypoints`` observation of wrist-frame keypoints ``(21, 3)``: clipped to the box, float32.

    Also what :class:`~teleopit_envs.hands.learned.LearnedRetargeter` feeds its network.
    """
    return np.clip(np.asarray(kp_wrist), -1.0, 1.0).astype(np.float32)


class HandRetargetEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """Hand retargeting as an environment.

    Args:
        hand: configured hand name, or a loaded hand (e.g. a mirrored left one).
        recording: keypoint recording path (``.npz``/``.pkl``), an array ``(T, 21, 3)`` of
            world-frame keypoints, or ``None`` for the built-in synthetic recording.
        weights: objective weights (default: the shared set).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, hand: str | HandModel = DEFAULT_HAND, recording: str | Path | np.ndarray | None = None,
                 weights: ObjectiveWeights | None = None) -> None:  # fmt: skip
        self.hand = load_hand(hand) if isinstance(hand, str) else hand
        self.kin = HandKinematics(self.hand)
        self.objective = RetargetObjective(self.kin, weights)
        if recording is None:
            frames = synthetic_recording()
        elif isinstance(recording, np.ndarray):
            frames = recording
        else:
            frames = load_recording(recording).keypoints
        self.frames_w = np.stack([to_wrist_frame(k) for k in frames]).astype(np.float32)
        cpl = self.kin.coupling
        self._lo, self._hi = cpl.lower.astype(np.float64), cpl.upper.astype(np.float64)
        self.observation_space = gym.spaces.Dict({
            "keypoints": gym.spaces.Box(-1.0, 1.0, (21, 3), np.float32),
            "q_prev": gym.spaces.Box(self._lo.astype(np.float32), self._hi.astype(np.float32), dtype=np.float32),
        })  # fmt: skip
        self.action_space = gym.spaces.Box(-1.0, 1.0, (cpl.n,), np.float32)
        self._fidx = tuple(KEYPOINT_INDEX[k] for k in self.hand.config.thumb_frame)
        self._t = 0
        self._act: np.ndarray | None = None
        self._q_prev = np.clip(np.zeros(cpl.n), self._lo, self._hi)

    def action_to_q(self, action: np.ndarray) -> np.ndarray:
        """``q = q_lo + (clip(a, -1, 1) + 1)/2 (q_hi - q_lo)``."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return self._lo + 0.5 * (a + 1.0) * (self._hi - self._lo)

    def q_to_action(self, q: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`action_to_q` (for expert actions)."""
        return (2.0 * (np.asarray(q) - self._lo) / (self._hi - self._lo) - 1.0).astype(np.float32)

    def _obs(self) -> dict[str, np.ndarray]:
        return {"keypoints": observe_keypoints(self.frames_w[self._t]),
                "q_prev": np.clip(self._q_prev, self._lo, self._hi).astype(np.float32)}  # fmt: skip

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):  # type: ignore[override]
        """Start the recording again (``options={"start": t}`` starts at frame ``t``)."""
        super().reset(seed=seed)
        self._t = int((options or {}).get("start", 0)) % len(self.frames_w)
        self._act = None
        self._q_prev = np.clip(np.zeros(self.kin.n), self._lo, self._hi)
        return self._obs(), {"frame": self._t}

    def step(self, action: np.ndarray):  # type: ignore[override]
        """Score the action on the current frame, then advance one frame."""
        q = self.action_to_q(action)
        human = self.frames_w[self._t].astype(np.float64)
        target = self.objective.human_target(human, prev_activation=self._act)
        self._act = target.activation
        robot = self.kin.points(q)
        vals, _ = self.objective.point_terms(np.nan_to_num(robot), target)
        reward = -float(sum(vals.values()))
        m = frame_metrics(robot, human, self._fidx)  # type: ignore[arg-type]
        info = {"frame": self._t, **{f"loss_{k}": v for k, v in vals.items()},
                "e_dir_deg": m.e_dir_deg, "e_dist_mm": m.e_dist_mm, "e_frame_deg": m.e_frame_deg}  # fmt: skip
        self._q_prev = q
        self._t += 1
        truncated = self._t >= len(self.frames_w)
        if truncated:
            self._t = len(self.frames_w) - 1
        return self._obs(), reward, False, truncated, info
