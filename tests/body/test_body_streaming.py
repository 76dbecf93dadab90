"""Streaming: NaN frames dropped and counted, missing joints held, gaps reset smoothing and ground."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from body_skeletons import xsens_walk_bvh

from teleopit_envs.body.bvh import bvh_to_motion, parse_bvh
from teleopit_envs.body.filters import PoseLowPass
from teleopit_envs.body.mapping import load_mapping
from teleopit_envs.body.retargeter import BodyRetargeter, RetargetConfig


@pytest.fixture(scope="module")
def motion():
    return bvh_to_motion(parse_bvh(xsens_walk_bvh(seconds=1.0), "walk.bvh"), "y", 0.01)


def _retargeter(motion, **cfg):
    return BodyRetargeter(load_mapping("xsens"), motion.rest_height(), motion.rest, RetargetConfig(**cfg))


def _shifted(frame, dz=0.0, t=None):
    return dataclasses.replace(
        frame, joint_pos_w=frame.joint_pos_w + np.array([0.0, 0.0, dz]), timestamp_s=frame.timestamp_s if t is None else t
    )


def test_nan_frame_is_dropped_counted_and_the_last_reference_held(motion):
    rt = _retargeter(motion)
    assert rt.step(dataclasses.replace(motion.frame(0), joint_pos_w=np.full_like(motion.frame(0).joint_pos_w, np.nan))) is None
    refs = [rt.step(motion.frame(k)) for k in range(5)]
    bad = motion.frame(5)
    pos = bad.joint_pos_w.copy()
    pos[3, 1] = np.nan
    assert rt.step(dataclasses.replace(bad, joint_pos_w=pos)) is refs[-1]
    assert rt.stats.dropped_nan == 2 and rt.stats.frames_out == 5


def test_missing_joint_holds_its_last_pose_relative_to_the_root(motion):
    rt = _retargeter(motion, max_iterations=10)
    for k in range(10):
        rt.step(motion.frame(k))
    frame = motion.frame(10)
    i = frame.index("LeftWrist")
    valid = frame.joint_valid.copy()
    valid[i] = False
    garbage = frame.joint_pos_w.copy()
    garbage[i] = [5.0, 5.0, 5.0]  # ignored because flagged invalid
    rt.step(dataclasses.replace(frame, joint_valid=valid, joint_pos_w=garbage))
    held = rt.last_targets[0][[t.name for t in rt.calib.tasks].index("left_wrist")]
    assert rt.stats.held_joints >= 1
    # the held wrist target stays near the robot's hand, far from the garbage position
    assert np.linalg.norm(held - rt.last_targets[0][0]) < 0.6


def test_jump_is_kept_but_a_gap_retakes_the_ground(motion):
    rt = _retargeter(motion)
    dt = 1.0 / motion.fps
    for k in range(10):
        base = rt.step(motion.frame(k))
    # 10 cm jump with no gap: the robot goes up too (scaled), the ground is not re-zeroed
    up = rt.step(_shifted(motion.frame(10), 0.10))
    s = rt.calib.scale[0]
    assert up.root_pos_w[2] - base.root_pos_w[2] == pytest.approx(s * 0.10, abs=0.02)
    # same offset after a 1 s gap: a new take, ground re-taken -> back on the floor
    resets = rt.stats.resets
    t = motion.frame(10).timestamp_s + 1.0
    outs = [rt.step(_shifted(motion.frame(11 + k), 0.10, t + k * dt)) for k in range(8)]
    assert rt.stats.resets == resets + 1
    assert outs[-1].root_pos_w[2] == pytest.approx(base.root_pos_w[2], abs=0.02)


def test_lowpass_blends_by_the_first_order_factor():
    f = PoseLowPass(5.0)
    a = 1 - np.exp(-2 * np.pi * 5.0 * 0.01)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    f(np.zeros(3), q, np.zeros(29), 0.0)
    p, _, j = f(np.ones(3), q, np.ones(29), 0.01)
    np.testing.assert_allclose(p, a)
    np.testing.assert_allclose(j, a)
    f.reset()
    p, _, _ = f(np.full(3, 2.0), q, np.ones(29), 0.01)
    np.testing.assert_allclose(p, 2.0)


def test_lowpass_retargeter_smooths_and_resets_on_backwards_time(motion):
    rt = _retargeter(motion, lowpass_hz=2.0)
    raw = _retargeter(motion)
    for k in range(5):
        a, b = rt.step(motion.frame(k)), raw.step(motion.frame(k))
    a = rt.step(_shifted(motion.frame(5), 0.2))
    b = raw.step(_shifted(motion.frame(5), 0.2))
    assert abs(a.root_pos_w[2] - b.root_pos_w[2]) > 0.05  # lagging behind the jump
    rt.step(_shifted(motion.frame(6), 0.2, t=0.0))  # time went backwards: reset
    assert rt.stats.resets == 1


def _arm_flung(frame, side="Right"):
    """``frame`` with one arm's elbow, wrist and hand moved 0.5 m up and forward (a one-frame jump)."""
    pos = frame.joint_pos_w.copy()
    for name in (f"{side}Elbow", f"{side}Wrist"):
        pos[frame.index(name)] += np.array([0.4, 0.0, 0.5])
    return dataclasses.replace(frame, joint_pos_w=pos)


@pytest.mark.parametrize("max_speed", [0.0, 5.0])
def test_joint_speed_cap_bounds_one_frames_motion(motion, max_speed):
    rt = _retargeter(motion, max_joint_speed=max_speed, max_iterations=8)
    for k in range(10):
        rt.step(motion.frame(k))
    before = rt.step(motion.frame(10)).joint_pos.copy()
    dt = 1.0 / motion.fps
    after = rt.step(_arm_flung(motion.frame(11))).joint_pos
    step = np.abs(after - before).max()
    if max_speed > 0:
        assert step <= max_speed * dt + 1e-6  # the mink VelocityLimit over the frame interval
    else:
        assert step > 5.0 * dt  # uncapped, the same jump moves a joint further than the cap allows


def test_first_frame_is_never_speed_capped(motion):
    # From the rest pose to the first frame the retargeter must move freely (no interval to cap over).
    capped = _retargeter(motion, max_joint_speed=1.0, max_iterations=8).step(motion.frame(0)).joint_pos
    free = _retargeter(motion, max_joint_speed=0.0, max_iterations=8).step(motion.frame(0)).joint_pos
    np.testing.assert_allclose(capped, free, atol=1e-9)
