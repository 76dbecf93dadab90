"""Failure-aware rewind sampling: the one decision shared by the single and the vector wrappers."""

from __future__ import annotations

import numpy as np


def rewind_decision(
    rng: np.random.Generator,
    terminated: bool,
    truncated: bool,
    clip: int,
    failure_time_s: float,
    keep_prob: float = 0.8,
    rewind_s: tuple[float, float] = (0.5, 1.5),
) -> tuple[int | None, float | None]:
    """Where the next episode starts after this one ended.

    After a terminated (not truncated) episode, with probability ``keep_prob`` restart the same clip at a
    uniform ``rewind_s`` seconds before the failure time (clamped to the clip start); otherwise return
    ``(None, None)``: the env's duration-proportional sampling decides.
    """
    if not terminated or truncated:
        return None, None
    if rng.uniform() >= keep_prob:
        return None, None
    back = rng.uniform(rewind_s[0], rewind_s[1])
    return int(clip), float(max(0.0, failure_time_s - back))
