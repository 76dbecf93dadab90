"""The shipped teleop policy holds the builtin replayed operator (the main job's motion) in the env.

Deterministic (eval mode, no noise or pushes), so it checks the shipped file, not the machine's timing:
every 10 s window of the operator clip (`assets/motions/teleop/operator_builtin.npz`, in the policy's
training set) on the teleop G1 (hands + neck mount) must reach the time limit, and the no-policy baselines
must not (an independent check that the windows are not trivially held).
"""

from __future__ import annotations

import json

import pytest

from teleopit_envs.paths import ASSETS_DIR

POLICY = ASSETS_DIR / "policies" / "g1track_teleop.pt"
CLIP = ASSETS_DIR / "motions" / "teleop" / "operator_builtin.npz"


@pytest.mark.skipif(not POLICY.exists(), reason=f"{POLICY} not shipped")
def test_teleop_policy_holds_every_operator_window(tmp_path):
    from benchmarks.bench_tracking import main

    out = tmp_path / "bench"
    assert main(["--policy", str(POLICY), "--motions", str(CLIP), "--subset", "operator", "--stride", "2",
                 "--model", "with-hands", "--out", str(out), "--no-progress", "--threads", "1"]) == 0  # fmt: skip
    res = json.loads((out / "results.json").read_text())
    for table in (res["subsets"]["operator"], res["with_hands"]["operator"]):
        ours = table[POLICY.stem]
        assert ours["windows"] == 5 and ours["sr"] == 1.0, ours
        assert ours["mpjpe_m"] < 0.10
        assert table["zero_action"]["sr"] == 0.0 and table["pd_replay"]["sr"] == 0.0
