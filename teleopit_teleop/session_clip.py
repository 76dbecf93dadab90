"""A teleop session (recorded, or the builtin operator) -> a G1 reference clip.

``teleopit retarget-session SESSION|builtin --out clip.npz``: each body frame goes through the
same path as the live runtime (Unity -> Z up in :func:`teleopit_teleop.frames.unity_to_xr_frame`,
:func:`teleopit_envs.body.pico.xr_frame_to_human`, the PICO body's
:class:`~teleopit_teleop.inputs.body.SourceBodyRetargeter`), at the session's rate; the result is
resampled to the tracking env's 50 Hz. The clip trains or evaluates a tracker on what an operator
actually sends (``motions=clip.npz``, or a dataset spec entry).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from teleopit_envs.body.pico import xr_frame_to_human
from teleopit_envs.motion.clip import MotionClip, save_clip
from teleopit_envs.motion.resample import resample
from teleopit_envs.robots.g1_constants import JOINT_NAMES
from teleopit_teleop.frames import unity_to_xr_frame
from teleopit_teleop.inputs.body import SourceBodyRetargeter, pico_body_spec
from teleopit_teleop.session import Session, SessionError
from teleopit_teleop.sources import load_replay


def session_to_clip(session: Session, fps: float = 50.0, human_height: float | None = None) -> MotionClip:
    """Retarget every body frame of ``session``; frames without a body are skipped (they hold no pose).

    Raises:
        ValueError: the session carries fewer than two body frames.
    """
    spec = pico_body_spec()
    rt = SourceBodyRetargeter(lambda: spec, human_height)
    times, root_pos, root_quat, joints = [], [], [], []
    for t, tracking in zip(session.times_s, session.frames):
        human = xr_frame_to_human(unity_to_xr_frame(tracking))
        ref = rt.step(human) if human is not None else None
        if ref is None:
            continue
        times.append(t)
        root_pos.append(ref.root_pos_w)
        root_quat.append(ref.root_quat_w)
        joints.append(ref.joint_pos)
    if len(times) < 2:
        raise ValueError(f"session {session.name!r}: {len(times)} body frame(s); a clip needs at least 2")
    # The retargeter runs at the source's nominal rate (the live path does too); the clip is resampled from it.
    source = MotionClip(session.name or "session", session.rate_hz, np.array(root_pos), np.array(root_quat),
                        np.array(joints), JOINT_NAMES, f"{session.name} (retargeted: pico_smpl)")  # fmt: skip
    return resample(source, fps)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="teleopit retarget-session", description=__doc__.splitlines()[0])
    p.add_argument("session", help="session file (.jsonl, .jsonl.gz, .mcap) or 'builtin'")
    p.add_argument("--out", type=Path, required=True, help="output clip (.npz)")
    p.add_argument("--fps", type=float, default=50.0)
    p.add_argument("--height", type=float, default=None, help="operator height in m (default 1.70)")
    args = p.parse_args(argv)

    try:
        session = load_replay(args.session)
        clip = session_to_clip(session, args.fps, args.height)
        save_clip(clip, args.out)  # refuses a clip holding NaN (MotionFileError, a ValueError)
    except (SessionError, ValueError, OSError) as exc:
        msg = str(exc) if args.session in str(exc) else f"{args.session}: {exc}"
        print(f"teleopit retarget-session: {msg}", file=sys.stderr)
        return 2
    print(f"{args.out}: {clip.num_frames} frames at {clip.fps:g} Hz ({clip.duration:.2f} s) from {session.name!r}")
    return 0
