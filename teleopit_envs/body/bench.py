"""The body-retargeting benchmark: speed and quality per IK iteration budget, on one core.

For each budget the whole take (or its first ``frames``) is retargeted from scratch; the headline
``frames_per_s`` is the fastest budget meeting the quality bar (0 joint-limit violations, foot
penetration < 1 cm), or the largest budget when none does.
"""

from __future__ import annotations

import os
from pathlib import Path

from teleopit_envs.body.bvh import load_bvh
from teleopit_envs.body.mapping import load_mapping
from teleopit_envs.body.offline import default_bvh_path, retarget_motion
from teleopit_envs.body.retargeter import RetargetConfig

GOAL_FRAMES_PER_S = 300.0
MAX_PENETRATION_CM = 1.0


def _one_core() -> None:
    """Pin to one CPU where the OS allows it (the goal is stated for one core)."""
    if hasattr(os, "sched_setaffinity"):
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[0]})


def run_benchmark(budgets: tuple[int, ...] = (1, 2, 4, 8), frames: int | None = None, path: str | Path | None = None) -> dict:
    """Run the benchmark; returns a JSON-ready dict (``frames_per_s``, ``budget``, ``runs``, ``table``)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    _one_core()
    mapping = load_mapping("xsens")
    bvh = Path(path) if path else default_bvh_path()
    motion = load_bvh(bvh, mapping.up_axis, mapping.unit_scale)
    runs = []
    table = [
        f"{'budget':>6} {'frames/s':>9} {'iters/frame':>11} {'limit viol.':>11} {'penetr. cm':>10} {'skate cm/s':>10} {'kp err cm':>9}"
    ]
    for b in budgets:
        res = retarget_motion(motion, mapping, RetargetConfig(max_iterations=b), max_frames=frames)
        r = res.report
        row = {"budget": b, "iterations_per_frame": res.stats.iterations / max(res.stats.frames_out, 1), **r.as_dict()}
        runs.append(row)
        table.append(
            f"{b:>6} {r.frames_per_s:>9.0f} {row['iterations_per_frame']:>11.2f} {r.joint_limit_violations:>11} "
            f"{r.max_foot_penetration_cm:>10.2f} {r.foot_skate_cm_per_s:>10.2f} {r.mean_keypoint_error_cm:>9.2f}"
        )
    ok = [r for r in runs if r["joint_limit_violations"] == 0 and r["max_foot_penetration_cm"] < MAX_PENETRATION_CM]
    best = max(ok, key=lambda r: r["frames_per_s"]) if ok else runs[-1]
    return {
        "benchmark": "body-retarget",
        "input": str(bvh),
        "frames": runs[0]["frames"],
        "frames_per_s": best["frames_per_s"],
        "budget": best["budget"],
        "meets_quality": bool(ok),
        "goal_frames_per_s": GOAL_FRAMES_PER_S,
        "runs": runs,
        "table": table,
    }
