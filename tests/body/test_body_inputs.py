"""PICO (Unity) conversion, mapping configs, CLI and benchmark plumbing."""

from __future__ import annotations

import json

import numpy as np
import pytest
from body_skeletons import xsens_walk_bvh

from teleopit_envs.body.errors import BodyInputError
from teleopit_envs.body.mapping import available_mappings, load_mapping, parse_mapping
from teleopit_envs.body.pico import pico_body_to_frame, smpl_rest_frame
from teleopit_envs.math import quat as qm


def _unity_body(n=24):
    from teleopit_teleop.skeleton import BODY_INDEX

    pose = np.zeros((n, 7))
    pose[:, 6] = 1.0  # identity x, y, z, w
    # operator facing Unity -Z, Y up; Unity's left is -X
    pose[BODY_INDEX["pelvis"], :3] = (0.0, 0.95, 0.0)
    pose[BODY_INDEX["head"], :3] = (0.0, 1.65, 0.0)
    pose[BODY_INDEX["left_hip"], :3] = (-0.1, 0.9, 0.0)
    pose[BODY_INDEX["right_hip"], :3] = (0.1, 0.9, 0.0)
    pose[BODY_INDEX["left_foot"], :3] = (-0.1, 0.05, -0.15)  # toes forward (-Z)
    return pose


def test_unity_frame_becomes_z_up_and_right_handed():
    from teleopit_teleop.skeleton import BODY_INDEX as I

    f = pico_body_to_frame(1.5, _unity_body())
    p = f.joint_pos_w
    assert p[I["head"], 2] > p[I["pelvis"], 2] + 0.5  # head above pelvis, z up
    forward = p[I["left_foot"]] - p[I["left_hip"]]
    forward[2] = 0.0
    forward /= np.linalg.norm(forward)
    left = p[I["left_hip"]] - p[I["right_hip"]]
    left /= np.linalg.norm(left)
    # right-handed: up x forward = left
    np.testing.assert_allclose(np.cross([0, 0, 1], forward), left, atol=1e-9)
    np.testing.assert_allclose(forward, [0, 1, 0], atol=1e-9)  # Unity -Z is +Y


def test_unity_rotation_maps_consistently_with_positions():
    from teleopit_teleop.frames import UNITY_TO_ZUP

    rng = np.random.default_rng(1)
    pose = _unity_body()
    q_xyzw = rng.normal(size=4)
    q_xyzw /= np.linalg.norm(q_xyzw)
    pose[3, 3:] = q_xyzw
    pose[4, 3:] = 0.0  # untracked
    f = pico_body_to_frame(0.0, pose)
    v_u = rng.normal(size=3)
    q_u = np.concatenate([q_xyzw[3:], q_xyzw[:3]])
    # Unity rotations are the same matrices in Unity coordinates: M (R v) = R' (M v)
    np.testing.assert_allclose(UNITY_TO_ZUP @ qm.apply(q_u, v_u), qm.apply(f.joint_quat_w[3], UNITY_TO_ZUP @ v_u), atol=1e-9)
    assert not f.joint_valid[4] and f.joint_valid[3]


def test_pico_body_retargets_upright_facing_plus_y():
    from teleopit_envs.body.retargeter import BodyRetargeter

    pose = _unity_body()
    rt = BodyRetargeter(load_mapping("pico_smpl"), 1.7, smpl_rest_frame())
    ref = rt.step(pico_body_to_frame(0.0, pose))
    x_axis = qm.apply(ref.root_quat_w, np.array([1.0, 0, 0]))
    assert x_axis[1] > 0.95  # identity SMPL pose faces +Y
    with pytest.raises(BodyInputError, match=r"expected \(24, 7\)"):
        pico_body_to_frame(0.0, pose[:10])


def test_shipped_mappings_load():
    assert {"xsens", "lafan1", "pico_smpl", "g1_keypoints"} <= set(available_mappings())
    for name in available_mappings():
        assert load_mapping(name).root


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"task": [{"robot": "pelvis", "human": "Hips", "weight": 1}]}, r"unknown keys \['weight'\]"),
        (
            {"task": [{"robot": "pelvis", "human": "Hips"}, {"robot": "torso_link", "human": "C", "parent": "nope"}]},
            "parent='nope'",
        ),
        ({"task": [{"robot": "pelvis", "human": "Hips", "rot_offset_wxyz": [2, 0, 0, 0]}]}, "unit quaternion"),
        ({"calibration": "magic", "task": [{"robot": "pelvis", "human": "Hips"}]}, "calibration='magic'"),
        ({}, r"at least one \[\[task\]\]"),
    ],
)
def test_bad_mapping_fields_are_named(data, match):
    with pytest.raises(BodyInputError, match=match):
        parse_mapping(data, "bad.toml", "bad")


def test_skeleton_missing_a_mapped_joint_is_refused():
    with pytest.raises(BodyInputError, match=r"reads joints \['Chest4'\]"):
        load_mapping("xsens").check_joints(tuple(n for n in load_mapping("xsens").human_joints() if n != "Chest4"), "x.bvh")


def test_cli_writes_a_clip_at_the_requested_rate(tmp_path, capsys):
    from teleopit_envs.body.cli import retarget_main
    from teleopit_envs.motion.clip import load_clip

    bvh = tmp_path / "walk.bvh"
    bvh.write_text(xsens_walk_bvh(seconds=1.0))
    out = tmp_path / "walk.npz"
    assert retarget_main([str(bvh), "--out", str(out), "--fps", "50", "--json"]) == 0
    clip = load_clip(out)
    assert clip.fps == 50.0 and clip.num_frames == 51
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["joint_limit_violations"] == 0 and report["frames"] == 51
    assert retarget_main([str(tmp_path / "missing.bvh"), "--out", str(out)]) == 2
    assert "missing.bvh" in capsys.readouterr().err


def test_bench_reports_frames_per_s_per_budget(data_root, capsys):
    from teleopit_envs.body.cli import bench_main

    assert bench_main(["--json", "--budgets", "1,2", "--frames", "60"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["frames_per_s"] > 0 and [r["budget"] for r in result["runs"]] == [1, 2]
