"""Repair of single-frame IK branch flips in retargeted clips.

Some retargeted clips (the "G1 Moves" set) switch a shoulder between two inverse-kinematics branches
from one frame to the next: pitch, roll and yaw jump together by ~0.65 rad in 1/60 s (~40 rad/s) while
the hand barely moves. No G1 joint follows that, and a tracker trained on it learns to chase a
reference velocity spike. :func:`repair_joint_flips` finds every frame interval in which a joint moves
faster than ``max_speed``, and replaces that joint over the flip (padded by ``pad_s`` each side) by a
straight blend between the last good frame before and the first good frame after.
"""

from __future__ import annotations

import numpy as np

from teleopit_envs.motion.clip import MotionClip


def flip_intervals(joint_pos: np.ndarray, fps: float, max_speed: float) -> list[tuple[int, int, int]]:
    """``(joint, first_frame, last_frame)`` of each run of frame steps faster than ``max_speed`` (rad/s).

    A step ``t`` is the move from frame ``t`` to ``t + 1``; a run of steps ``a..b`` spans frames ``a..b+1``.
    """
    fast = np.abs(np.diff(joint_pos, axis=0)) * fps > max_speed  # (T-1, J)
    out = []
    for j in np.nonzero(fast.any(axis=0))[0]:
        steps = np.nonzero(fast[:, j])[0]
        start = prev = int(steps[0])
        for s in map(int, steps[1:]):
            if s > prev + 1:
                out.append((int(j), start, prev + 1))
                start = s
            prev = s
        out.append((int(j), start, prev + 1))
    return out


def repair_joint_flips(clip: MotionClip, max_speed: float = 25.0, pad_s: float = 0.05) -> MotionClip:
    """``clip`` with each joint's too-fast runs replaced by a linear blend; a note per repaired joint.

    Args:
        max_speed: rad/s above which a frame step counts as a flip (the G1's fastest joints reach ~20-30 rad/s
            unloaded; human arm swings in LAFAN1 stay below ~15 rad/s for 99.9 % of steps).
        pad_s: seconds added before and after each run so the blend starts and ends on settled frames.
    """
    intervals = flip_intervals(clip.joint_pos, clip.fps, max_speed)
    if not intervals:
        return clip
    q = clip.joint_pos.copy()
    t_last = clip.num_frames - 1
    pad = int(round(pad_s * clip.fps))
    for j, a, b in intervals:
        lo, hi = max(a - pad, 0), min(b + pad, t_last)
        if lo == 0 or hi == t_last:  # a flip at an end: hold the settled side
            q[lo : hi + 1, j] = q[hi, j] if lo == 0 else q[lo, j]
        else:
            w = np.linspace(0.0, 1.0, hi - lo + 1)
            q[lo : hi + 1, j] = (1 - w) * q[lo, j] + w * q[hi, j]
    frames = sorted({a for _, a, _ in intervals})
    note = (
        f"{clip.source or clip.name}: repaired {len(intervals)} joint flip(s) faster than {max_speed:g} rad/s "
        f"at frame(s) {frames[:10]}{' ...' if len(frames) > 10 else ''} (linear blend, {pad_s:g} s padding)"
    )
    return MotionClip(
        clip.name, clip.fps, clip.root_pos, clip.root_quat_wxyz, q, clip.joint_names, clip.source, (*clip.notes, note)
    )
