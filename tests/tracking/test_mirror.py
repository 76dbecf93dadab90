"""The left-right mirror maps (``teleopit_envs.tracking.mirror``), checked against answers they do not compute:

* the compiled G1 model (joint axes, body frames, limits) and MuJoCo forward kinematics of a hand-built
  asymmetric pose (each left link lands where the right one was, reflected);
* the env itself: the observation of a mirrored state (mirrored qpos / qvel / action and a mirrored reference
  clip) equals the mirror map applied to the original observation, term by term.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from teleopit_envs.math import quat as qm
from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.motion.mirror import mirror_clip
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots.g1_model import G1Indices, build_kinematic_model
from teleopit_envs.tracking import mirror as mm
from teleopit_envs.tracking import observations as ot
from teleopit_envs.tracking.state import ReferenceFrame, RobotState

S = np.diag([1.0, -1.0, 1.0])
ARM_BODY_PREFIXES = ("left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist")
#: g1_mjlab.xml: left_shoulder_pitch_link at y = +0.10022, right at y = -0.10021 (the one positional asymmetry).
SHOULDER_ASYMMETRY_M = 1.0e-5


@pytest.fixture(scope="module")
def kin():
    model = build_kinematic_model()
    return model, G1Indices.from_model(model)


def _symmetrised(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy whose right shoulder sits exactly at the mirror of the left one (removes the 10 um XML offset)."""
    import copy

    m = copy.deepcopy(model)
    left, right = m.body("left_shoulder_pitch_link").id, m.body("right_shoulder_pitch_link").id
    m.body_pos[right] = S @ m.body_pos[left]
    return m


# ------------------------------------------------------------------------------------------------ the model itself
def test_joint_axes_and_frames_match_the_model(kin):
    """Each joint's axis is the one the sign rule assumes, and partner bodies' frames are mirror images."""
    model, _ = kin
    for i, name in enumerate(g1.JOINT_NAMES):
        j = model.joint(name).id
        axis = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[mm.JOINT_AXES[name]]
        np.testing.assert_allclose(model.jnt_axis[j], axis, atol=1e-12, err_msg=name)
        a = model.jnt_axis[j]
        assert mm.JOINT_SIGN[i] == pytest.approx(-(a @ S @ a)), name
        body = model.jnt_bodyid[j]
        partner = model.body(mm.partner_name(model.body(body).name)).id
        assert model.jnt_bodyid[model.joint(mm.partner_name(name)).id] == partner, name
        tol = 2 * SHOULDER_ASYMMETRY_M if "shoulder_pitch" in name else 1e-12
        np.testing.assert_allclose(S @ model.body_pos[body], model.body_pos[partner], atol=tol, err_msg=name)
        q, qp = mm.mirror_quat(model.body_quat[body]), model.body_quat[partner]
        assert min(np.abs(q - qp).max(), np.abs(q + qp).max()) < 1e-12, name
    # the named joints: waist yaw / roll flip, waist pitch keeps; wrists roll / yaw flip, pitch keeps.
    sign = dict(zip(g1.JOINT_NAMES, mm.JOINT_SIGN))
    assert (sign["waist_yaw_joint"], sign["waist_roll_joint"], sign["waist_pitch_joint"]) == (-1, -1, 1)
    for side in ("left", "right"):
        assert [sign[f"{side}_wrist_{k}_joint"] for k in ("roll", "pitch", "yaw")] == [-1, 1, -1]
        assert [sign[f"{side}_{k}_joint"] for k in ("knee", "elbow", "hip_pitch", "hip_roll", "hip_yaw")] == [1, 1, 1, -1, -1]


def test_joint_limits_map_into_each_other(kin):
    _, idx = kin
    limits = idx.joint_range
    np.testing.assert_allclose(mm.mirror_joint_limits(limits), limits, atol=1e-6)
    # the G1's per-joint ranges are asymmetric about 0 (hip roll, shoulder roll, knee, ...), but mirror-consistent
    assert np.abs(limits[:, 0] + limits[:, 1]).max() > 1.0


def test_default_pose_scales_and_gains_are_symmetric():
    """Actions are offsets from the default pose times a per-joint scale: the action map is the joint map."""
    np.testing.assert_array_equal(mm.mirror_joint_pos(g1.default_joint_pos()), g1.default_joint_pos())
    for arr in (g1.action_scale_array(), g1.kp_array(), g1.kd_array(), g1.effort_limit_array()):
        np.testing.assert_array_equal(arr[mm.JOINT_PERM], arr)
    rng = np.random.default_rng(0)
    a = rng.normal(size=(5, 29)) * 3
    d, s = g1.default_joint_pos(), g1.action_scale_array()
    target = g1.action_to_target(a, d, s)
    np.testing.assert_allclose(g1.action_to_target(mm.mirror_action(a), d, s), mm.mirror_joint_pos(target), atol=1e-12)


def test_noise_randomisation_and_reward_constants_are_mirror_invariant():
    """What eval mode switches off is itself symmetric, so mirrored training samples stay in distribution:
    per-channel noise widths, the randomisation and reset ranges (symmetric about 0 in y, roll and yaw), the
    randomised bodies, and the wrist palm points of the reward."""
    from teleopit_envs.tracking.config import G1TrackCfg

    cfg = G1TrackCfg()
    width = ot.noise_scale(cfg.noise)
    np.testing.assert_array_equal(width[mm.POLICY_MIRROR.perm], width)  # noise ~ U(-w, w): sign flips keep it
    r = cfg.randomization
    assert {mm.partner_name(b) for b in r.pseudo_inertia_bodies} == set(r.pseudo_inertia_bodies)
    for rng_ in (
        r.torso_com_offset,
        r.push_lin_vel,
        r.push_ang_vel,
        cfg.reset.root_pos,
        cfg.reset.root_rpy,
        cfg.reset.root_lin_vel,
        cfg.reset.root_ang_vel,
    ):
        assert len(rng_) == 3  # half-widths of ranges symmetric about 0: invariant under any sign flip
    left, right = np.array(g1.PALM_POINT_OFFSETS)
    np.testing.assert_array_equal(left @ S, right)
    assert [mm.partner_name(b) for b in g1.FEET_BODIES] == list(g1.FEET_BODIES[::-1])
    assert [mm.partner_name(b) for b in g1.HAND_BODIES] == list(g1.HAND_BODIES[::-1])


# ------------------------------------------------------------------------------------------------ forward kinematics
def _asymmetric_pose() -> np.ndarray:
    """Left arm raised (forward and out), right knee bent, waist yawed and rolled, a few wrist / hip angles."""
    q = g1.default_joint_pos().copy()
    set_ = {
        "left_shoulder_pitch_joint": -1.4,
        "left_shoulder_roll_joint": 0.7,
        "left_shoulder_yaw_joint": 0.4,
        "left_elbow_joint": 0.2,
        "left_wrist_roll_joint": 0.6,
        "left_wrist_yaw_joint": -0.5,
        "right_hip_pitch_joint": -0.9,
        "right_knee_joint": 1.6,
        "right_ankle_pitch_joint": -0.5,
        "right_hip_roll_joint": -0.25,
        "right_hip_yaw_joint": 0.3,
        "left_ankle_roll_joint": 0.15,
        "waist_yaw_joint": 0.5,
        "waist_roll_joint": 0.2,
        "waist_pitch_joint": 0.15,
        "right_wrist_pitch_joint": 0.7,
    }
    for name, v in set_.items():
        q[g1.JOINT_NAMES.index(name)] = v
    return q


def _fk(model, idx, root_pos, root_quat, joints):
    data = mujoco.MjData(model)
    data.qpos[:3], data.qpos[3:7], data.qpos[idx.qpos_adr] = root_pos, root_quat, joints
    mujoco.mj_kinematics(model, data)
    return data.xpos.copy(), data.xmat.reshape(-1, 3, 3).copy()


def _body_partners(model) -> np.ndarray:
    return np.array([model.body(mm.partner_name(model.body(b).name)).id for b in range(model.nbody)])


@pytest.mark.parametrize("symmetrised", [False, True])
def test_fk_of_mirrored_pose_reflects_every_link(kin, symmetrised):
    """Pelvis at the origin, identity orientation: FK(mirror(q)) puts each link at S x of its partner, oriented S R S."""
    model, idx = kin
    model = _symmetrised(model) if symmetrised else model
    q = _asymmetric_pose()
    assert np.abs(mm.mirror_joint_pos(q) - q).max() > 0.5  # the pose is far from symmetric
    x, r = _fk(model, idx, np.zeros(3), np.array([1.0, 0, 0, 0]), q)
    xm, rm = _fk(model, idx, np.zeros(3), np.array([1.0, 0, 0, 0]), mm.mirror_joint_pos(q))
    partner = _body_partners(model)
    names = [model.body(b).name for b in range(model.nbody)]
    arm = np.array([n.startswith(ARM_BODY_PREFIXES) for n in names])
    pos_err = np.abs(xm[partner] - x @ S).max(axis=1)
    rot_err = np.abs(rm[partner] - S @ r @ S).max(axis=(1, 2))
    # without the map (partners only, no signs) the answer is far off: the test can tell
    xw, _ = _fk(model, idx, np.zeros(3), np.array([1.0, 0, 0, 0]), q[mm.JOINT_PERM])
    assert np.abs(xw[partner] - x @ S).max() > 0.1
    assert rot_err.max() < 1e-9, dict(zip(names, rot_err))
    assert pos_err[~arm].max() < 1e-9, dict(zip(names, pos_err))
    arm_tol = 1e-9 if symmetrised else SHOULDER_ASYMMETRY_M + 1e-9
    assert pos_err[arm].max() < arm_tol, dict(zip(names, pos_err))
    if not symmetrised:
        assert pos_err[arm].max() > 0.5 * SHOULDER_ASYMMETRY_M  # the XML's 10 um shoulder offset, and nothing more


def test_fk_of_mirrored_world_state(kin):
    """A general root pose: FK(mirror_qpos(qpos)) is the world reflection of FK(qpos) (symmetrised model)."""
    model, idx = kin
    model = _symmetrised(model)
    rng = np.random.default_rng(3)
    partner = _body_partners(model)
    for _ in range(5):
        qpos = np.zeros(mm.NQ)
        qpos[:3] = rng.normal(size=3)
        qpos[3:7] = qm.normalize(rng.normal(size=4))
        qpos[7:] = rng.uniform(idx.joint_range[:, 0], idx.joint_range[:, 1])
        assert np.array_equal(idx.qpos_adr, np.arange(7, mm.NQ))
        x, r = _fk(model, idx, qpos[:3], qpos[3:7], qpos[7:])
        qm_ = mm.mirror_qpos(qpos)
        xm, rm = _fk(model, idx, qm_[:3], qm_[3:7], qm_[7:])
        np.testing.assert_allclose(xm[partner], x @ S, atol=1e-9)
        np.testing.assert_allclose(rm[partner], S @ r @ S, atol=1e-9)


# ------------------------------------------------------------------------------------------------ algebra
@pytest.mark.parametrize(
    "m",
    [mm.JOINT_MIRROR, mm.ACTION_MIRROR, mm.POLICY_MIRROR, mm.CRITIC_MIRROR, mm.QPOS_MIRROR, mm.QVEL_MIRROR],
    ids=lambda m: m.name,
)
def test_maps_are_involutions(m):
    assert m.is_involution()
    rng = np.random.default_rng(0)
    x = rng.normal(size=(3, 4, m.dim)).astype(np.float32)
    y = m(x)
    assert y.shape == x.shape and y.dtype == np.float32
    np.testing.assert_array_equal(m(y), x)
    mat = m.matrix()
    np.testing.assert_array_equal(mat, mat.T)
    np.testing.assert_array_equal(mat @ mat, np.eye(m.dim))
    np.testing.assert_allclose(x @ mat.T, y, atol=1e-6)


def test_dims_and_history_per_frame():
    assert mm.POLICY_MIRROR.dim == ot.POLICY_DIM == 167 and mm.CRITIC_MIRROR.dim == ot.CRITIC_DIM == 299
    rng = np.random.default_rng(1)
    hist = rng.normal(size=(2, 10, 167))
    out = mm.mirror_policy_history(hist)
    for k in range(10):
        np.testing.assert_array_equal(out[:, k], mm.mirror_policy_obs(hist[:, k]))
    obs = {
        "policy": hist[:, -1],
        "critic": rng.normal(size=(2, 299)),
        "policy_history": hist,
        "critic_history": rng.normal(size=(2, 10, 299)),
    }
    back = mm.mirror_obs_dict(mm.mirror_obs_dict(obs))
    for k, v in obs.items():
        np.testing.assert_array_equal(back[k], v)
    with pytest.raises(KeyError):
        mm.mirror_obs_dict({"unknown": hist})


def test_torch_matches_numpy():
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(2)
    for m, d in ((mm.mirror_policy_obs, 167), (mm.mirror_critic_obs, 299), (mm.mirror_action, 29)):
        x = rng.normal(size=(4, 10, d)).astype(np.float32)
        t = m(torch.from_numpy(x))
        assert isinstance(t, torch.Tensor) and t.dtype == torch.float32 and t.shape == x.shape
        np.testing.assert_array_equal(t.numpy(), m(x))
    t = torch.randn(5, 4, dtype=torch.float64)
    assert mm.mirror_quat(t).dtype == torch.float64
    np.testing.assert_array_equal(mm.mirror_quat(t).numpy(), mm.mirror_quat(t.numpy()))


def test_every_term_has_a_rule():
    for terms in (ot.POLICY_TERMS, ot.CRITIC_TERMS):
        assert {t[0] for t in terms} <= set(mm.TERM_KINDS)


def _random_state(rng, n=6):
    b = len(g1.TRACKED_BODIES)
    quat = lambda *s: qm.normalize(rng.normal(size=(*s, 4)))
    robot = RobotState(
        joint_pos=rng.normal(size=(n, 29)),
        joint_vel=rng.normal(size=(n, 29)),
        body_pos_w=rng.normal(size=(n, b, 3)),
        body_quat_w=quat(n, b),
        body_lin_vel_w=rng.normal(size=(n, b, 3)),
        body_ang_vel_w=rng.normal(size=(n, b, 3)),
        base_lin_vel_b=rng.normal(size=(n, 3)),
        base_ang_vel_b=rng.normal(size=(n, 3)),
        pelvis_quat_w=quat(n),
        last_action=rng.normal(size=(n, 29)),
        default_joint_pos=g1.default_joint_pos() + rng.uniform(-0.01, 0.01, (n, 29)),
    )
    ref = ReferenceFrame(
        rng.normal(size=(n, 29)),
        rng.normal(size=(n, 29)),
        rng.normal(size=(n, b, 3)),
        quat(n, b),
        rng.normal(size=(n, b, 3)),
        rng.normal(size=(n, b, 3)),
    )
    return robot, ref


def test_observation_terms_of_a_reflected_state():
    """Random (non-physical) states, randomised default pose included: obs(reflect(state)) == mirror(obs(state))."""
    robot, ref = _random_state(np.random.default_rng(4))
    mr, mf = mm.mirror_robot_state(robot), mm.mirror_reference_frame(ref)
    for terms, m in ((ot.POLICY_TERMS, mm.POLICY_MIRROR), (ot.CRITIC_TERMS, mm.CRITIC_MIRROR)):
        got = ot.compute(terms, mr, mf)
        want = m(ot.compute(terms, robot, ref))
        for name, sl in ot.term_slices(terms).items():
            np.testing.assert_allclose(got[:, sl], want[:, sl], atol=2e-6, err_msg=name)


# ------------------------------------------------------------------------------------------------ clips and the env
def _asymmetric_clip(seconds: float = 1.2, fps: float = 50.0) -> MotionClip:
    """A hand-built clip that drifts sideways while turning, rolls a little, and moves every joint differently."""
    rng = np.random.default_rng(7)
    t = np.arange(int(seconds * fps) + 1) / fps
    root = np.stack([0.4 * t, 0.15 * t + 0.03 * np.sin(3 * t), 0.76 + 0.02 * np.sin(5 * t)], -1)
    quat = qm.from_euler_xyz(0.06 * np.sin(4 * t) + 0.03, 0.05 + 0.04 * np.cos(3 * t), 0.3 + 0.8 * t)
    lo, hi = G1Indices.from_model(build_kinematic_model()).joint_range.T
    amp, freq, phase = rng.uniform(0.1, 0.35, 29), rng.uniform(0.5, 2.0, 29), rng.uniform(0, 2 * np.pi, 29)
    q = g1.default_joint_pos() + amp * np.sin(2 * np.pi * freq * t[:, None] + phase) + rng.uniform(-0.2, 0.2, 29)
    q = np.clip(q, lo + 0.05, hi - 0.05)
    return MotionClip("asym", fps, root, quat, q, source="test")


def test_mirror_clip_round_trip_and_reference():
    from teleopit_envs.motion.fk import build_reference

    clip = _asymmetric_clip()
    m = mirror_clip(clip)
    assert m.name == "asym_mirror" and mirror_clip(m).name == "asym"
    back = mirror_clip(m)
    for f in ("root_pos", "root_quat_wxyz", "joint_pos"):
        np.testing.assert_array_equal(getattr(back, f), getattr(clip, f))
    a, b = build_reference(clip, use_cache=False), build_reference(m, use_cache=False)
    # reference bodies up to the torso (everything but the arms) are exact reflections; arms within the XML offset
    arm = np.array([n.startswith(ARM_BODY_PREFIXES) for n in g1.TRACKED_BODIES])
    err = np.abs(b.body_pos_w[:, mm.BODY_PERM] - a.body_pos_w @ S).max(axis=(0, 2))
    assert err[~arm].max() < 1e-9 and err[arm].max() < SHOULDER_ASYMMETRY_M + 1e-9
    np.testing.assert_allclose(qm.to_matrix(b.body_quat_w[:, mm.BODY_PERM]), S @ qm.to_matrix(a.body_quat_w) @ S, atol=1e-9)
    np.testing.assert_allclose(b.body_ang_vel_w[:, mm.BODY_PERM], mm.mirror_axial(a.body_ang_vel_w), atol=1e-7)
    np.testing.assert_allclose(b.root_lin_vel, mm.mirror_vector(a.root_lin_vel), atol=1e-9)
    np.testing.assert_allclose(b.root_ang_vel, mm.mirror_axial(a.root_ang_vel), atol=1e-9)
    np.testing.assert_allclose(b.joint_vel, mm.mirror_joint_vel(a.joint_vel), atol=1e-9)


def _mirrored_pair_core(symmetrised: bool):
    """A 2-env eval core: env 0 tracks the clip, env 1 its mirror."""
    from teleopit_envs.tracking.config import G1TrackCfg
    from teleopit_envs.tracking.core import TrackingCore

    clip = _asymmetric_clip()
    core = TrackingCore(2, G1TrackCfg(eval=True, visual_meshes=False), [clip, mirror_clip(clip)])
    if symmetrised:
        body_pos = core.batch.expand("body_pos")
        left, right = core.model.body("left_shoulder_pitch_link").id, core.model.body("right_shoulder_pitch_link").id
        body_pos[:, right] = body_pos[:, left] @ S
        core.batch.set_const()
    return core


def _put_mirrored_states(core, rng, t: float):
    """Reset both envs at time t, then move env 0 off its reference (robot and reference differ) and env 1 to the mirror."""
    core.reset(np.array([0, 1]), np.array([0, 1]), np.array([t, t]))
    qpos, qvel = core.qpos[0].copy(), core.qvel[0].copy()
    qpos[:3] += rng.normal(size=3) * 0.05
    qpos[3:7] = qm.multiply(qpos[3:7], qm.from_rotvec(rng.normal(size=3) * 0.2))
    lo, hi = core.idx.joint_range.T
    qpos[7:] = np.clip(qpos[7:] + rng.normal(size=29) * 0.2, lo, hi)
    qvel += rng.normal(size=qvel.shape)
    action = rng.normal(size=29)
    core.qpos[0], core.qvel[0], core.action[0] = qpos, qvel, action
    core.qpos[1], core.qvel[1], core.action[1] = mm.mirror_qpos(qpos), mm.mirror_qvel(qvel), mm.mirror_action(action)
    core.batch.forward()
    core._cache = None


@pytest.mark.parametrize("symmetrised", [True, False])
def test_env_observation_of_the_mirrored_state(symmetrised):
    """The env's own observations: obs(mirrored state, mirrored clip) == mirror(obs(state, clip)) for every term.

    On the symmetrised model every slot of both observations agrees to 1e-5. On the stock G1 the only
    difference is the XML's 10 um shoulder offset, seen in the critic's six arm-body positions.
    """
    core = _mirrored_pair_core(symmetrised)
    rng = np.random.default_rng(11)
    arm = np.repeat(np.array([n.startswith(ARM_BODY_PREFIXES) for n in g1.TRACKED_BODIES]), 3)
    worst = {}
    for t in (0.0, 0.37, 0.8, 1.2):
        _put_mirrored_states(core, rng, t)
        obs = core.observations()
        assert np.abs(obs["policy"][0] - obs["policy"][1]).max() > 0.1  # the state is far from symmetric
        for key, terms, m in (("policy", ot.POLICY_TERMS, mm.POLICY_MIRROR), ("critic", ot.CRITIC_TERMS, mm.CRITIC_MIRROR)):
            want, got = m(obs[key][0]), obs[key][1]
            for name, sl in ot.term_slices(terms).items():
                err = np.abs(got[sl] - want[sl])
                if name == "robot_body_pos_b" and not symmetrised:
                    assert err[arm].max() < SHOULDER_ASYMMETRY_M + 5e-6, (t, name, err.max())
                    err = err[~arm]
                worst[(key, name)] = max(worst.get((key, name), 0.0), float(err.max()))
    bad = {k: v for k, v in worst.items() if v > 1e-5}
    assert not bad, bad


def test_gym_env_history_of_the_mirrored_start():
    """Through ``gym.make`` (history wrapper included): the first observation dict of the mirrored clip's start."""
    import gymnasium as gym

    import teleopit_envs  # noqa: F401

    clip = _asymmetric_clip()
    env = gym.make("Teleopit/G1Track-v0", motions=[clip, mirror_clip(clip)], eval=True, visual_meshes=False)
    a, _ = env.reset(seed=0, options={"clip": 0, "time": 0.5})
    b, _ = env.reset(seed=0, options={"clip": 1, "time": 0.5})
    for k, v in mm.mirror_obs_dict(a).items():
        assert b[k].shape == v.shape
        # the critic's arm-body positions carry the XML's 10 um shoulder offset (see the test above)
        tol = 1e-5 if k.startswith("policy") else SHOULDER_ASYMMETRY_M + 5e-6
        np.testing.assert_allclose(b[k], v, atol=tol, err_msg=k)
    env.close()


# ------------------------------------------------------------------------------------------------ closed loop
def _fully_symmetrised(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of ``model`` made exactly mirror-symmetric: each right body / geom / site becomes the mirror of its
    left partner, and the plane bodies' centres of mass move onto the plane with their inertia tensors
    symmetrised ((I + S I S) / 2). Removes every entry of :func:`mirror.model_asymmetries`."""
    import copy

    m = copy.deepcopy(model)
    for b in range(1, m.nbody):
        name = m.body(b).name
        if name.startswith("right_"):
            left = m.body(mm.partner_name(name)).id
            m.body_pos[b], m.body_quat[b] = m.body_pos[left] @ S, mm.mirror_quat(m.body_quat[left])
            m.body_ipos[b], m.body_iquat[b] = m.body_ipos[left] @ S, mm.mirror_quat(m.body_iquat[left])
            m.body_mass[b], m.body_inertia[b] = m.body_mass[left], m.body_inertia[left]
        elif not name.startswith("left_"):
            m.body_ipos[b, 1] = 0.0
            r = qm.to_matrix(m.body_iquat[b])
            tensor = r @ np.diag(m.body_inertia[b]) @ r.T
            w, v = np.linalg.eigh(0.5 * (tensor + S @ tensor @ S))
            v[:, 0] *= np.sign(np.linalg.det(v))
            m.body_iquat[b], m.body_inertia[b] = qm.from_matrix(v), w
    collide = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    for g in collide:
        body = m.body(m.geom_bodyid[g]).name
        if not body.startswith("right_"):
            continue
        left = m.body(mm.partner_name(body)).id
        cands = [h for h in collide if m.geom_bodyid[h] == left and m.geom_type[h] == m.geom_type[g]]
        h = min(cands, key=lambda h: np.abs(m.geom_pos[h] @ S - m.geom_pos[g]).max())
        m.geom_pos[g], m.geom_quat[g], m.geom_size[g] = m.geom_pos[h] @ S, mm.mirror_quat(m.geom_quat[h]), m.geom_size[h]
    for k in range(m.nsite):
        if mm.partner_name(m.site(k).name) == m.site(k).name:
            m.site_pos[k, 1] = 0.0
    return m


_SYM_FIELDS = (
    "body_pos",
    "body_quat",
    "body_ipos",
    "body_iquat",
    "body_mass",
    "body_inertia",
    "geom_pos",
    "geom_quat",
    "geom_size",
    "site_pos",
)


def _symmetrise_core(core) -> None:
    """Run a core's simulations on the fully symmetrised G1 (resets keep it: the core's nominal fields follow)."""
    sym = _fully_symmetrised(core.model)
    for field in _SYM_FIELDS:
        core.batch.expand(field)[:] = getattr(sym, field)
    core._nominal_ipos, core._nominal_mass, core._nominal_inertia = (
        sym.body_ipos.copy(),
        sym.body_mass.copy(),
        sym.body_inertia.copy(),
    )
    core.batch.set_const()


def test_stock_model_asymmetries_are_the_documented_ones(kin):
    model, _ = kin
    found = mm.model_asymmetries(model)
    assert set(found) == {
        "body_pos left_shoulder_pitch_link",
        "body_inertia left_knee_link",
        "body_ipos waist_yaw_link",
        "body_inertia waist_yaw_link",
        "body_ipos waist_roll_link",
        "body_ipos torso_link",
        "body_inertia torso_link",
        "geom left_foot1_collision",
        "site imu_in_torso",
    }, found
    assert found["body_pos left_shoulder_pitch_link"] == pytest.approx(SHOULDER_ASYMMETRY_M, rel=1e-6)
    assert mm.model_asymmetries(_fully_symmetrised(model)) == {}


def _gym_pair(symmetrised: bool):
    import gymnasium as gym

    import teleopit_envs  # noqa: F401

    clip = _asymmetric_clip(1.5)
    envs = [gym.make("Teleopit/G1Track-v0", motions=[clip, mirror_clip(clip)], eval=True, visual_meshes=False) for _ in range(2)]
    if symmetrised:
        for env in envs:
            _symmetrise_core(env.unwrapped.core)
            assert mm.model_asymmetries(env.unwrapped.core.batch.get_model(0)) == {}
    return envs


def test_closed_loop_on_the_symmetrised_g1_stays_mirrored():
    """Physics, contacts, PD actuation, history and rewards: on the exactly symmetric G1, the mirrored clip driven
    by mirrored actions gives the mirrored observation dict (histories included) and the same reward at every step."""
    a_env, b_env = _gym_pair(symmetrised=True)
    rng = np.random.default_rng(21)
    a, _ = a_env.reset(seed=0, options={"clip": 0, "time": 0.1})
    b, _ = b_env.reset(seed=0, options={"clip": 1, "time": 0.1})
    for step in range(50):
        for k, v in mm.mirror_obs_dict(a).items():
            np.testing.assert_allclose(b[k], v, atol=1e-5, err_msg=f"step {step} {k}")
        act = (rng.normal(size=29) * 0.5).astype(np.float32)
        a, ra, ta, _, ia = a_env.step(act)
        b, rb, tb, _, ib = b_env.step(mm.mirror_action(act))
        # the reference's FK runs on the stock kinematic G1: its arm links carry the 10 um shoulder offset, which
        # reaches the body-position rewards at ~1e-7
        assert rb == pytest.approx(ra, abs=1e-6) and ta == tb, step
        assert ia["termination_cause"] == ib["termination_cause"]
        for key in ia:
            if key.startswith("reward_"):
                assert ib[key] == pytest.approx(ia[key], abs=1e-6), (step, key)
    assert np.abs(a["policy"] - b["policy"]).max() > 0.1  # the pair is far from a symmetric motion
    for env in (a_env, b_env):
        env.close()


def test_closed_loop_on_the_stock_g1_drifts_only_from_its_asymmetries():
    """The stock G1 (small inertia / COM / foot-capsule asymmetries): one control step apart by < 1e-2 in the
    policy observation (measured 1e-3 to 5e-3) from poses without foot-on-foot contact, so mirrored samples are
    near, not exactly, on-distribution. (Where the feet touch each other, as this clip's do at 0.1 s, the 1 mm
    left_foot1 capsule offset changes the contact set: 0.18 rad/s in one joint velocity after one step.)"""
    a_env, b_env = _gym_pair(symmetrised=False)
    for t in (0.0, 0.5):
        a, _ = a_env.reset(seed=0, options={"clip": 0, "time": t})
        b, _ = b_env.reset(seed=0, options={"clip": 1, "time": t})
        act = (np.random.default_rng(21).normal(size=29) * 0.5).astype(np.float32)
        a, *_ = a_env.step(act)
        b, *_ = b_env.step(mm.mirror_action(act))
        err = np.abs(mm.mirror_policy_obs(a["policy"]) - b["policy"]).max()
        assert 1e-7 < err < 1e-2, (t, err)
    for env in (a_env, b_env):
        env.close()
