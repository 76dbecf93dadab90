"""The learned retargeter (``hands.learned``): export round trip, its output is the network's through
the env's observation and action maps, the left twin uses the right's weights mirrored, and the
synthetic training poses (``hands.pose_sampler``) are what they say.

The learned model's error against the optimiser is a measured number (docs/hands.md), not a test.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from teleopit_envs.hands.keypoints import KEYPOINT_INDEX, check_keypoints, to_wrist_frame
from teleopit_envs.hands.synthetic import pinch_pose

HAND = "linkerhand_l6_right"


@pytest.fixture(scope="module")
def l6(data_root):
    from teleopit_envs.hands.model import load_hand

    return load_hand(HAND)


@pytest.fixture()
def exported(tmp_path, l6):
    """A randomly initialised network exported for L6 into ``tmp_path``."""
    from teleopit_envs.hands.learned import HandPolicyMLP, save_policy

    torch.manual_seed(0)
    net = HandPolicyMLP(l6.coupling.n, (32, 16))
    net.mean.copy_(torch.randn(63) * 0.01)
    net.std.copy_(torch.rand(63) * 0.05 + 0.01)
    save_policy(net, {"joints": list(l6.coupling.names)}, HAND, tmp_path)
    return net.eval(), tmp_path


def test_export_round_trip(exported):
    from teleopit_envs.hands.learned import load_policy

    net, folder = exported
    loaded, meta = load_policy(HAND, folder)
    assert meta["hand"] == HAND and meta["hidden"] == [32, 16]
    for k, v in net.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[k], v, rtol=0, atol=0)


def test_learned_output_is_the_networks(exported, l6):
    from teleopit_envs.hands.env import HandRetargetEnv
    from teleopit_envs.hands.learned import LearnedRetargeter

    net, folder = exported
    kp = to_wrist_frame(pinch_pose("index"))
    res = LearnedRetargeter(l6, folder).retarget(kp)
    env = HandRetargetEnv(l6, recording=kp[None])
    obs, _ = env.reset()
    with torch.no_grad():
        a = net(torch.from_numpy(obs["keypoints"].reshape(1, 63)))[0].numpy()
    np.testing.assert_allclose(res.q, env.action_to_q(a), atol=1e-12)
    np.testing.assert_allclose(res.qbar, l6.coupling.expand(res.q), atol=1e-12)
    assert res.solve_s > 0


def test_left_twin_uses_the_right_weights_mirrored(exported, l6):
    from teleopit_envs.hands.learned import LearnedRetargeter
    from teleopit_envs.hands.mirror import load_mirrored_hand

    _, folder = exported
    kp = to_wrist_frame(pinch_pose("middle"))
    left = LearnedRetargeter(load_mirrored_hand(HAND), folder)
    assert left.mirrored
    np.testing.assert_allclose(left.retarget(kp * [1.0, 1.0, -1.0]).q, LearnedRetargeter(l6, folder).retarget(kp).q, atol=1e-12)


def test_joint_mismatch_and_missing_policy(exported, data_root):
    from teleopit_envs.hands.learned import LearnedRetargeter
    from teleopit_envs.hands.methods import MethodUnavailable, make_method
    from teleopit_envs.hands.model import load_hand

    _, folder = exported
    with pytest.raises(FileNotFoundError, match="no learned policy for sharpa_wave_right"):
        LearnedRetargeter(load_hand("sharpa_wave_right"), folder)
    with pytest.raises(MethodUnavailable, match="learned"):
        make_method("learned", load_hand("sharpa_wave_right"))


def test_shipped_policy_matches_its_hand(l6):
    from teleopit_envs.hands.learned import LearnedRetargeter, policy_paths

    if not policy_paths(HAND)[0].is_file():
        pytest.skip("no shipped policy")
    r = LearnedRetargeter(l6)
    assert r.meta["joints"] == list(l6.coupling.names) and "no real recording" in r.meta["data"]
    q = r.retarget(to_wrist_frame(pinch_pose("index"))).q
    assert np.all(q >= l6.coupling.lower) and np.all(q <= l6.coupling.upper)


def test_pose_sampler_motion_and_pinch():
    from teleopit_envs.hands.pose_sampler import pose_from_params, random_motion, random_params

    rng = np.random.default_rng(0)
    kp = random_motion(200, rng, noise_m=0.0)
    assert kp.shape == (200, 21, 3) and all(check_keypoints(k) for k in kp)
    assert np.max(np.abs(np.diff(kp, axis=0))) < 0.06  # smooth: no keypoint moves 6 cm in a frame (segments >= 6 frames)
    p = random_params(rng)
    p[14], p[19] = 1.0, 1.1  # full pinch, scale 1.1
    pose = pose_from_params(p, "ring")
    gap = pose[KEYPOINT_INDEX["thumb_tip"]] - pose[KEYPOINT_INDEX["ring_tip"]]
    np.testing.assert_allclose(gap, [0.0, 0.0, -0.004 * 1.1], atol=1e-12)
