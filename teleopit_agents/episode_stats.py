"""Episode statistics of a PPO rollout: each finished episode's return, length and whether it timed out."""

from __future__ import annotations

import numpy as np


class EpisodeStats:
    """Running per-env returns; finished episodes' return, length and whether they reached the time limit."""

    def __init__(self, n: int):
        self.ret = np.zeros(n)
        self.finished: list[tuple[float, int, bool]] = []

    def add(self, batch) -> None:
        """Accumulate a ``(N, T)`` batch: rewards into the running returns, ``done`` steps close episodes."""
        rew = batch.get(("next", "reward")).squeeze(-1).cpu().numpy()  # (N, T)
        done = batch.get(("next", "done")).squeeze(-1).cpu().numpy()
        trunc = batch.get(("next", "truncated")).squeeze(-1).cpu().numpy()
        steps = batch.get(("next", "episode_step")).squeeze(-1).cpu().numpy()
        for t in range(rew.shape[1]):
            self.ret += rew[:, t]
            for i in np.nonzero(done[:, t])[0]:
                self.finished.append((float(self.ret[i]), int(steps[i, t]), bool(trunc[i, t])))
                self.ret[i] = 0.0

    def pop(self) -> dict[str, float]:
        """Means over the episodes finished since the last call (``{}``: none finished)."""
        if not self.finished:
            return {}
        r, length, timeout = zip(*self.finished)
        self.finished = []
        return {
            "episode_return": float(np.mean(r)),
            "episode_length": float(np.mean(length)),
            "timeout_share": float(np.mean(timeout)),
            "episodes": len(r),
        }
