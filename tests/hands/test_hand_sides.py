"""The live runtime's side selection (``hands.sides``, ``runtime.hand_process.retarget_row``).

Independent answers: the mirrored left L6's fingertips at its solution are the right L6's at the
right solution with z negated (the two models' canonical frames are mirror images); the left
model fed the left hand as it is gives the joint angles the right model gives for the mirrored
hand (the previous runtime path), a pair of right models still mirrors, and the thread loop
(``runtime.loops.HandLoop``) builds the same side models as the hand process.
"""

from __future__ import annotations

import numpy as np
import pytest

from teleopit_envs.hands.keypoints import OPENXR26_TO_MEDIAPIPE21, TIP_INDEX, mirror_left_to_right, to_wrist_frame
from teleopit_envs.hands.retargeter import SlsqpRetargeter
from teleopit_envs.hands.synthetic import pinch_pose

HAND = "linkerhand_l6_right"


def _row(left_world: np.ndarray, right_world: np.ndarray) -> np.ndarray:
    """An in-channel row (both hands active) from MediaPipe-21 world keypoints."""
    from teleopit_teleop.runtime.hand_process import IN_SIZE

    row = np.zeros(IN_SIZE)
    for k, kp in enumerate((left_world, right_world)):
        j26 = np.zeros((26, 3))
        j26[list(OPENXR26_TO_MEDIAPIPE21)] = kp
        row[k * 78 : (k + 1) * 78] = j26.reshape(-1)
        row[156 + k] = 1.0
    return row


@pytest.fixture(scope="module")
def sides(data_root):
    from teleopit_envs.hands.sides import side_hands

    return side_hands(HAND)


def test_side_hands_gives_the_mirrored_left_model(sides):
    left, right = sides
    assert (left.name, left.config.side) == ("linkerhand_l6_left", "left")
    assert (right.name, right.config.side) == (HAND, "right")
    assert list(left.coupling.names) == list(right.coupling.names)  # the runtime's joint layout


def test_left_hand_drives_the_left_model(sides):
    from teleopit_teleop.runtime.hand_process import retarget_row

    rot = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
    rot *= np.sign(np.linalg.det(rot))
    right_world = pinch_pose("index") @ rot.T + np.array([0.3, -0.2, 1.1])
    left_world = mirror_left_to_right(right_world)  # the same pinch made by a left hand
    pair = [SlsqpRetargeter(h) for h in sides]
    q = retarget_row(_row(left_world, right_world), pair, np.zeros(12))
    q_left, q_right = q[:6], q[6:]
    # the previous path: the right model on the mirrored left hand
    q_old = SlsqpRetargeter(HAND).retarget(to_wrist_frame(mirror_left_to_right(left_world))).q
    np.testing.assert_allclose(q_left, q_old, atol=1e-6)
    # the left model's keypoints at its solution mirror the right model's (canonical z negated)
    p_left, p_right = pair[0].kin.points(q_left), pair[1].kin.points(q_right)
    tips = list(TIP_INDEX.values())
    np.testing.assert_allclose(p_left[tips], p_right[tips] * [1.0, 1.0, -1.0], atol=1e-6)
    # and follow the left human hand's own wrist-frame pinch: thumb tip near the index tip
    assert np.linalg.norm(p_left[TIP_INDEX["thumb"]] - p_left[TIP_INDEX["index"]]) < 0.02


def test_two_right_models_still_mirror_the_left_hand(sides):
    from teleopit_teleop.runtime.hand_process import retarget_row

    right_world = pinch_pose("middle")
    left_world = mirror_left_to_right(right_world)
    q_pair = retarget_row(_row(left_world, right_world), [SlsqpRetargeter(h) for h in sides], np.zeros(12))
    q_rr = retarget_row(_row(left_world, right_world), [SlsqpRetargeter(sides[1]) for _ in range(2)], np.zeros(12))
    np.testing.assert_allclose(q_pair, q_rr, atol=1e-6)


def test_thread_hand_loop_builds_the_side_models(sides):
    """``HandLoop`` (``hands_process=False``) retargets the left hand on the left model, as the process does."""
    from types import SimpleNamespace

    from teleopit_teleop.channels import LatestChannel
    from teleopit_teleop.runtime.loops import HandLoop

    events = []
    driver = SimpleNamespace(num_joints=12, open_pose=lambda: np.zeros(12))
    loop = HandLoop(LatestChannel("xr/hands"), driver, HAND, None, SimpleNamespace(emit=lambda *a: events.append(a)))
    loop.setup()
    assert not events
    assert [(r.hand.name, r.hand.config.side) for r in loop.retargeters] == [(s.name, s.config.side) for s in sides]
    rot = np.linalg.qr(np.random.default_rng(5).normal(size=(3, 3)))[0]
    rot *= np.sign(np.linalg.det(rot))
    right_world = pinch_pose("ring") @ rot.T + np.array([0.2, 0.1, 1.0])
    row = _row(mirror_left_to_right(right_world), right_world)
    from teleopit_teleop.runtime.hand_process import retarget_row

    q_loop = retarget_row(row, loop.retargeters, np.zeros(12))
    q_process = retarget_row(row, [SlsqpRetargeter(h, settings=loop.retargeters[0].settings) for h in sides], np.zeros(12))
    np.testing.assert_allclose(q_loop, q_process, atol=1e-9)
