"""The teleop G1's hands (``robots.g1_teleop.build_teleop_spec``): the left wrist carries the left model.

Independent answers: with the same joint vector on both hands and the (mirror-symmetric) default body
pose, pelvis at the origin, every left keypoint site lies at its right twin reflected through the
robot's sagittal plane (``y -> -y`` in the pelvis frame). The G1 itself is not exactly symmetric: its
left shoulder sits 10 µm further out than the right (``g1_mjlab.xml``; every other left/right pair of
bodies mirrors exactly), so the reflection is checked up to that shoulder's own offset, a translation
measured from the G1's bodies, not from the hands. The right model on both wrists (the build before
this one, and the fallback when a mirror cannot be built) misses the reflection by centimetres. The
joint and actuator layout is the right model's on both wrists; the stand-in (no model files) mirrors too.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from teleopit_envs.hands.config import HandConfigError
from teleopit_envs.hands.model import load_hand
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots import g1_teleop
from teleopit_envs.robots.g1_model import G1Indices
from teleopit_envs.robots.g1_teleop import HAND_SIDES, NECK_JOINTS, build_teleop_spec

HAND = "linkerhand_l6_right"
M = np.array([1.0, -1.0, 1.0])


@pytest.fixture(scope="module")
def right(data_root):
    return load_hand(HAND)


def _posed(spec: mujoco.MjSpec, right, q_active: np.ndarray) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The default body pose, pelvis at the origin, ``q_active`` on both hands (passive joints by the coupling)."""
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qpos[:7] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    d.qpos[G1Indices.from_model(m).qpos_adr] = g1.default_joint_pos()
    full = right.coupling.expand(q_active)
    for j in range(right.model.njnt):
        for side in HAND_SIDES:
            d.qpos[m.jnt_qposadr[m.joint(f"{side}_hand_{right.model.joint(j).name}").id]] = full[right.model.jnt_qposadr[j]]
    mujoco.mj_kinematics(m, d)
    return m, d


def _reflection_residual(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """Per left keypoint site: its position minus the right twin's reflected, less the G1's shoulder offset."""
    offset = d.xpos[m.body("left_shoulder_pitch_link").id] - M * d.xpos[m.body("right_shoulder_pitch_link").id]
    assert np.abs(offset).max() < 2e-5  # the G1's own asymmetry (10 µm in y)
    sites = [m.site(i).name for i in range(m.nsite) if m.site(i).name.startswith("left_hand_kp_")]
    assert len(sites) >= 16
    left = np.array([d.site_xpos[m.site(s).id] for s in sites])
    right = np.array([d.site_xpos[m.site(s.replace("left_", "right_", 1)).id] for s in sites])
    return left - M * right - offset


@pytest.mark.parametrize("seed", [0, 1])
def test_left_hand_is_the_right_one_mirrored_through_the_sagittal_plane(right, seed):
    spec, layout = build_teleop_spec(HAND)
    assert layout is not None and layout.left_mirrored
    q = np.random.default_rng(seed).uniform(right.coupling.lower, right.coupling.upper)
    m, d = _posed(spec, right, q)
    assert np.abs(_reflection_residual(m, d)).max() < 1e-6


def test_joint_layout_and_actuators_are_unchanged(right):
    spec, layout = build_teleop_spec(HAND)
    m = spec.compile()
    joints = [m.joint(i).name for i in range(m.njnt)]
    names = [right.model.joint(j).name for j in range(right.model.njnt)]
    for side in HAND_SIDES:
        assert [n.removeprefix(f"{side}_hand_") for n in joints if n.startswith(f"{side}_hand_")] == names
        for n in names:
            assert tuple(m.jnt_range[m.joint(f"{side}_hand_{n}").id]) == tuple(right.model.jnt_range[right.model.joint(n).id])
    hand_acts = [f"{side}_hand_{j}" for side in HAND_SIDES for j in layout.joints]
    assert layout.joints == tuple(right.coupling.names) and len(layout.joints) == 6
    acts = [m.actuator(i).name for i in range(m.nu)]
    assert m.nu == 43 == g1.NUM_JOINTS + 12 + 2  # 29 body + 2 x 6 hand + 2 neck
    assert acts[g1.NUM_JOINTS :] == hand_acts + list(NECK_JOINTS)
    assert m.nq == 60 and m.neq == right.model.neq * 2


def test_unmirrorable_hand_puts_the_right_model_on_the_left_wrist_with_a_warning(right, monkeypatch):
    def refuse(cfg, model_dir=None):
        raise HandConfigError(f"{cfg.name}: mirroring a spec with frame elements is not supported")

    monkeypatch.setattr(g1_teleop, "mirrored_hand_spec", refuse)
    with pytest.warns(UserWarning, match="no mirror image for the left wrist .*frame elements.*carries the right model"):
        spec, layout = build_teleop_spec(HAND)
    assert layout is not None and not layout.left_mirrored and not layout.stand_in
    q = np.random.default_rng(2).uniform(right.coupling.lower, right.coupling.upper)
    m, d = _posed(spec, right, q)
    assert m.nu == 43
    assert np.abs(_reflection_residual(m, d)).max() > 0.01  # the old build's relation: not a mirror image
    # the same model on both wrists: each hand's sites in its own palm frame agree
    local = {}
    for side in HAND_SIDES:
        palm = m.site(f"{side}_palm").id
        rot, origin = d.site_xmat[palm].reshape(3, 3), d.site_xpos[palm]
        ids = [i for i in range(m.nsite) if m.site(i).name.startswith(f"{side}_hand_kp_")]
        local[side] = (d.site_xpos[ids] - origin) @ rot
    np.testing.assert_allclose(local["left"], local["right"], atol=1e-9)


def test_stand_in_hands_keep_the_layout_and_mirror_on_the_left(data_root, monkeypatch):
    def missing(name, model_dir=None, meshes=False):
        raise FileNotFoundError(f"{name}: model files absent")

    monkeypatch.setattr(g1_teleop, "load_hand", missing)
    with pytest.warns(UserWarning, match="attaching a stand-in"):
        spec, layout = build_teleop_spec(HAND)
    assert layout is not None and layout.stand_in and layout.left_mirrored
    m = spec.compile()
    assert m.nu == 43
    d = mujoco.MjData(m)
    d.qpos[:7] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    d.qpos[G1Indices.from_model(m).qpos_adr] = g1.default_joint_pos()
    for j, name in enumerate(layout.joints):  # the same joint vector on both stand-ins
        for side in HAND_SIDES:
            d.qpos[m.jnt_qposadr[m.joint(f"{side}_hand_{name}").id]] = 0.3 + 0.2 * j
    mujoco.mj_kinematics(m, d)
    offset = d.xpos[m.body("left_shoulder_pitch_link").id] - M * d.xpos[m.body("right_shoulder_pitch_link").id]
    for name in layout.joints:  # each finger's tip (the capsule's far end) reflected
        tips = {}
        for side in HAND_SIDES:
            b = m.body(f"{side}_hand_{name}_link").id
            tips[side] = d.xpos[b] + d.xmat[b].reshape(3, 3) @ [0.0, 0.0, 0.04]
        np.testing.assert_allclose(tips["left"], M * tips["right"] + offset, atol=1e-9)
