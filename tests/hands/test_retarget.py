"""The SLSQP retargeter's behaviour on every configured hand."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from teleopit_envs.hands.config import list_hands
from teleopit_envs.hands.keypoints import TIP_INDEX, mirror_left_to_right, to_wrist_frame
from teleopit_envs.hands.metrics import frame_metrics
from teleopit_envs.hands.retargeter import SlsqpRetargeter
from teleopit_envs.hands.synthetic import fist_pose, hand_pose, open_pose, pinch_pose

HANDS = list_hands()


def _solve(r: SlsqpRetargeter, kp_wrist: np.ndarray, repeats: int = 3):
    """Solve a static frame a few times from the rest pose (warm starts converge it)."""
    r.reset()
    for _ in range(repeats):
        res = r.retarget(kp_wrist)
    return res


@pytest.mark.parametrize("name", HANDS)
def test_round_trip_recovers_robot_pose(hand_models, name):
    """Robot q -> FK keypoints (as the human input) -> retarget -> the same keypoint directions."""
    r = SlsqpRetargeter(hand_models[name])
    cpl = r.kin.coupling
    rng = np.random.default_rng(11)
    q_true = cpl.lower + rng.uniform(0.15, 0.6, cpl.n) * (cpl.upper - cpl.lower)
    pts = r.kin.points(q_true)
    human = np.nan_to_num(pts)  # absent keypoints are ignored by the objective
    res = _solve(r, human, repeats=4)
    m_true = frame_metrics(pts, human)
    m = frame_metrics(r.kin.points(res.q), human)
    assert m_true.e_dir_deg == pytest.approx(0.0, abs=1e-6)
    assert m.e_dir_deg < 3.0
    assert m.e_frame_deg < 5.0
    fk_err = np.nanmax(np.linalg.norm(r.kin.points(res.q) - pts, axis=1))
    assert fk_err < 0.01  # every keypoint within 1 cm of where q_true puts it


@pytest.mark.parametrize("name", HANDS)
def test_rigid_motion_of_input_does_not_change_output(hand_models, name):
    r = SlsqpRetargeter(hand_models[name])
    kp = fist_pose()
    rot = Rotation.from_euler("zyx", [1.0, -0.4, 2.2]).as_matrix()
    moved = kp @ rot.T + np.array([0.3, 1.0, -0.5])
    q_a = _solve(r, to_wrist_frame(kp)).q
    q_b = _solve(r, to_wrist_frame(moved)).q
    np.testing.assert_allclose(q_a, q_b, atol=1e-6)


@pytest.mark.parametrize("name", HANDS)
def test_open_pinch_fist_closure(hand_models, name):
    r = SlsqpRetargeter(hand_models[name])
    t, i = TIP_INDEX["thumb"], TIP_INDEX["index"]
    fingers = [TIP_INDEX[f] for f in ("index", "middle", "ring") if f"{f}_tip" in r.hand.site_ids]
    p_open = r.kin.points(_solve(r, to_wrist_frame(open_pose())).q)
    # a fist is reached by closing the hand (warm-started frame to frame), as in teleoperation:
    # its fingertips point back past 180 degrees of total flexion, which a solve from the flat
    # rest pose of a straight-limbed hand (Allegro, Shadow) would unwind the short way round
    r.reset()
    for s in np.linspace(0.0, 1.0, 6):
        q_fist = r.retarget(
            to_wrist_frame(
                hand_pose({f: (1.4 * s, 1.65 * s, 1.0 * s) for f in ("index", "middle", "ring", "little")}, s, 0.5 * s)
            )
        ).q
    for _ in range(2):
        q_fist = r.retarget(to_wrist_frame(fist_pose())).q
    p_fist = r.kin.points(q_fist)
    p_pinch = r.kin.points(_solve(r, to_wrist_frame(pinch_pose())).q)
    reach_open = np.linalg.norm(p_open[fingers] - p_open[0], axis=1)
    reach_fist = np.linalg.norm(p_fist[fingers] - p_fist[0], axis=1)
    assert np.all(reach_fist < 0.8 * reach_open)
    assert np.linalg.norm(p_open[t] - p_open[i]) > 0.06
    assert np.linalg.norm(p_pinch[t] - p_pinch[i]) < 0.02  # human pinch (3 mm) closes on the robot


@pytest.mark.parametrize("name", ["sharpa_wave_right", "inspire_dfq_right"])
def test_mirrored_left_hand_drives_the_right_robot_hand(hand_models, name):
    r = SlsqpRetargeter(hand_models[name])
    rot = Rotation.from_euler("xyz", [0.2, 0.5, -1.0]).as_matrix()
    right_world = pinch_pose() @ rot.T
    left_world = mirror_left_to_right(right_world)  # what a left hand doing the same pinch looks like
    q_right = _solve(r, to_wrist_frame(right_world)).q
    q_left = _solve(r, to_wrist_frame(mirror_left_to_right(left_world))).q
    np.testing.assert_allclose(q_left, q_right, atol=1e-6)
    # not mirroring it gives a different (wrong-handed) input
    assert not np.allclose(to_wrist_frame(left_world), to_wrist_frame(right_world), atol=1e-3)


@pytest.mark.parametrize("name", HANDS)
def test_static_input_does_not_drift(hand_models, name):
    r = SlsqpRetargeter(hand_models[name])
    kp = to_wrist_frame(pinch_pose("middle"))
    qs = [r.retarget(kp).q for _ in range(15)]
    steps = np.linalg.norm(np.diff(qs[4:], axis=0), axis=1)
    assert steps.max() < 1e-3
    assert np.linalg.norm(qs[-1] - qs[4]) < 2e-3
