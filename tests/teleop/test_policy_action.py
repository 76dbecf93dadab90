"""52-D chunk-relative policy action: hand-computed values and round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleopit_envs.math import quat as qm
from teleopit_teleop.policy_action import (
    from_policy_action,
    policy_action_chunks,
    policy_action_dim,
    reference_dim,
    to_policy_action,
)

Z = np.array([0.0, 0.0, 1.0])


def random_ref(rng, k=16, joints=43):
    quat = rng.normal(size=(k, 4))
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    return np.concatenate([rng.normal(size=(k, 3)), quat, rng.normal(size=(k, joints))], axis=-1)


def test_sizes_follow_the_hands():
    assert reference_dim() == 50 and policy_action_dim() == 52
    assert reference_dim(num_hand_joints=0) == 38 and policy_action_dim(num_hand_joints=24) == 64


def test_hand_computed_example():
    # Origin: at (1, 2, 0.8) facing +90 deg yaw. Step 1: 0.1 m further along the heading
    # (world +Y), 0.75 m high, turned a further 30 deg.
    q0 = qm.from_axis_angle(Z, math.pi / 2)
    q1 = qm.from_axis_angle(Z, math.pi / 2 + math.pi / 6)
    joints = np.arange(43.0)
    ref = np.stack([np.r_[1.0, 2.0, 0.8, q0, joints], np.r_[1.0, 2.1, 0.75, q1, joints + 1]])
    act = to_policy_action(ref)
    assert act.shape == (2, 52)
    np.testing.assert_allclose(act[0, :9], [0, 0, 0.8, 1, 0, 0, 0, 1, 0], atol=1e-12)
    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
    np.testing.assert_allclose(act[1, :2], [0.1, 0.0], atol=1e-12)  # forward in the heading frame
    np.testing.assert_allclose(act[1, 2], 0.75)
    np.testing.assert_allclose(act[1, 3:9], [c, s, 0, -s, c, 0], atol=1e-12)
    np.testing.assert_array_equal(act[1, 9:], joints + 1)


@pytest.mark.parametrize("seed", range(5))
def test_round_trip(seed):
    rng = np.random.default_rng(seed)
    ref = random_ref(rng)
    origin = ref[0]
    back = from_policy_action(to_policy_action(ref, origin), origin)
    np.testing.assert_allclose(back[:, :3], ref[:, :3], atol=1e-10)
    np.testing.assert_allclose(back[:, 7:], ref[:, 7:], atol=1e-12)
    # Quaternions agree up to sign.
    np.testing.assert_allclose(np.abs(np.sum(back[:, 3:7] * ref[:, 3:7], axis=-1)), 1.0, atol=1e-10)
    np.testing.assert_allclose(qm.to_matrix(back[:, 3:7]), qm.to_matrix(ref[:, 3:7]), atol=1e-10)


def test_action_is_invariant_to_where_and_which_way_the_clip_starts():
    rng = np.random.default_rng(9)
    ref = random_ref(rng)
    shift = qm.from_axis_angle(Z, 1.1)
    moved = ref.copy()
    rot = qm.to_matrix(shift)
    moved[:, :2] = (ref[:, :3] @ rot.T)[:, :2] + [3.0, -4.0]
    moved[:, 3:7] = qm.multiply(np.broadcast_to(shift, (len(ref), 4)), ref[:, 3:7])
    np.testing.assert_allclose(to_policy_action(moved), to_policy_action(ref), atol=1e-10)


def test_sixd_round_trip():
    rng = np.random.default_rng(2)
    q = rng.normal(size=(20, 4))
    rot = qm.to_matrix(qm.unit(q))
    np.testing.assert_allclose(qm.sixd_colmajor_to_matrix(qm.matrix_to_sixd_colmajor(rot)), rot, atol=1e-12)


def test_chunks_cover_every_frame():
    rng = np.random.default_rng(4)
    ref = random_ref(rng, k=10)
    chunks = policy_action_chunks(ref, chunk=4)
    assert chunks.shape == (10, 4, 52)
    np.testing.assert_allclose(chunks[3], to_policy_action(ref[3:7], ref[3]))
    np.testing.assert_allclose(chunks[9, 1:], chunks[9, :1].repeat(3, axis=0))  # padded with the last row


def test_shape_errors_are_clear():
    with pytest.raises(ValueError, match="to_policy_action"):
        to_policy_action(np.zeros(50))
    with pytest.raises(ValueError, match="from_policy_action"):
        from_policy_action(np.zeros((2, 5)), np.zeros(50))
