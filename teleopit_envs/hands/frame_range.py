"""``--frames START:STOP``: which frames of a recording a benchmark runs on.

Python slice semantics on the recording's frames (either end may be left out, negative
counts from the end, an end past the recording is clipped); applied first, then
``--stride``, then ``--max-frames``. Used to run on part of a recording and judge on the
rest (``--frames 0:310`` to choose, ``--frames 310:`` to check).
"""

from __future__ import annotations

import argparse

import numpy as np


def parse_frame_range(text: str) -> slice:
    """``"START:STOP"`` -> ``slice(START, STOP)`` (an argparse ``type``: bad text exits 2 naming the flag)."""
    parts = text.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"invalid frame range {text!r}: expected START:STOP (e.g. 0:310, 310:)")
    try:
        start, stop = (int(p) if p.strip() else None for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid frame range {text!r}: START and STOP must be integers or empty") from None
    return slice(start, stop)


def format_frame_range(frames: slice | None) -> str:
    """``slice(0, 310)`` -> ``"0:310"``; ``None`` (every frame) -> ``":"``."""
    if frames is None:
        return ":"
    return f"{'' if frames.start is None else frames.start}:{'' if frames.stop is None else frames.stop}"


def select_frames(
    keypoints: np.ndarray, frames: slice | None = None, stride: int = 1, max_frames: int | None = None
) -> np.ndarray:
    """``keypoints[frames][::stride][:max_frames]``; raises ValueError naming the flag on an empty pick."""
    if stride < 1:
        raise ValueError(f"--stride {stride}: must be >= 1")
    if max_frames is not None and max_frames < 1:
        raise ValueError(f"--max-frames {max_frames}: must be >= 1")
    picked = keypoints[frames if frames is not None else slice(None)]
    if len(picked) == 0:
        raise ValueError(f"--frames {format_frame_range(frames)} selects no frames of the recording's {len(keypoints)}")
    return picked[::stride][:max_frames]
