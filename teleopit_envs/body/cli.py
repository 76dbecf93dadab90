"""Command lines: ``teleopit retarget-body`` and ``teleopit bench body-retarget`` (thin argparse layers)."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from teleopit_envs.body.bench import run_benchmark
from teleopit_envs.body.bvh import load_bvh
from teleopit_envs.body.errors import BodyInputError
from teleopit_envs.body.mapping import load_mapping
from teleopit_envs.body.offline import retarget_motion
from teleopit_envs.body.retargeter import RetargetConfig
from teleopit_envs.motion.clip import save_clip


def _retarget_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="teleopit retarget-body", description="Retarget a human BVH take to a G1 clip (.npz).")
    p.add_argument("input", help="BVH file")
    p.add_argument("--out", required=True, help="output clip (.npz, the project's clip format)")
    p.add_argument("--fps", type=float, default=50.0, help="output frame rate (default 50)")
    p.add_argument("--mapping", default="xsens", help="skeleton mapping: a name in assets/body or a .toml path (default xsens)")
    p.add_argument("--height", type=float, default=None, help="actor height in m (default: from the rest pose)")
    p.add_argument("--iterations", type=int, default=4, help="IK iterations per frame (default 4)")
    p.add_argument("--lowpass-hz", type=float, default=0.0, help="output low-pass cut-off, 0 = off (default)")
    p.add_argument("--json", action="store_true", help="print the report as JSON (last stdout line)")
    return p


def retarget_main(argv: list[str] | None = None) -> int:
    """``teleopit retarget-body INPUT.bvh --out clip.npz [--fps 50]``; returns the exit code."""
    args = _retarget_parser().parse_args(argv)

    try:
        if args.fps <= 0:
            raise BodyInputError(f"--fps must be > 0, got {args.fps}")
        mapping = load_mapping(args.mapping)
        motion = load_bvh(args.input, mapping.up_axis, mapping.unit_scale)
        config = RetargetConfig(max_iterations=args.iterations, lowpass_hz=args.lowpass_hz)
        result = retarget_motion(motion, mapping, config, human_height=args.height, fps=args.fps)
        c = result.clip
        for field in ("root_pos", "root_quat_wxyz", "joint_pos"):  # never write NaN into a clip
            bad = ~np.isfinite(getattr(c, field)).all(axis=1)
            if bad.any():
                raise BodyInputError(
                    f"{args.input}: the retargeted clip holds NaN/inf in field {field} from frame "
                    f"{int(np.argmax(bad))} ({int(bad.sum())} frames); nothing written"
                )
    except (BodyInputError, ValueError, FileNotFoundError) as exc:
        msg = str(exc) if str(args.input) in str(exc) else f"{args.input}: {exc}"
        print(f"teleopit retarget-body: error: {msg}", file=sys.stderr)
        return 2
    path = save_clip(result.clip, args.out)
    print(f"wrote {path} ({result.clip.num_frames} frames, {result.clip.fps:g} fps; human height {result.human_height:.2f} m)")
    for line in result.report.lines():
        print(line)
    if args.json:
        print(json.dumps(result.report.as_dict()))
    return 0


def bench_main(argv: list[str] | None = None) -> int:
    """``teleopit bench body-retarget [--json]``; returns the exit code."""
    p = argparse.ArgumentParser(
        prog="teleopit bench body-retarget",
        description="Frames/s (one core) and quality at each IK iteration budget, on the shared Xsens take.",
    )
    p.add_argument("--json", action="store_true", help="print the results as JSON (last stdout line; key frames_per_s)")
    p.add_argument("--budgets", default="1,2,4,8", help="comma-separated IK iteration budgets (default 1,2,4,8)")
    p.add_argument("--frames", type=int, default=None, help="retarget only the first N frames (default: all)")
    p.add_argument("--input", default=None, help="BVH file (default: the shared Xsens take)")
    args = p.parse_args(argv)

    try:
        budgets = tuple(int(b) for b in args.budgets.split(","))
        result = run_benchmark(budgets, args.frames, args.input)
    except (BodyInputError, ValueError, FileNotFoundError) as exc:
        print(f"teleopit bench body-retarget: error: {exc}", file=sys.stderr)
        return 2
    for line in result["table"]:
        print(line)
    if args.json:
        print(json.dumps({k: v for k, v in result.items() if k != "table"}))
    else:
        print(f"frames_per_s: {result['frames_per_s']:.0f} (budget {result['budget']}; goal {result['goal_frames_per_s']})")
    return 0
