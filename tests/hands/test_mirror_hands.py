"""Left hands mirrored from a right model's MjSpec (``hands.mirror``), against mirrored keypoints.

Checks: the mirrored model's world keypoints are the right's reflected through ``diag(1, -1, 1)``
and its canonical keypoints the right's with z negated, at random joint angles; the mirrored
Shadow / Dex3 equal the vendors' own left models (separate files, their joint conventions from
``test_left_hands``); a left human hand through the mirrored model gives the right model's joint
angles on the right hand; a mirrored left hand closes a left human pinch.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from teleopit_envs.hands.keypoints import TIP_INDEX, mirror_left_to_right, to_wrist_frame
from teleopit_envs.hands.kinematics import HandKinematics
from teleopit_envs.hands.mirror import mirror_quat, mirrored_config
from teleopit_envs.hands.retargeter import SlsqpRetargeter
from teleopit_envs.hands.synthetic import hand_pose, pinch_pose

PAPER = ["unitree_dex5_right", "inspire_dfq_right", "linkerhand_l20_right", "linkerhand_l6_right",
         "oymotion_rohand_right", "sharpa_wave_right"]  # fmt: skip
REFLECT = np.diag([1.0, -1.0, 1.0])
MIRROR_Z = np.diag([1.0, 1.0, -1.0])


def test_mirror_quat_is_the_conjugated_rotation():
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_rotvec([0.3, -0.7, 1.1])
    w, x, y, z = mirror_quat(np.roll(rot.as_quat(), 1))
    np.testing.assert_allclose(Rotation.from_quat([x, y, z, w]).as_matrix(), REFLECT @ rot.as_matrix() @ REFLECT, atol=1e-12)


def test_mirrored_config(data_root):
    from teleopit_envs.hands.config import HandConfigError, load_hand_config

    right = load_hand_config("unitree_dex3_right")
    left = mirrored_config(right)
    assert left.name == "unitree_dex3_left" and left.side == "left" and left.points == right.points
    w, x, y, z = right.base_rotation
    assert left.base_rotation == (w, -x, -y, z)
    with pytest.raises(HandConfigError, match="needs a right hand"):
        mirrored_config(left)


@pytest.mark.parametrize("name", PAPER)
def test_mirrored_hand_is_the_mirror_image(data_root, name):
    from teleopit_envs.hands.mirror import load_mirrored_hand
    from teleopit_envs.hands.model import load_hand

    right, left = load_hand(name), load_mirrored_hand(name)
    assert left.config.side == "left" and left.name == name.replace("_right", "_left")
    kr, kl = HandKinematics(right), HandKinematics(left)
    assert kl.coupling.names == kr.coupling.names
    np.testing.assert_array_equal(kl.coupling.lower, kr.coupling.lower)
    np.testing.assert_array_equal(kl.coupling.upper, kr.coupling.upper)
    assert len(kl.coupling.passive) == len(kr.coupling.passive)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = kr.coupling.lower + rng.random(kr.n) * (kr.coupling.upper - kr.coupling.lower)
        np.testing.assert_allclose(kl._world_points(q), kr._world_points(q) @ REFLECT, atol=1e-12)
        pr, pl = kr.points(q), kl.points(q)
        ok = np.isfinite(pr[:, 0])
        np.testing.assert_allclose(pl[ok], pr[ok] @ MIRROR_Z, atol=1e-12)


RENAME = {"shadow_hand": lambda n: re.sub(r"^rh_", "lh_", n), "unitree_dex3": lambda n: n.replace("right_", "left_")}
FLIPPED = {
    "shadow_hand": set(),
    "unitree_dex3": {f"right_hand_{j}_joint" for j in ("thumb_1", "thumb_2", "index_0", "index_1", "middle_0", "middle_1")},
}


@pytest.mark.parametrize("base", sorted(FLIPPED))
def test_mirrored_hand_equals_the_vendors_left_model(data_root, base):
    """An independent answer: the vendor's own left file (its joint conventions as test_left_hands finds them)."""
    from teleopit_envs.hands.mirror import load_mirrored_hand
    from teleopit_envs.hands.model import load_hand

    km, kv = HandKinematics(load_mirrored_hand(f"{base}_right")), HandKinematics(load_hand(f"{base}_left"))
    ren = RENAME[base]
    perm = np.array([kv.coupling.names.index(ren(n)) for n in km.coupling.names])
    sign = np.array([-1.0 if n in FLIPPED[base] else 1.0 for n in km.coupling.names])
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = km.coupling.lower + rng.random(km.n) * (km.coupling.upper - km.coupling.lower)
        qv = np.zeros(kv.n)
        qv[perm] = sign * q
        pm, pv = km.points(q), kv.points(qv)
        ok = np.isfinite(pm[:, 0])
        np.testing.assert_allclose(pm[ok], pv[ok], atol=1e-6)  # metres


@pytest.mark.parametrize("name", ["linkerhand_l6_right", "linkerhand_l20_right"])
def test_left_human_through_the_mirrored_hand_gives_the_right_joint_angles(data_root, name):
    from teleopit_envs.hands.mirror import load_mirrored_hand
    from teleopit_envs.hands.model import load_hand

    rr, rl = SlsqpRetargeter(load_hand(name)), SlsqpRetargeter(load_mirrored_hand(name))
    for pose in (hand_pose(0.4, 0.3), pinch_pose(), hand_pose(0.9, 0.6)):
        q_r = rr.retarget(to_wrist_frame(pose)).q
        q_l = rl.retarget(to_wrist_frame(mirror_left_to_right(pose))).q  # a left human hand
        np.testing.assert_allclose(q_l, q_r, atol=1e-6)


def test_mirrored_left_l6_closes_a_left_pinch(data_root):
    from teleopit_envs.hands.mirror import load_mirrored_hand

    r = SlsqpRetargeter(load_mirrored_hand("linkerhand_l6_right"))
    kp = to_wrist_frame(mirror_left_to_right(pinch_pose()))
    for _ in range(8):
        res = r.retarget(kp)
    p = r.kin.points(res.q)
    assert np.linalg.norm(p[TIP_INDEX["thumb"]] - p[TIP_INDEX["index"]]) < 0.02


def test_bench_runs_a_mirrored_left_hand_on_a_left_recording(data_root, tmp_path):
    """`--hands linkerhand_l6_left` (no config: the right mirrored) on the recording mirrored into a
    left hand gives the right hand's numbers on the original."""
    import json

    from teleopit_envs.hands.cli import bench_hands_main
    from teleopit_envs.hands.recordings import load_recording

    rec = load_recording(data_root / "hand_recordings" / "human_joint_right.pkl")
    np.savez(tmp_path / "left.npz", keypoints=mirror_left_to_right(rec.keypoints[:12]))
    common = ["--methods", "ours", "--no-plots", "--warmup", "0"]
    assert bench_hands_main(["--hands", "linkerhand_l6_left", "--recording", str(tmp_path / "left.npz"),
                             "--out", str(tmp_path / "l"), *common]) == 0  # fmt: skip
    assert bench_hands_main(["--hands", "linkerhand_l6_right", "--max-frames", "12", "--out", str(tmp_path / "r"), *common]) == 0
    left = json.loads((tmp_path / "l" / "results.json").read_text())["hands"]["linkerhand_l6_left"]["ours"]
    right = json.loads((tmp_path / "r" / "results.json").read_text())["hands"]["linkerhand_l6_right"]["ours"]
    for key in ("e_dir_deg", "e_key", "e_dist_mm", "e_frame_deg"):
        assert left[key] == pytest.approx(right[key], abs=1e-6)
