"""Benchmark figures: per-hand bars and a pose strip (human skeleton beside robot hands)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from teleopit_envs.hands.keypoints import FINGER_JOINTS, FINGERS, KEYPOINT_INDEX
from teleopit_envs.hands.kinematics import HandKinematics


def _chains() -> list[list[int]]:
    return [[0] + [KEYPOINT_INDEX[f"{f}_{j}"] for j in FINGER_JOINTS[f]] for f in FINGERS]


def plot_bars(results: dict, out: Path) -> Path:
    """E_dir and E_dist per hand and method."""
    hands = list(results["hands"])
    methods = sorted({m for rows in results["hands"].values() for m in rows})
    fig = Figure(figsize=(15, 4))  # no pyplot: no global backend to choose, nothing to close
    axes = fig.subplots(1, 3)
    for ax, key, label in zip(axes, ("e_dir_deg", "e_dist_mm", "solve_ms_mean"),
                              ("E_dir (deg)", "E_dist (mm)", "solve mean (ms)")):  # fmt: skip
        width = 0.8 / max(1, len(methods))
        for i, m in enumerate(methods):
            vals = [results["hands"][h].get(m, {}).get(key, np.nan) for h in hands]
            ax.bar(np.arange(len(hands)) + i * width, vals, width, label=m)
        ax.set_xticks(np.arange(len(hands)) + 0.4 - width / 2, hands, rotation=45, ha="right", fontsize=7)
        ax.set_title(label)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path = out / "bars.png"
    fig.savefig(path, dpi=100)
    return path


def plot_pose_strip(
    frames_w: np.ndarray, kins: dict[str, HandKinematics], solutions: dict[str, np.ndarray],
    out: Path, num: int = 4,
) -> Path:  # fmt: skip
    """Human skeleton (top row) above each hand's retargeted keypoint skeleton, a few frames.

    Args:
        frames_w: ``(T, 21, 3)`` human wrist-frame keypoints.
        kins: hand name -> kinematics.
        solutions: hand name -> ``(T, nq)`` full configurations from ``ours``.
    """
    idx = np.linspace(0, len(frames_w) - 1, num).astype(int)
    rows = 1 + len(kins)
    fig = Figure(figsize=(2.2 * num, 2.2 * rows))
    axes = fig.subplots(rows, num, squeeze=False)
    for c, t in enumerate(idx):
        skeletons = [("human", frames_w[t])]
        for name, kin in kins.items():
            q = kin.coupling.reduce(solutions[name][t])
            skeletons.append((name, kin.points(q)))
        for r, (name, pts) in enumerate(skeletons):
            ax = axes[r][c]
            for chain in _chains():
                p = pts[chain]
                p = p[np.all(np.isfinite(p), axis=1)]
                ax.plot(p[:, 0], p[:, 1], "-o", ms=2, lw=1)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if c == 0:
                ax.set_ylabel(name, fontsize=6)
            if r == 0:
                ax.set_title(f"frame {t}", fontsize=7)
    fig.tight_layout()
    path = out / "pose_strip.png"
    fig.savefig(path, dpi=100)
    return path
