"""``env.physics`` is a dm_control Physics over the simulation the env steps, not a stale copy."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("dm_control", reason="dm-control is not installed (the [dmc] extra)")

from dm_control import mujoco as dm_mujoco

from teleopit_envs.dm import load
from teleopit_envs.hands.synthetic import synthetic_recording
from teleopit_envs.paths import data_root
from teleopit_envs.robots import g1_constants as g1

KW = {"motions": "builtin", "episode_length_s": 0.2}


def test_tracking_physics_follows_the_batch_and_keeps_its_identity():
    env = load("g1track", seed=2, **KW)  # training mode: friction is drawn at every reset
    physics = env.physics
    assert isinstance(physics, dm_mujoco.Physics)
    core = env.gym_env.unwrapped.core
    model_ptr, data_ptr = physics.model.ptr, physics.data.ptr
    time = core.batch.bind("time")
    knee = core.idx.qpos_adr[g1.JOINT_NAMES.index("left_knee_joint")]
    feet = [core.model.geom(int(g)).name for g in core.idx.foot_geom_ids]
    frictions = []
    rng = np.random.default_rng(0)
    ts = env.reset()
    for k in range(25):
        assert env.physics is physics and physics.model.ptr is model_ptr and physics.data.ptr is data_ptr
        for field in ("qpos", "qvel", "xpos", "xquat", "cvel", "sensordata", "qacc"):
            assert np.array_equal(getattr(physics.data, field), getattr(core, field)[0]), f"step {k}: {field}"
        assert physics.data.time == time[0]
        assert physics.named.data.qpos["left_knee_joint"][0] == core.qpos[0, knee]  # dm_control's names on our model
        if ts.first():  # the model is the simulation's, randomised fields included
            draw = core.model_draws[0].foot_friction
            assert np.all(physics.named.model.geom_friction[feet, 0] == draw)
            frictions.append(draw)
        ts = env.step(rng.normal(0.0, 0.3, 29))
    assert len(frictions) >= 2 and frictions[0] != frictions[1]  # redrawn at the second reset, and followed
    assert not np.all(core.model.geom_friction[core.idx.foot_geom_ids, 0] == frictions[-1])  # not the template's
    env.close()


def test_a_force_written_into_physics_data_acts_on_the_simulation():
    # dm_control's viewer applies mouse perturbations through data.xfrc_applied; the same force written into
    # the batch's own input (its xfrc_applied state row) must give the same trajectory.
    force = np.array([0.0, 0.0, 400.0, 0.0, 0.0, 0.0])  # 400 N up on the pelvis
    kw = {"motions": "builtin", "eval": True}
    pushed, still = load("g1track-nohistory", seed=0, **kw), load("g1track-nohistory", seed=0, **kw)
    ref = gym.make("Teleopit/G1Track-NoHistory-v0", **kw)
    ref.reset(seed=0)
    pushed.reset(), still.reset()
    pelvis = pushed.physics.model.body("pelvis").id
    ref.unwrapped.core.batch.bind("xfrc_applied")[0, pelvis] = force
    zero = np.zeros(29)
    for _ in range(10):
        pushed.physics.data.xfrc_applied[pelvis] = force
        pushed.step(zero), still.step(zero), ref.step(zero)
    assert np.array_equal(pushed.physics.data.qpos, ref.unwrapped.core.qpos[0])
    assert pushed.physics.data.qpos[2] > still.physics.data.qpos[2] + 0.01  # lifted against gravity
    for e in (pushed, still):
        e.close()


@pytest.mark.skipif(data_root() is None, reason="shared data not available (set TELEOPIT_DATA): the hand models")
def test_hand_physics_is_the_envs_own_model_and_data():
    env = load("handretarget", seed=0, recording=synthetic_recording()[:5], fps=25.0)
    hand = env.gym_env.unwrapped
    assert env.physics.model.ptr is hand.kin.model and env.physics.data.ptr is hand.kin.data
    env.reset()
    assert env.physics.data.time == 0.0
    a = np.linspace(-1.0, 1.0, 22).astype(np.float32)  # the action spec's dtype
    env.step(a)
    lo, hi = hand.kin.coupling.lower, hand.kin.coupling.upper
    q = lo + (a.astype(float) + 1.0) / 2.0 * (hi - lo)  # the env's documented action map
    np.testing.assert_allclose(env.physics.data.qpos, hand.kin.coupling.expand(q), atol=1e-12)
    assert env.physics.data.time == pytest.approx(1 / 25.0)
    env.close()


def test_physics_renders_the_robot():
    from dm_control import _render

    if _render.BACKEND is None:
        pytest.skip("no OpenGL backend for dm_control (MUJOCO_GL)")
    env = load("g1track", seed=0, motions="builtin", eval=True)
    env.reset()
    empty = env.physics.render(48, 64, camera_id=-1)
    env.physics.data.qpos[2] += 50.0  # the robot out of the free camera's view (forward only: not the simulation)
    env.physics.forward()
    gone = env.physics.render(48, 64, camera_id=-1)
    assert empty.shape == (48, 64, 3) and empty.std() > 5
    assert np.abs(empty.astype(int) - gone.astype(int)).max(axis=2).astype(bool).sum() > 50  # the robot was in it
    env.close()
