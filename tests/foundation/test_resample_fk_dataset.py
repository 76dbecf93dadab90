import numpy as np
import pytest

from teleopit_envs.math import quat as qm
from teleopit_envs.motion import MotionClip
from teleopit_envs.motion.dataset import DatasetSpec, load_split, windows
from teleopit_envs.motion.fk import build_reference
from teleopit_envs.motion.resample import resample
from teleopit_envs.robots import g1_constants as g1


def _moving_clip(n=91, fps=30.0, v=0.4, yaw_rate=0.5):
    t = np.arange(n) / fps
    root = np.stack([v * t, 0 * t, 0.76 + 0 * t], 1)
    quat = qm.from_euler_xyz(0 * t, 0 * t, yaw_rate * t)
    return MotionClip("m", fps, root, quat, np.tile(g1.default_joint_pos(), (n, 1)))


def test_resample_keeps_coincident_frames_and_slerps():
    c = _moving_clip()
    r = resample(c, 50.0)
    assert r.fps == 50.0 and r.num_frames == 151  # 3.0 s
    np.testing.assert_allclose(r.root_pos[::5], c.root_pos[::3], atol=1e-12)  # t = 0, 0.1, ...
    np.testing.assert_allclose(qm.yaw(r.root_quat_wxyz), 0.5 * np.arange(151) / 50.0, atol=1e-9)


def test_reference_velocities_from_fk():
    ref = build_reference(_moving_clip(), fps=50.0, use_cache=False)
    np.testing.assert_allclose(ref.root_lin_vel[:, 0], 0.4, atol=1e-9)
    np.testing.assert_allclose(ref.root_ang_vel[:, 2], 0.5, atol=1e-6)
    np.testing.assert_allclose(ref.body_ang_vel_w[:, :, 2], 0.5, atol=1e-6)  # rigid rotation: every body
    np.testing.assert_allclose(ref.body_pos_w[:, 0], ref.root_pos, atol=1e-12)  # tracked body 0 = pelvis
    # A body at horizontal offset r from the yaw axis moves at v + w x r.
    r = ref.body_pos_w[:, 7] - ref.root_pos
    expected = np.array([0.4, 0, 0]) + np.cross(np.array([0, 0, 0.5]), r)
    np.testing.assert_allclose(ref.body_lin_vel_w[5:-5, 7], expected[5:-5], atol=2e-4)


def test_reference_cache_round_trip():
    c = _moving_clip()
    a = build_reference(c)
    b = build_reference(c)
    np.testing.assert_array_equal(a.body_pos_w, b.body_pos_w)


@pytest.mark.parametrize("stride, expected", [(10.0, 2), (5.0, 4), (2.5, 7)])
def test_window_counts(stride, expected):
    n = int(25.0 * 30) + 1  # a 25 s clip
    c = MotionClip("w", 30.0, np.zeros((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1)), np.zeros((n, 29)))
    w = windows([c], 10.0, stride)
    assert len(w) == expected
    assert all(x.start_s + 10.0 <= c.duration + 1e-9 for x in w)


def test_short_clip_gives_no_window():
    n = int(9.9 * 50) + 1
    c = MotionClip("s", 50.0, np.zeros((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1)), np.zeros((n, 29)))
    assert windows([c], 10.0, 10.0) == []


def test_spec_is_disjoint_and_loads(data_root):
    spec = DatasetSpec.load()
    assert {"train", "val", "mocap", "pico"} <= set(spec.splits)
    assert not any("fallAndGetUp" in r.file or "bones_seed" in r.file for r in spec.split("train"))
    assert all("accad" not in r.file for r in spec.split("pico"))
    mocap = load_split("mocap")
    assert len(windows(mocap)) >= 20


def test_overlapping_spec_refused(tmp_path):
    (tmp_path / "s.toml").write_text(
        '[splits.a]\nclips=[{file="x.csv", range=[0.0, 0.6]}]\n[splits.b]\nclips=[{file="x.csv", range=[0.5, 1.0]}]\n'
    )
    with pytest.raises(ValueError, match="overlap on x.csv"):
        DatasetSpec.load(tmp_path / "s.toml")


def test_builtin_clips_are_synthetic_and_valid():
    from teleopit_envs.motion.validate import validate_clip

    clips = load_split("builtin")
    assert {c.name for c in clips} == {"standing", "squat", "arm_swings", "stepping", "turning"}
    for c in clips:
        assert c.source == "synthetic"
        validate_clip(c)
    squat = next(c for c in clips if c.name == "squat")
    assert squat.root_pos[:, 2].max() - squat.root_pos[:, 2].min() > 0.15


def test_assets_prefix_resolves_under_the_project_assets(tmp_path):
    from teleopit_envs.motion.dataset import resolve_clip_file
    from teleopit_envs.motion.synthetic import BUILTIN_DIR
    from teleopit_envs.paths import ASSETS_DIR

    assert resolve_clip_file("assets:motions/builtin/squat.npz", None) == ASSETS_DIR / "motions/builtin/squat.npz"
    assert resolve_clip_file("motions/x.csv", tmp_path) == tmp_path / "motions/x.csv"
    with pytest.raises(Exception, match="TELEOPIT_DATA"):
        resolve_clip_file("motions/x.csv", None)
    spec = tmp_path / "spec.toml"
    spec.write_text('[splits.train]\nclips = [{ file = "assets:motions/builtin/squat.npz", range = [0.0, 0.5] }]\n')
    (clip,) = load_split("train", spec=spec, root=tmp_path)
    full = np.load(BUILTIN_DIR / "squat.npz")
    n = full["joint_pos"].shape[0]
    np.testing.assert_allclose(clip.joint_pos, full["joint_pos"][: int(round(0.5 * n))])
