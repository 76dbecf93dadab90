"""Score retargeters through ``Teleopit/HandRetarget-v0`` on a recording, and the learned one against the optimiser.

Each method acts in the env (its ``q`` as the env's action, ``q_to_action``) on every frame of the
recording; per method: mean reward, mean E_dir / E_dist from the env's ``info``, and for every method
but the reference the mean and p95 of ``|q - q_ref|`` (rad, independent joints) against the reference's
solutions on the same frames.

Example (the benchmark's evaluation recording, never trained on)::

    python -m teleopit_envs.hands.learned_eval --hand linkerhand_l6_right --methods ours,learned
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from teleopit_envs import paths
from teleopit_envs.hands.env import HandRetargetEnv
from teleopit_envs.hands.methods import make_method
from teleopit_envs.hands.mirror import load_hand_or_mirror
from teleopit_envs.hands.recordings import load_recording


def env_scores(hand: str, keypoints: np.ndarray, methods: list[str]) -> dict[str, dict[str, float]]:
    """Per method: ``reward``, ``e_dir_deg``, ``e_dist_mm`` (env means), ``dq_mean`` / ``dq_p95`` vs the first."""
    env = HandRetargetEnv(load_hand_or_mirror(hand), recording=keypoints)
    out: dict[str, dict[str, float]] = {}
    qs: dict[str, np.ndarray] = {}
    for name in methods:
        solver = make_method(name, env.hand)
        obs, _ = env.reset()
        rew, e_dir, e_dist, q_all = [], [], [], []
        for _ in range(len(env.frames_w)):
            q = solver.retarget(obs["keypoints"]).q
            obs, r, _, _, info = env.step(env.q_to_action(q))
            rew.append(r)
            e_dir.append(info["e_dir_deg"])
            e_dist.append(info["e_dist_mm"])
            q_all.append(q)
        qs[name] = np.array(q_all)
        out[name] = {"reward": float(np.mean(rew)), "e_dir_deg": float(np.nanmean(e_dir)), "e_dist_mm": float(np.nanmean(e_dist))}
        if name != methods[0]:
            dq = np.abs(qs[name] - qs[methods[0]])
            out[name]["dq_mean_rad"], out[name]["dq_p95_rad"] = float(dq.mean()), float(np.percentile(dq, 95))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m teleopit_envs.hands.learned_eval", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    p.add_argument("--hand", default="linkerhand_l6_right")
    p.add_argument("--methods", default="ours,learned", help="comma list; the first is the reference for |q - q_ref|")
    p.add_argument("--recording", default=None, help="default: the benchmark's hand_recordings/human_joint_right.pkl")
    args = p.parse_args(argv)
    rec = load_recording(args.recording or paths.require_data("hand_recordings/human_joint_right.pkl"))
    scores = env_scores(args.hand, rec.keypoints, [m.strip() for m in args.methods.split(",") if m.strip()])
    print(json.dumps({"recording": str(rec.source), "frames": len(rec.keypoints), "hand": args.hand, "scores": scores}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
