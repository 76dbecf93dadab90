import math

import mujoco
import numpy as np
import pytest

from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots.g1_model import G1Indices, SceneConfig, build_g1_model

W = 2 * math.pi * 10.0
# (armature, effort) by joint name, written out from the paper's motor table.
EXPECTED = {
    "left_hip_pitch_joint": (0.010178, 88),
    "left_hip_yaw_joint": (0.010178, 88),
    "waist_yaw_joint": (0.010178, 88),
    "left_hip_roll_joint": (0.025102, 139),
    "right_knee_joint": (0.025102, 139),
    "left_ankle_pitch_joint": (0.007219, 50),
    "right_ankle_roll_joint": (0.007219, 50),
    "waist_roll_joint": (0.007219, 50),
    "waist_pitch_joint": (0.007219, 50),
    "left_shoulder_pitch_joint": (0.003610, 25),
    "right_shoulder_yaw_joint": (0.003610, 25),
    "left_elbow_joint": (0.003610, 25),
    "right_wrist_roll_joint": (0.003610, 25),
    "left_wrist_pitch_joint": (0.004250, 5),
    "right_wrist_yaw_joint": (0.004250, 5),
}


@pytest.fixture(scope="module")
def model():
    return build_g1_model()


def test_joint_order_matches_xml(model):
    hinge = [model.joint(i).name for i in range(model.njnt) if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    assert tuple(hinge) == g1.JOINT_NAMES


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_gains_and_scale_per_joint(model, name):
    arm, effort = EXPECTED[name]
    kp, kd = arm * W**2, 2 * 2.0 * arm * W
    act = model.actuator(name.removesuffix("_joint"))
    assert model.joint(name).id == act.trnid[0]
    assert act.gainprm[0] == pytest.approx(kp, rel=1e-9)
    assert act.biasprm[1] == pytest.approx(-kp, rel=1e-9)
    assert act.biasprm[2] == pytest.approx(-kd, rel=1e-9)
    np.testing.assert_allclose(act.forcerange, [-effort, effort])
    assert model.dof_armature[model.joint(name).dofadr[0]] == pytest.approx(arm)
    i = g1.JOINT_NAMES.index(name)
    assert g1.action_scale_array()[i] == pytest.approx(0.25 * effort / kp)


def test_default_pose_and_simulator_settings(model):
    q = dict(zip(g1.JOINT_NAMES, g1.default_joint_pos()))
    assert q["left_knee_joint"] == 0.669 and q["right_hip_pitch_joint"] == -0.312 and q["left_ankle_pitch_joint"] == -0.363
    assert q["left_shoulder_roll_joint"] == 0.2 and q["right_shoulder_roll_joint"] == -0.2 and q["right_elbow_joint"] == 0.6
    assert q["waist_yaw_joint"] == 0.0
    assert model.opt.timestep == 0.005
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert (model.opt.iterations, model.opt.ls_iterations) == (10, 20)
    idx = G1Indices.from_model(model)
    assert len(idx.foot_geom_ids) == 14
    assert all(model.geom_condim[g] == 3 and model.geom_priority[g] == 1 for g in idx.foot_geom_ids)
    others = [g for g in idx.robot_geom_ids if g not in set(idx.foot_geom_ids)]
    assert others and all(model.geom_condim[g] == 1 for g in others)
    for s in ("imu_ang_vel", "imu_lin_vel", "imu_lin_acc", "torso_ang_vel"):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, s) >= 0
    assert 0.25 * 88 / (0.010178 * W**2) == pytest.approx(g1.action_scale_array()[0])


def test_pd_hold_with_welded_root_stays_in_tolerance():
    """Root welded in the air: joints settle where PD balances gravity, Kp (q0 - q) = g(q), a small sag."""
    model = build_g1_model(SceneConfig(free_base=False))
    model.body("pelvis").pos[2] = 1.2  # feet off the floor
    idx = G1Indices.from_model(model)
    data = mujoco.MjData(model)
    q0 = g1.default_joint_pos()
    data.qpos[idx.qpos_adr] = q0
    data.ctrl[idx.actuator_ids] = q0
    for _ in range(1000):  # 5 s
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    q = data.qpos[idx.qpos_adr]
    assert np.abs(data.qvel[idx.dof_adr]).max() < 0.02  # settled
    gravity = data.qfrc_bias[idx.dof_adr]
    np.testing.assert_allclose(g1.kp_array() * (q0 - q), gravity, atol=0.05)
    assert np.abs(q - q0).max() < 0.3  # the paper's soft gains sag, but stay near the pose


def test_free_base_pd_replay_falls(data_root):
    """The paper's gains cannot hold a free-base G1 replaying a walk: it falls. Do not 'fix' by raising gains."""
    from teleopit.demo import pd_replay
    from teleopit_envs.motion.loaders import load_motion

    clip = load_motion(data_root / "motions/g1_lafan1_csv/walk1_subject1.csv").slice_frames(0, 200)
    result = pd_replay(clip, seconds=4.0)
    assert result.fall_time_s is not None and result.fall_time_s < 4.0
    assert result.welded_root_z.min() > 0.7  # the welded one stays up


def test_missing_model_gives_one_clear_error(tmp_path, monkeypatch):
    import mujoco_menagerie

    from teleopit_envs.paths import DataNotFoundError
    from teleopit_envs.robots import g1_model

    def offline(name):  # what the package raises with no local copy and no network
        raise mujoco_menagerie.DownloadError("https://...: Name or service not known")

    monkeypatch.setattr(mujoco_menagerie, "get", offline)
    with pytest.raises(DataNotFoundError, match="offline, set MENAGERIE_ROOT"):
        g1_model.g1_xml_path()


def test_xml_hash_mismatch_warns():
    from teleopit_envs.robots.g1_model import check_xml_matches_trained, xml_sha256

    assert check_xml_matches_trained(xml_sha256())
    with pytest.warns(UserWarning, match="differs from the one the policy was trained on"):
        assert not check_xml_matches_trained("0" * 64)


def test_without_visual_meshes_the_dynamics_are_the_same():
    import mujoco

    from teleopit_envs.robots.g1_model import SceneConfig, build_g1_model

    full, bare = build_g1_model(), build_g1_model(SceneConfig(visual_meshes=False))
    assert full.nmesh > 0 and bare.nmesh == 0 and bare.ngeom < full.ngeom
    np.testing.assert_array_equal(full.body_mass, bare.body_mass)
    datas = [mujoco.MjData(m) for m in (full, bare)]
    rng = np.random.default_rng(0)
    for d in datas:
        d.qpos[2] = 0.8
    for _ in range(300):  # 1.5 s: falls, touches the floor with feet and body
        ctrl = rng.normal(0.0, 0.3, full.nu)
        for m, d in zip((full, bare), datas):
            d.ctrl[:] = ctrl
            mujoco.mj_step(m, d)
    np.testing.assert_allclose(datas[1].qpos, datas[0].qpos, atol=1e-9)
    assert datas[0].ncon > 0
