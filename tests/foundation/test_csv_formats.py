"""CSV frame rate and quaternion order come from the folder's declaration; IK flips are blended out."""

import warnings

import numpy as np
import pytest

from teleopit_envs.math import quat as qm
from teleopit_envs.motion import MotionClip, MotionFileError
from teleopit_envs.motion.csv_format import DEFAULT_CSV_FORMAT, CsvFormat, csv_format_for, parse_formats
from teleopit_envs.motion.loaders import load_motion, read_g1_csv
from teleopit_envs.motion.repair import flip_intervals, repair_joint_flips
from teleopit_envs.robots import g1_constants as g1

YAW90_WXYZ = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])


def _rows(n: int, quat_cols: np.ndarray) -> np.ndarray:
    root = np.stack([np.linspace(0, 1, n), np.zeros(n), np.full(n, 0.78)], 1)
    return np.concatenate([root, np.tile(quat_cols, (n, 1)), np.tile(g1.default_joint_pos(), (n, 1))], 1)


def _write(folder, name, rows):
    folder.mkdir(parents=True, exist_ok=True)
    np.savetxt(folder / name, rows, delimiter=",", fmt="%.9f")
    return folder / name


def test_folder_declares_fps(tmp_path):
    rows = _rows(121, qm.wxyz_to_xyzw(YAW90_WXYZ[None])[0])
    slow = read_g1_csv(_write(tmp_path / "unlisted", "a.csv", rows))
    fast = read_g1_csv(_write(tmp_path / "g1_moves_csv", "a.csv", rows))
    assert slow.fps == 30.0 and fast.fps == 60.0
    assert slow.duration == pytest.approx(120 / 30) and fast.duration == pytest.approx(120 / 60)


def test_folder_declares_quaternion_order(tmp_path):
    # The same four numbers are a 90 degree yaw when read as declared, and something else when not.
    xyzw = _write(tmp_path / "g1_lafan1_unitree_csv", "a.csv", _rows(10, qm.wxyz_to_xyzw(YAW90_WXYZ[None])[0]))
    wxyz = _write(tmp_path / "g1_kimodo_csv", "a.csv", _rows(10, YAW90_WXYZ))
    np.testing.assert_allclose(read_g1_csv(xyzw).root_quat_wxyz[0], YAW90_WXYZ, atol=1e-9)
    np.testing.assert_allclose(read_g1_csv(wxyz).root_quat_wxyz[0], YAW90_WXYZ, atol=1e-9)
    misread = read_g1_csv(wxyz, CsvFormat(30.0, "xyzw")).root_quat_wxyz[0]
    assert np.abs(misread - YAW90_WXYZ).max() > 0.5


def test_unlisted_folder_gets_the_default_declaration(tmp_path):
    assert csv_format_for(tmp_path / "elsewhere" / "x.csv") == DEFAULT_CSV_FORMAT == CsvFormat(30.0, "xyzw", False)
    assert csv_format_for("/any/g1_kimodo_csv/x.csv") == CsvFormat(30.0, "wxyz", False)


def test_bad_declaration_names_the_folder_and_field():
    with pytest.raises(MotionFileError, match=r"formats.toml: folders.mine: .*quat"):
        parse_formats({"folders": {"mine": {"fps": 60, "quat": "zyxw"}}}, "formats.toml")
    with pytest.raises(MotionFileError, match=r"folders.mine: unknown field\(s\) \['rate'\]"):
        parse_formats({"folders": {"mine": {"rate": 60}}}, "formats.toml")


def _flip_clip(fps=60.0, n=120, jump_at=60, jump=0.65):
    q = np.tile(g1.default_joint_pos(), (n, 1))
    j = g1.JOINT_NAMES.index("left_shoulder_pitch_joint")
    q[:, j] = np.linspace(-0.5, -0.3, n)  # a slow legal motion (2.4 rad/s at 60 fps)
    q[jump_at:, j] += jump  # an IK branch switch: one frame step of 0.65 rad = 39 rad/s
    root = np.tile([0.0, 0.0, 0.78], (n, 1))
    return MotionClip("flip", fps, root, np.tile([1.0, 0, 0, 0], (n, 1)), q, g1.JOINT_NAMES, "unit"), j


def test_flip_is_found_and_blended():
    clip, j = _flip_clip()
    assert flip_intervals(clip.joint_pos, clip.fps, 25.0) == [(j, 59, 60)]
    fixed = repair_joint_flips(clip, max_speed=25.0, pad_s=0.05)  # pad 3 frames: blend over frames 56..63
    speed = np.abs(np.diff(fixed.joint_pos, axis=0)) * fixed.fps
    assert speed.max() < 25.0
    np.testing.assert_array_equal(fixed.joint_pos[:57], clip.joint_pos[:57])
    np.testing.assert_array_equal(fixed.joint_pos[63:], clip.joint_pos[63:])
    # a straight line between the settled frames 56 and 63, by hand
    expect = clip.joint_pos[56, j] + (clip.joint_pos[63, j] - clip.joint_pos[56, j]) * np.arange(8) / 7
    np.testing.assert_allclose(fixed.joint_pos[56:64, j], expect)
    assert any("repaired 1 joint flip" in n for n in fixed.notes)


def test_fast_legal_motion_is_untouched():
    clip, _ = _flip_clip(jump=0.3)  # 0.3 rad in 1/60 s = 18 rad/s: fast, below the cap
    assert repair_joint_flips(clip, max_speed=25.0) is clip


def test_moves_folder_loads_at_60fps_without_flips(data_root):
    folder = data_root / "motions" / "g1_moves_csv"
    if not folder.is_dir():
        pytest.skip(f"{folder}: not in this data root")
    repaired = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for path in sorted(folder.glob("*.csv")):
            rows = sum(1 for line in path.read_text().splitlines() if line.strip())
            clip = load_motion(path)
            assert clip.fps == 60.0 and clip.num_frames == rows
            assert (np.abs(np.diff(clip.joint_pos, axis=0)) * 60).max() < 25.0, path.name
            repaired += any("joint flip" in n for n in clip.notes)
    assert repaired == 9  # the data README: "9 clips have 1-7 single-frame shoulder IK flips"


def test_train_split_has_no_near_ground_segments(data_root):
    from teleopit_envs.motion.dataset import load_split

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        clips = load_split("train")
    new = [c for c in clips if "g1_lafan1_unitree_csv" in c.source]
    if not new:
        pytest.skip("the new LAFAN1 takes are not in this data root")
    assert min(c.root_pos[:, 2].min() for c in new) >= 0.5
    assert sum(c.duration for c in clips) > 4000  # 1,003 s before the widening; ~4,930 s after
