"""``--frames START:STOP`` (``teleopit bench hands``, ``dist_analysis``): the frames it picks."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from teleopit_envs.hands.frame_range import format_frame_range, parse_frame_range, select_frames


@pytest.mark.parametrize(
    ("text", "start", "stop"),
    [("0:310", 0, 310), ("310:", 310, None), (":5", None, 5), ("-10:", -10, None), (":", None, None)],
)
def test_parse_and_format(text, start, stop):
    s = parse_frame_range(text)
    assert (s.start, s.stop, s.step) == (start, stop, None)
    assert parse_frame_range(format_frame_range(s)) == s


@pytest.mark.parametrize("text", ["5", "1:2:3", "a:b", "0.5:3", "1-3", ""])
def test_parse_rejects(text):
    with pytest.raises(argparse.ArgumentTypeError, match="invalid frame range"):
        parse_frame_range(text)


def test_select_matches_an_independent_slice():
    """Range first, then stride, then max frames; ends clipped as Python clips them."""
    kp = np.arange(621 * 63, dtype=float).reshape(621, 21, 3)
    ids = np.arange(621)
    cases = [("0:310", 1, None), ("310:621", 1, None), ("310:", 3, None), ("-50:-10", 2, 7), (":", 1, 4), ("600:9999", 1, None)]
    for text, stride, n in cases:
        start, stop = (int(p) if p else None for p in text.split(":"))
        expect = ids[start:stop][::stride][:n]
        got = select_frames(kp, parse_frame_range(text), stride, n)
        np.testing.assert_array_equal(got, kp[expect])
    np.testing.assert_array_equal(select_frames(kp), kp)


@pytest.mark.parametrize(
    ("frames", "stride", "n", "match"),
    [("700:800", 1, None, "--frames 700:800 selects no frames of the recording's 621"), ("5:5", 1, None, "--frames 5:5"),
     ("0:10", 0, None, "--stride 0"), ("0:10", 1, 0, "--max-frames 0")],
)  # fmt: skip
def test_select_rejects_empty_picks(frames, stride, n, match):
    with pytest.raises(ValueError, match=match):
        select_frames(np.zeros((621, 21, 3)), parse_frame_range(frames), stride, n)


def test_bench_frames_equal_the_sliced_recording(data_root, tmp_path):
    """``--frames 20:44 --stride 2`` on the shared recording gives the numbers of a recording holding
    exactly those frames; a bad range exits 2 naming the flag and the value."""
    from teleopit_envs.hands.cli import bench_hands_main
    from teleopit_envs.hands.recordings import load_recording

    rec = load_recording(data_root / "hand_recordings" / "human_joint_right.pkl")
    np.savez(tmp_path / "cut.npz", keypoints=rec.keypoints[20:44][::2])
    common = ["--hands", "linkerhand_l6_right", "--methods", "ours", "--no-plots", "--warmup", "0"]
    assert bench_hands_main([*common, "--frames", "20:44", "--stride", "2", "--out", str(tmp_path / "a")]) == 0
    assert bench_hands_main([*common, "--recording", str(tmp_path / "cut.npz"), "--out", str(tmp_path / "b")]) == 0
    a, b = (json.loads((tmp_path / d / "results.json").read_text()) for d in "ab")
    assert a["settings"]["frames"] == b["settings"]["frames"] == 12
    assert a["settings"]["frame_range"] == "20:44" and b["settings"]["frame_range"] == ":"
    ra, rb = a["hands"]["linkerhand_l6_right"]["ours"], b["hands"]["linkerhand_l6_right"]["ours"]
    for key in ("e_dir_deg", "e_key", "e_dist_mm", "e_frame_deg"):
        assert ra[key] == pytest.approx(rb[key], abs=1e-9)
    assert bench_hands_main([*common, "--frames", "900:", "--out", str(tmp_path / "c")]) == 2
    with pytest.raises(SystemExit) as exc:
        bench_hands_main([*common, "--frames", "1-3", "--out", str(tmp_path / "d")])
    assert exc.value.code == 2


def test_dist_analysis_bad_range_exits_2(data_root, tmp_path, capsys):
    from teleopit_envs.hands.dist_analysis import main

    assert main(["--frames", "621:", "--out", str(tmp_path)]) == 2
    assert "--frames 621: selects no frames" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["--frames", "0:x", "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert "argument --frames: invalid frame range '0:x'" in capsys.readouterr().err
