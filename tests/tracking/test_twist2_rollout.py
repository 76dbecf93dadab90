"""Behaviour: TWIST2's released tracker holds a shared PICO walk for 10 s in our sim (FACTS.md's numbers are the check).

Needs the shared data (the ONNX and the walk stay in ``TELEOPIT_DATA``); skipped without it.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("onnxruntime")


def rollout(policy_name: str, clip_file: str, seconds: float = 10.0):
    """(mean |q - q_ref| over the rollout, max pelvis height error, first termination cause or None)."""
    from benchmarks.bench_tracking import Twist2Controller
    from teleopit_agents.policy import load_policy
    from teleopit_envs.motion.loaders import load_motion
    from teleopit_envs.paths import require_data
    from teleopit_envs.tracking.config import TerminationCfg
    from teleopit_envs.tracking.contract import cfg_from_contract
    from teleopit_envs.tracking.core import TrackingCore
    from teleopit_envs.tracking.terminations import termination_cause

    policy = load_policy(policy_name)
    core = TrackingCore(1, cfg_from_contract(policy.contract, eval=True), [load_motion(require_data(clip_file))])
    core.reset(np.array([0]), clip=np.array([0]), time=np.array([0.0]))
    controller = Twist2Controller(policy)
    controller.reset(core)
    errors, heights, cause = [], [], None
    for _ in range(round(seconds / core.cfg.control_dt)):
        core.step(controller({}, core))
        robot, ref = core.robot_state(), core.reference()
        errors.append(np.abs(robot.joint_pos - ref.joint_pos).mean())
        heights.append(abs(robot.body_pos_w[0, 0, 2] - ref.body_pos_w[0, 0, 2]))
        c = int(termination_cause(robot, ref, TerminationCfg())[0])
        cause = cause or (c if c else None)
    return float(np.mean(errors)), float(np.max(heights)), cause


@pytest.mark.parametrize(
    "clip", ["motions/g1_twist2_pico_pkl/0807_yanjie_walk_001.pkl", "motions/g1_twist2_pico_pkl/0807_yanjie_walk_003.pkl"]
)
def test_twist2_holds_a_pico_walk_for_10_s_on_our_g1(data_root, clip):
    err, height, cause = rollout("twist2", clip)
    assert cause is None  # no termination under our rules (tilt reading, end effectors included)
    assert err < 0.1  # FACTS.md: 0.059 rad on both walks with TWIST2's own runner
    assert height < 0.1  # FACTS.md: 0.038 / 0.055 m


def test_twist2_on_its_own_xml_matches_facts(data_root):
    err, height, cause = rollout("twist2-xml", "motions/g1_twist2_pico_pkl/0807_yanjie_walk_001.pkl")
    assert cause is None and abs(err - 0.059) < 0.01 and height < 0.06
