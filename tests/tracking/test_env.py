"""The tracking envs: API checkers, determinism, pickling, layout, noise, randomisation, rewind, batching."""

import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import teleopit_envs  # noqa: F401  (registers the ids)
from teleopit_envs.math import quat as qm
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.tracking.observations import CRITIC_TERMS, POLICY_TERMS, noise_scale, term_slices
from teleopit_envs.tracking.registration import TRACKING_IDS

IDS = sorted(TRACKING_IDS)


def make(env_id="Teleopit/G1Track-v0", **kw):
    kw.setdefault("motions", "builtin")
    return gym.make(env_id, **kw)


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env(env_id):
    from gymnasium.utils.env_checker import check_env

    env = make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert ("policy_history" in obs) == ("NoHistory" not in env_id)


def test_torchrl_check_env_specs():
    from torchrl.envs import GymWrapper
    from torchrl.envs.utils import check_env_specs

    env = GymWrapper(make())
    check_env_specs(env, seed=0)


def test_sb3_env_checker():
    from stable_baselines3.common.env_checker import check_env

    check_env(make("Teleopit/G1Track-NoHistory-v0"), warn=False)


def _rollout(env, steps=30, seed=0):
    obs, _ = env.reset(seed=seed)
    out = [obs["policy"].copy()]
    rng = np.random.default_rng(1)
    for _ in range(steps):
        obs, r, te, tr, _info = env.step(rng.normal(size=29).astype(np.float32) * 0.3)
        out.append(np.concatenate([obs["policy"], [r, te, tr]]))
        if te or tr:
            obs, _ = env.reset()
    return out


def test_same_seed_same_rollout():
    a, b = _rollout(make()), _rollout(make())
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = _rollout(make(), seed=1)
    assert not np.array_equal(a[0], c[0])


def test_env_pickles_and_continues_identically():
    env = make()
    env.reset(seed=3)
    for _ in range(5):
        env.step(np.zeros(29, np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(5):
        a = env.step(np.full(29, 0.1, np.float32))
        b = clone.step(np.full(29, 0.1, np.float32))
        np.testing.assert_array_equal(a[0]["policy"], b[0]["policy"])
        assert a[1] == b[1]


def test_observation_layout_against_mujoco():
    """Each slice of the actor observation equals its quantity read independently from MjData."""
    env = make("Teleopit/G1Track-NoHistory-v0", eval=True)
    env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(np.full(29, 0.2, np.float32))
    core = env.unwrapped.core
    model, data = core.batch.get_model(0), core.batch.get_data(0)
    mujoco.mj_forward(model, data)
    s = term_slices()
    p = obs["policy"]
    jq = np.array([data.joint(n).qpos[0] for n in g1.JOINT_NAMES])
    jv = np.array([data.joint(n).qvel[0] for n in g1.JOINT_NAMES])
    np.testing.assert_allclose(p[s["joint_pos_rel"]], jq - g1.default_joint_pos(), atol=1e-5)
    np.testing.assert_allclose(p[s["joint_vel"]], jv, atol=1e-4)
    np.testing.assert_allclose(p[s["last_action"]], 0.2, atol=1e-6)
    np.testing.assert_allclose(p[s["base_ang_vel"]], data.sensor("imu_ang_vel").data, atol=1e-4)
    pelvis_R = data.body("pelvis").xmat.reshape(3, 3)
    np.testing.assert_allclose(p[s["projected_gravity"]], pelvis_R.T @ [0, 0, -1], atol=1e-5)
    lib = core.library
    g = lib.global_index(core.clip, core.frame)[0]
    np.testing.assert_allclose(p[s["ref_joint_pos"]], lib.joint_pos[g], atol=1e-5)
    torso_R = data.body("torso_link").xmat.reshape(3, 3)
    ref_R = qm.to_matrix(lib.body_quat_w[g, 7])
    rel = torso_R.T @ ref_R
    np.testing.assert_allclose(p[s["ref_anchor_ori_b"]], rel[:, :2].reshape(-1), atol=1e-5)
    np.testing.assert_allclose(p[s["ref_anchor_lin_vel_b"]], torso_R.T @ lib.body_lin_vel_w[g, 7], atol=1e-5)
    np.testing.assert_allclose(p[s["ref_projected_gravity"]], ref_R.T @ [0, 0, -1], atol=1e-5)
    np.testing.assert_allclose(p[s["ref_anchor_height"]], lib.body_pos_w[g, 7, 2], atol=1e-5)
    # Critic: tracked body positions in the robot anchor frame.
    c = obs["critic"]
    rel_pos = (data.body("left_knee_link").xpos - data.body("torso_link").xpos) @ torso_R
    body = term_slices(CRITIC_TERMS)["robot_body_pos_b"]
    assert body.start == 67
    np.testing.assert_allclose(c[body][3 * 2 : 3 * 3], rel_pos, atol=1e-5)  # left_knee_link = tracked body 2
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, model.body("torso_link").id, vel, 0)
    np.testing.assert_allclose(core.robot_state().body_lin_vel_w[0, 7], vel[3:], atol=1e-6)
    np.testing.assert_allclose(core.robot_state().body_ang_vel_w[0, 7], vel[:3], atol=1e-6)


def test_noise_touches_only_listed_channels():
    env = make("Teleopit/G1Track-NoHistory-v0").unwrapped
    env.reset(seed=0)
    core = env.core
    clean = core.cfg.replace(eval=True)
    robot, ref = core.robot_state(), core.reference()
    robot.last_action = core.action
    from teleopit_envs.tracking.observations import policy_observation

    base = policy_observation(robot, ref)
    noisy = np.stack([policy_observation(robot, ref, core.draw_noise(), core.cfg.noise)[0] for _ in range(50)])
    diff = np.abs(noisy - base).max(axis=0)
    scale = noise_scale(core.cfg.noise)
    assert np.all(diff[scale == 0] == 0)
    assert np.all(diff[scale > 0] > 0) and np.all(diff <= scale + 1e-6)
    noisy_names = {name for name, _, _, key in POLICY_TERMS if key}
    assert noisy_names == {"ref_anchor_ori_b", "base_ang_vel", "joint_pos_rel", "joint_vel", "projected_gravity"}
    assert clean.eval


def test_randomisation_reaches_contacts_and_masses():
    venv = gym.make_vec("Teleopit/G1Track-NoHistory-v0", num_envs=3, vectorization_mode="vector_entry_point", motions="builtin")
    venv.reset(seed=0)
    core = venv.unwrapped.core
    nominal = core.model
    torso = nominal.body("torso_link").id
    for i in range(3):
        draw = core.model_draws[i]
        m, d = core.batch.get_model(i), core.batch.get_data(i)
        for _ in range(3):
            venv.step(np.zeros((3, 29)))
        mujoco.mj_forward(m, d)
        feet = set(core.idx.foot_geom_ids)
        fr = [d.contact.friction[k, 0] for k in range(d.ncon) if d.contact.geom1[k] in feet or d.contact.geom2[k] in feet]
        assert fr, "feet should touch the floor"
        np.testing.assert_allclose(fr, draw.foot_friction)
        assert 0.3 <= draw.foot_friction <= 1.6
        scale = np.exp(2 * draw.pseudo_inertia_alpha[0])
        assert m.body_mass[torso] == pytest.approx(nominal.body_mass[torso] * scale)
        np.testing.assert_allclose(m.body_inertia[torso], nominal.body_inertia[torso] * scale)
        np.testing.assert_allclose(m.body_ipos[torso], nominal.body_ipos[torso] + draw.torso_com_offset)
        assert m.body_subtreemass[0] == pytest.approx(
            nominal.body_subtreemass[0] + np.sum(m.body_mass[core._pi_bodies] - nominal.body_mass[core._pi_bodies])
        )
    assert len({core.model_draws[i].foot_friction for i in range(3)}) == 3


def test_eval_mode_is_nominal_and_exact():
    env = make("Teleopit/G1Track-NoHistory-v0", eval=True).unwrapped
    env.reset(seed=0, options={"clip": 1, "time": 2.0})
    core = env.core
    lib = core.library
    g = lib.global_index(np.array([1]), np.array([100]))[0]
    np.testing.assert_allclose(core.qpos[0, :3], lib.root_pos[g])
    np.testing.assert_allclose(core.qpos[0, core._qadr], lib.joint_pos[g])
    assert core.model_draws[0].foot_friction == pytest.approx(0.6)


def test_rewind_resets_into_same_clip_in_window():
    env = make("Teleopit/G1Track-NoHistory-v0")
    hits = 0
    trials = 30
    for trial in range(trials):
        env.reset(seed=trial, options={"clip": 2, "time": 3.0})
        for _ in range(200):
            _, _, te, tr, info = env.step(np.full(29, 3.0, np.float32))  # a bad action: it falls
            if te or tr:
                break
        assert te
        fail_t = info["clip_time"]
        _, info = env.reset()
        if info["clip_index"] == 2 and fail_t - 1.5 - 1e-9 <= info["clip_time"] <= fail_t - 0.5 + 0.02:
            hits += 1
    assert 0.55 * trials <= hits <= trials  # keep probability 0.8 (plus chance hits)


def test_rewind_never_after_truncation_and_never_with_zero_prob():
    from teleopit_envs.tracking.rewind import rewind_decision

    rng = np.random.default_rng(0)
    assert rewind_decision(rng, True, True, 1, 5.0) == (None, None)
    assert rewind_decision(rng, False, True, 1, 5.0) == (None, None)
    assert all(rewind_decision(rng, True, False, 1, 5.0, keep_prob=0.0) == (None, None) for _ in range(50))
    c, t = rewind_decision(rng, True, False, 1, 0.7, keep_prob=1.0)
    assert c == 1 and t == 0.0 or 0.0 <= t <= 0.2


def test_history_rows():
    env = make()
    obs, _ = env.reset(seed=0)
    h = obs["policy_history"]
    assert np.all(h == h[0])  # every row the first frame after a reset
    joint = term_slices()["joint_pos_rel"]
    assert not np.array_equal(h[-1][joint], obs["policy"][joint])  # own noise sample
    ref = term_slices()["ref_joint_pos"]
    np.testing.assert_array_equal(h[-1][ref], obs["policy"][ref])  # clean channels agree
    prev = h.copy()
    obs, *_ = env.step(np.zeros(29, np.float32))
    np.testing.assert_array_equal(obs["policy_history"][:-1], prev[1:])
    np.testing.assert_array_equal(obs["critic_history"][-1], obs["critic"])


def test_batched_matches_single_envs():
    n = 3
    venv = gym.make_vec(
        "Teleopit/G1Track-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        motions="builtin",
        randomize_initial_episode_time=False,
    )
    singles = [make() for _ in range(n)]
    vobs, _ = venv.reset(seed=10)
    sobs = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    rng = np.random.default_rng(0)
    for step in range(40):
        for i in range(n):
            np.testing.assert_array_equal(vobs["policy"][i], sobs[i]["policy"], err_msg=f"step {step} env {i}")
            np.testing.assert_array_equal(vobs["policy_history"][i], sobs[i]["policy_history"])
        act = rng.normal(size=(n, 29)).astype(np.float32)
        vobs, vr, vte, vtr, _ = venv.step(act)
        done = vte | vtr
        for i, e in enumerate(singles):
            o, r, te, tr, _ = e.step(act[i])
            assert r == pytest.approx(vr[i], abs=1e-12) and te == vte[i] and tr == vtr[i]
            sobs[i] = e.reset()[0] if (te or tr) else o
        if done.any():
            vobs, _ = venv.reset(options={"reset_mask": done})


def test_render_rgb_array():
    env = make("Teleopit/G1Track-NoHistory-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.close()


def test_overrides_and_bad_override():
    env = make("Teleopit/G1Track-NoHistory-v0", rewards__survival=1.0, eval=True)
    assert env.unwrapped.cfg.rewards.survival == 1.0
    with pytest.raises(TypeError, match="no field 'nonsense'"):
        make(nonsense=1)


def test_with_hands_model_same_observation_at_reset_then_diverges():
    """The teleop G1 (hands + neck mount) carries the same body: identical observations at the reset to a reference
    state, and its extra mass on the wrists changes the dynamics after a few steps."""
    from teleopit_envs.tracking.factory import make_g1track_vector

    envs = {
        m: make_g1track_vector(2, history=False, rewind=False, motions="builtin", eval=True, model=m)
        for m in ("default", "with-hands")
    }
    opts = {"reset_mask": np.ones(2, bool), "clip": np.array([0, 1]), "time": np.array([0.0, 0.5])}
    obs = {m: e.reset(seed=0, options=opts)[0] for m, e in envs.items()}
    hands = envs["with-hands"].unwrapped.core.model
    # LinkerHand L6 on each wrist (6 active + 5 passive joints, 6 actuators) and the 2-DoF neck.
    assert hands.nq == envs["default"].unwrapped.core.model.nq + 2 * 11 + 2 and hands.nu == 29 + 2 * 6 + 2
    assert mujoco.mj_name2id(hands, mujoco.mjtObj.mjOBJ_CAMERA, "neck_camera") >= 0
    np.testing.assert_allclose(obs["with-hands"]["policy"], obs["default"]["policy"], atol=1e-9)
    for _ in range(25):
        for m, e in envs.items():
            obs[m] = e.step(np.zeros((2, g1.NUM_JOINTS)))[0]
    assert np.abs(obs["with-hands"]["policy"] - obs["default"]["policy"]).max() > 1e-3
    with pytest.raises(ValueError, match="model must be one of"):
        make_g1track_vector(1, motions="builtin", model="bogus")
