import pickle
import warnings

import numpy as np
import pytest

from teleopit_envs.math import quat as qm
from teleopit_envs.motion import MotionClip, MotionFileError, load_clip, save_clip
from teleopit_envs.motion.loaders import find_motion_files, load_motion, read_g1_csv
from teleopit_envs.motion.safe_pickle import UnsafePickleError, load_numpy_pickle
from teleopit_envs.robots import g1_constants as g1


def _clip(n=60, fps=30.0):
    t = np.arange(n) / fps
    root = np.stack([0.3 * t, 0 * t, 0.76 + 0 * t], 1)
    quat = qm.from_euler_xyz(0 * t, 0 * t, 0.2 * t)
    joints = np.tile(g1.default_joint_pos(), (n, 1))
    return MotionClip("test", fps, root, quat, joints, g1.JOINT_NAMES, "unit-test")


def _write_csv(path, clip):
    a = np.concatenate([clip.root_pos, qm.wxyz_to_xyzw(clip.root_quat_wxyz), clip.joint_pos], 1)
    np.savetxt(path, a, delimiter=",", fmt="%.6f")


def test_save_load_round_trip(tmp_path):
    c = _clip()
    d = load_clip(save_clip(c, tmp_path / "c.npz"))
    assert d.name == c.name and d.fps == c.fps and d.joint_names == g1.JOINT_NAMES and d.source == "unit-test"
    for f in ("root_pos", "root_quat_wxyz", "joint_pos"):
        np.testing.assert_array_equal(getattr(d, f), getattr(c, f))
    z = np.load(tmp_path / "c.npz")
    assert str(z["format"]) == "teleopit_clip" and int(z["version"]) == 1


def test_csv_quaternion_order_is_xyzw(tmp_path):
    c = _clip()
    _write_csv(tmp_path / "a.csv", c)
    d = read_g1_csv(tmp_path / "a.csv")
    np.testing.assert_allclose(d.root_quat_wxyz, c.root_quat_wxyz, atol=1e-6)


def test_truncated_and_wrong_columns_refused(tmp_path):
    c = _clip()
    _write_csv(tmp_path / "a.csv", c)
    text = (tmp_path / "a.csv").read_text()
    cut = text.index("\n", len(text) // 2) + 12
    (tmp_path / "trunc.csv").write_text(text[:cut])  # cut mid-row
    with pytest.raises(MotionFileError, match=r"trunc.csv: line \d+: \d+ columns, expected 36"):
        load_motion(tmp_path / "trunc.csv")
    lines = text.splitlines()
    lines[5] = lines[5] + ",0.0"
    (tmp_path / "cols.csv").write_text("\n".join(lines))
    with pytest.raises(MotionFileError, match="line 6: 37 columns"):
        load_motion(tmp_path / "cols.csv")


def test_nan_refused_naming_frame(tmp_path):
    c = _clip()
    c.joint_pos[17, 3] = np.nan
    _write_csv(tmp_path / "n.csv", c)
    with pytest.raises(MotionFileError, match="n.csv: frame 17: field joint_pos holds NaN"):
        load_motion(tmp_path / "n.csv")


def test_quaternion_norms(tmp_path):
    c = _clip()
    c.root_quat_wxyz[:] *= 1.02
    _write_csv(tmp_path / "q.csv", c)
    with pytest.warns(UserWarning, match="normalised"):
        d = load_motion(tmp_path / "q.csv")
    np.testing.assert_allclose(np.linalg.norm(d.root_quat_wxyz, axis=1), 1.0)
    c.root_quat_wxyz[10] *= 1.5
    _write_csv(tmp_path / "q2.csv", c)
    with pytest.raises(MotionFileError, match="frame 10: root quaternion norm"):
        load_motion(tmp_path / "q2.csv")


def test_glitch_trimmed_at_start_refused_inside(tmp_path):
    c = _clip()
    c.root_pos[0, 2] = 1.8
    _write_csv(tmp_path / "g.csv", c)
    with pytest.warns(UserWarning, match=r"g.csv: trimmed glitch frame\(s\) 0..0 at the start"):
        d = load_motion(tmp_path / "g.csv")
    assert d.num_frames == c.num_frames - 1
    c = _clip()
    c.root_pos[30, 0] += 1.0
    _write_csv(tmp_path / "g2.csv", c)
    with pytest.raises(MotionFileError, match="frame 30: root jumps"):
        load_motion(tmp_path / "g2.csv")


def test_feet_far_below_floor_refused(tmp_path):
    c = _clip()
    low = MotionClip("f", c.fps, c.root_pos - np.array([0, 0, 0.5]), c.root_quat_wxyz, c.joint_pos)
    save_clip(low, tmp_path / "f.npz")
    with pytest.raises(MotionFileError, match=r"frame \d+: foot 0.5. m below the floor"):
        load_motion(tmp_path / "f.npz")


def test_joint_limit_violation_reported_and_clipped_on_request(tmp_path):
    from teleopit_envs.motion.validate import ValidationConfig

    c = _clip()
    c.joint_pos[5, g1.JOINT_NAMES.index("left_knee_joint")] = 3.2  # limit 2.8798
    save_clip(c, tmp_path / "l.npz")
    with pytest.warns(UserWarning, match="left_knee_joint by 0.320 rad at frame 5"):
        d = load_motion(tmp_path / "l.npz")
    assert d.joint_pos[5, 3] == 3.2
    with pytest.warns(UserWarning, match="clipped"):
        d = load_motion(tmp_path / "l.npz", ValidationConfig(clip_to_limits=True))
    assert d.joint_pos[5, 3] == pytest.approx(2.8798)


def test_restricted_unpickler(tmp_path):
    good = {"a": np.arange(3.0), "fps": np.float64(30.0), "names": ["x", "y"]}
    (tmp_path / "ok.pkl").write_bytes(pickle.dumps(good))
    out = load_numpy_pickle(tmp_path / "ok.pkl")
    np.testing.assert_array_equal(out["a"], good["a"])

    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    (tmp_path / "evil.pkl").write_bytes(pickle.dumps({"x": Evil()}))
    with pytest.raises(UnsafePickleError, match="builtins.print"):
        load_numpy_pickle(tmp_path / "evil.pkl")


def test_every_shared_clip_loads(data_root):
    files = [f for f in find_motion_files(data_root / "motions")]
    assert len(files) >= 19
    for f in files:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            c = load_motion(f)
        assert c.num_frames > 100 and c.joint_pos.shape[1] == 29


def test_shared_glitch_clip_is_trimmed(data_root):
    with pytest.warns(UserWarning, match="0807_yanjie_walk_004.pkl: trimmed glitch"):
        c = load_motion(data_root / "motions/g1_twist2_pico_pkl/0807_yanjie_walk_004.pkl")
    assert c.root_pos[0, 2] < 0.9


def test_corrupted_copies_of_shared_clips_refused(data_root, tmp_path):
    src = (data_root / "motions/g1_lafan1_csv/walk1_subject1.csv").read_text().splitlines()
    (tmp_path / "t.csv").write_text("\n".join(src[:100]) + "\n" + src[100][:40])
    with pytest.raises(MotionFileError, match="line 101"):
        load_motion(tmp_path / "t.csv")
    bad = list(src[:100])
    bad[50] = bad[50].replace(bad[50].split(",")[8], "nan", 1)
    (tmp_path / "n.csv").write_text("\n".join(bad))
    with pytest.raises(MotionFileError, match="frame 50"):
        load_motion(tmp_path / "n.csv")
    d = load_numpy_pickle(data_root / "motions/g1_twist2_pico_pkl/0807_yanjie_walk_001.pkl")
    d["dof_pos"] = d["dof_pos"][:, :20]
    (tmp_path / "w.pkl").write_bytes(pickle.dumps(d))
    with pytest.raises(MotionFileError, match=r"dof_pos has shape \(416, 20\)"):
        load_motion(tmp_path / "w.pkl")


def test_mjlab_npz_layout(tmp_path):
    c = _clip()
    bodies = np.zeros((c.num_frames, 3, 3))
    bodies[:, 0] = c.root_pos
    quats = np.tile([1.0, 0, 0, 0], (c.num_frames, 3, 1))
    quats[:, 0] = c.root_quat_wxyz
    np.savez(
        tmp_path / "m.npz",
        fps=np.array([30]),
        joint_pos=c.joint_pos,
        joint_vel=np.zeros_like(c.joint_pos),
        body_pos_w=bodies,
        body_quat_w=quats,
    )
    d = load_motion(tmp_path / "m.npz")
    np.testing.assert_allclose(d.root_pos, c.root_pos)
    np.testing.assert_allclose(d.root_quat_wxyz, c.root_quat_wxyz)
    assert d.fps == 30.0
    np.savez(tmp_path / "bad.npz", fps=np.array([30]), joint_pos=c.joint_pos)
    with pytest.raises(MotionFileError, match="missing field 'body_pos_w'"):
        load_motion(tmp_path / "bad.npz")
