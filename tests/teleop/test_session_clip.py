"""A session -> a G1 clip through the live retargeting path (``teleopit retarget-session``)."""

from __future__ import annotations

import numpy as np
import pytest

from teleopit_envs.motion.loaders import load_motion
from teleopit_teleop.session import Session
from teleopit_teleop.session_clip import main, session_to_clip
from teleopit_teleop.synthetic import synthetic_operator


@pytest.fixture(scope="module")
def operator() -> Session:
    return synthetic_operator(duration_s=4.0)


def test_clip_spans_the_session_at_50_hz_within_the_speed_cap(operator):
    clip = session_to_clip(operator)
    assert clip.fps == 50.0
    assert clip.num_frames == int(np.floor(operator.duration_s * 50.0 + 1e-9)) + 1
    # The operator stands: the pelvis stays at standing height and the feet stay put.
    assert 0.7 < clip.root_pos[:, 2].min() and clip.root_pos[:, 2].max() < 0.85
    assert np.ptp(clip.root_pos[:, :2], axis=0).max() < 0.1
    # No joint moves faster than the retargeter's default cap (20 rad/s; resampling only interpolates).
    assert (np.abs(np.diff(clip.joint_pos, axis=0)) * clip.fps).max() <= 20.0 + 1e-6


def test_frames_without_a_body_are_skipped(operator):
    import dataclasses

    frames = list(operator.frames)
    for k in range(0, len(frames), 2):
        frames[k] = dataclasses.replace(frames[k], body_pose7_u=None)
    holey = Session(operator.times_s, tuple(frames), operator.rate_hz, 0, "holey")
    full, half = session_to_clip(operator), session_to_clip(holey)
    assert half.num_frames <= full.num_frames
    with pytest.raises(ValueError, match="body frame"):
        session_to_clip(Session(operator.times_s[:3], tuple(dataclasses.replace(f, body_pose7_u=None) for f in operator.frames[:3]),
                                operator.rate_hz, 0, "empty"))  # fmt: skip


def test_cli_writes_a_loadable_clip(tmp_path, capsys):
    out = tmp_path / "op.npz"
    assert main(["builtin", "--out", str(out)]) == 0
    clip = load_motion(out)
    assert clip.num_frames == 1000 and clip.joint_pos.shape == (1000, 29)
    assert main([str(tmp_path / "missing.jsonl"), "--out", str(out)]) == 2
    assert "missing.jsonl" in capsys.readouterr().err
