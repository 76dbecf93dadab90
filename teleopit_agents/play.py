"""``teleopit play --policy P --clip C [--video out.mp4]``: a policy tracking a clip, robot beside a translucent reference."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import gymnasium as gym
import imageio
import numpy as np

import teleopit_envs  # noqa: F401 - registers the Teleopit/* Gymnasium ids (and sets up headless GL first)
from teleopit_agents.policy import PolicyFileError, TrackingPolicy
from teleopit_agents.safe_load import UnsafePolicyFileError
from teleopit_envs.motion.dataset import load_motions
from teleopit_envs.motion.errors import MotionFileError
from teleopit_envs.tracking.terminations import CAUSES


def rollout(
    policy_path: str | Path,
    clip_path: str | Path | None,
    seconds: float = 10.0,
    start_s: float = 0.0,
    video: Path | None = None,
    fps_video: int = 25,
) -> dict:
    """Run the exported policy in eval mode from the reference state at ``start_s``; returns survival facts."""
    policy = TrackingPolicy.load(policy_path)
    env_id = "Teleopit/G1Track-v0" if policy.use_history else "Teleopit/G1Track-NoHistory-v0"
    motions = str(clip_path) if clip_path is not None else "builtin"
    env = gym.make(env_id, motions=motions, eval=True, render_mode="rgb_array" if video else None)
    obs, info = env.reset(seed=0, options={"clip": 0, "time": start_s})
    frames, steps, cause = [], 0, 0
    every = max(1, int(round(50 / fps_video)))
    for k in range(int(seconds * 50)):
        action = policy.act_from_env_obs(obs)
        obs, _, terminated, truncated, info = env.step(action.astype(np.float32))
        steps += 1
        if video is not None and k % every == 0:
            frames.append(env.render())
        if terminated or truncated:
            cause = info["termination_cause"]
            break
    if video is not None and frames:
        video.parent.mkdir(parents=True, exist_ok=True)
        imageio.mimwrite(video, frames, fps=fps_video, codec="libx264", macro_block_size=8)
    env.close()
    return {"steps": steps, "seconds": steps / 50.0, "termination": CAUSES.get(int(cause), str(cause)), "clip": motions}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="teleopit play", description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=Path("assets/policies/g1track.pt"))
    parser.add_argument("--clip", type=Path, default=None, help="a motion file (default: the built-in clips)")
    parser.add_argument("--start", type=float, default=0.0, help="start time in the clip (s)")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--video", type=Path, default=None, help="write an MP4 instead of only printing")
    args = parser.parse_args(argv)
    try:
        if args.clip is not None:  # refuse a bad clip before the policy and the env are built
            load_motions(str(args.clip))
        result = rollout(args.policy, args.clip, args.seconds, args.start, args.video)
    except (MotionFileError, PolicyFileError, UnsafePolicyFileError, OSError) as exc:
        print(f"teleopit play: {exc}", file=sys.stderr)
        return 2
    print(f"{result['clip']}: tracked {result['seconds']:.2f} s ({result['steps']} steps), ended by {result['termination']}")
    if args.video:
        print(f"video: {args.video}")
    return 0
