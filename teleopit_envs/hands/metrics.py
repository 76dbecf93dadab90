"""Retargeting quality metrics (paper's definitions), shared by the benchmark and the env.

Per frame, with robot keypoints ``P`` and human keypoints ``H`` in their wrist frames and
hand sizes ``L = ||p_middle_mcp - p_wrist||``:

* ``E_dir``: mean over fingers of ``∠(P_tip - P_base, H_tip - H_base)`` (deg);
* ``E_key``: mean over fingertips of ``||P_tip / L_R - H_tip / L_H||``;
* ``E_dist``: mean over thumb->{index, middle, ring, little} of ``|d_R - d_H|`` (mm), and
  ``|d_R / L_R - d_H / L_H|`` (normalised);
* ``E_frame``: geodesic angle ``arccos((tr(R_Rᵀ R_H) - 1)/2)`` between the Gram-Schmidt thumb
  frames (deg);
* pinch closure: among (frame, pair) with ``d_H < 2 cm``, the share with ``d_R < 2 cm``;
* jitter: mean ``||q̄_t - q̄_{t-1}||`` (rad);
* E_dist split (:func:`distance_split`): the (frame, pair) terms of E_dist where the human
  pinches (``d_H`` under the objective's 4 cm activation radius) and in free motion, each
  pair's share of the whole, the signed mean ``d_R - d_H`` and, in free motion, the error
  left against the size-scaled human distance ``d_H L_R / L_H``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teleopit_envs.hands.keypoints import BASE_INDEX, FINGERS, KEYPOINT_INDEX, TIP_INDEX
from teleopit_envs.hands.objective import PINCH_FINGERS, thumb_frame_axes

PINCH_CLOSED_M = 0.02


@dataclass(frozen=True)
class FrameMetrics:
    """Metrics of one frame (NaN where undefined)."""

    e_dir_deg: float
    e_key: float
    e_dist_mm: float
    e_dist_norm: float
    e_frame_deg: float
    pinch_human: np.ndarray  # (4,) human thumb-tip distances (m), NaN for absent fingers
    pinch_robot: np.ndarray  # (4,) robot thumb-tip distances (m)
    size_robot: float = float("nan")  # L_R = ||middle MCP - wrist|| (m)
    size_human: float = float("nan")  # L_H


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _size(p: np.ndarray) -> float:
    return float(np.linalg.norm(p[KEYPOINT_INDEX["middle_mcp"]] - p[KEYPOINT_INDEX["wrist"]]))


def thumb_frame(points: np.ndarray, idx: tuple[int, int, int]) -> np.ndarray:
    """Rotation ``[e_p, e_s, e_p × e_s]`` of the Gram-Schmidt thumb frame."""
    e_p, e_s = thumb_frame_axes(points, idx)
    return np.stack([e_p, e_s, np.cross(e_p, e_s)], axis=1)


def frame_metrics(
    robot: np.ndarray, human: np.ndarray,
    frame_idx: tuple[int, int, int] = (1, 2, 5),
) -> FrameMetrics:  # fmt: skip
    """Metrics of one frame.

    Args:
        robot: ``(21, 3)`` robot keypoints in its canonical wrist frame (NaN rows: absent).
        human: ``(21, 3)`` human keypoints in the wrist frame.
        frame_idx: keypoints (origin, primary, secondary) of the thumb frame.
    """
    fingers = [f for f in FINGERS if np.all(np.isfinite(robot[TIP_INDEX[f]]))]
    tips = np.array([TIP_INDEX[f] for f in fingers])
    bases = np.array([BASE_INDEX[f] for f in fingers])
    e_dir = float(np.mean(_angle_deg(robot[tips] - robot[bases], human[tips] - human[bases])))
    lr, lh = _size(robot), _size(human)
    wr, wh = robot[0], human[0]
    e_key = float(np.mean(np.linalg.norm((robot[tips] - wr) / lr - (human[tips] - wh) / lh, axis=1)))
    t = TIP_INDEX["thumb"]
    pin_h = np.array([np.linalg.norm(human[t] - human[TIP_INDEX[f]]) for f in PINCH_FINGERS])
    pin_r = np.array([np.linalg.norm(robot[t] - robot[TIP_INDEX[f]]) for f in PINCH_FINGERS])
    ok = np.isfinite(pin_r)
    e_dist = float(np.mean(np.abs(pin_r[ok] - pin_h[ok]))) * 1000.0
    e_dist_n = float(np.mean(np.abs(pin_r[ok] / lr - pin_h[ok] / lh)))
    rel = thumb_frame(robot, frame_idx).T @ thumb_frame(human, frame_idx)
    e_frame = float(np.degrees(np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0))))
    return FrameMetrics(e_dir, e_key, e_dist, e_dist_n, e_frame, pin_h, np.where(ok, pin_r, np.nan), lr, lh)


def distance_split(
    pinch_human: np.ndarray, pinch_robot: np.ndarray, size_robot: np.ndarray, size_human: np.ndarray,
    radius: float = 0.04,
) -> dict[str, float]:  # fmt: skip
    """Where E_dist comes from: its (frame, pair) terms split at the activation radius.

    E_dist is the mean over frames of the mean over present pairs of ``|d_R - d_H|``; with
    the same pairs in every frame that is the mean over all (frame, pair) terms, so
    ``e_dist_mm == pinch_contrib_mm + free_contrib_mm`` (each part's sum over all terms).

    Args:
        pinch_human, pinch_robot: ``(T, 4)`` thumb-to-finger distances (m), NaN: absent.
        size_robot, size_human: ``(T,)`` hand sizes ``L`` (m).
        radius: a term is "pinch" where ``d_H < radius`` (the objective's activation radius).

    Returns:
        ``pinch_share`` (share of terms), ``e_dist_pinch_mm`` / ``e_dist_free_mm`` (mean
        ``|d_R - d_H|`` over each part), ``pinch_contrib_mm`` / ``free_contrib_mm`` (sum over
        the part / all terms), ``signed_pinch_mm`` / ``signed_free_mm`` (mean ``d_R - d_H``),
        ``e_dist_free_scaled_mm`` (free part, mean ``|d_R - d_H L_R / L_H|``),
        ``free_best_scale`` (least-squares ``s`` of ``d_R ≈ s d_H`` over the free part) and
        ``e_dist_free_best_scale_mm`` (free part, mean ``|d_R - s d_H|``: what is left once
        any uniform hand size is allowed for),
        ``pinch_frames_share`` (frames with any pair under the radius), ``size_ratio`` (mean
        ``L_R / L_H``). NaN where a part is empty.
    """
    ph, pr = np.asarray(pinch_human, float), np.asarray(pinch_robot, float)
    ok = np.isfinite(ph) & np.isfinite(pr)
    ratio = (np.asarray(size_robot, float) / np.asarray(size_human, float))[:, None] * np.ones_like(ph)
    err = np.abs(pr - ph) * 1000.0
    signed = (pr - ph) * 1000.0
    scaled = np.abs(pr - ph * ratio) * 1000.0
    pinch = ok & (ph < radius)
    free = ok & ~pinch
    n = int(ok.sum())

    def mean(x: np.ndarray, m: np.ndarray) -> float:
        return float(np.mean(x[m])) if m.any() else float("nan")

    s_best = float(np.sum(pr[free] * ph[free]) / np.sum(ph[free] ** 2)) if free.any() else float("nan")
    return {
        "pinch_radius_m": float(radius),
        "pinch_share": float(pinch.sum() / n) if n else float("nan"),
        "pinch_frames_share": float(np.mean(pinch.any(axis=1))),
        "e_dist_pinch_mm": mean(err, pinch),
        "e_dist_free_mm": mean(err, free),
        "pinch_contrib_mm": float(err[pinch].sum() / n) if n else float("nan"),
        "free_contrib_mm": float(err[free].sum() / n) if n else float("nan"),
        "signed_pinch_mm": mean(signed, pinch),
        "signed_free_mm": mean(signed, free),
        "e_dist_free_scaled_mm": mean(scaled, free),
        "free_best_scale": s_best,
        "e_dist_free_best_scale_mm": mean(np.abs(pr - s_best * ph) * 1000.0, free),
        "size_ratio": float(np.mean(ratio[:, 0])),
    }


def summarize(frames: list[FrameMetrics], qbar: np.ndarray | None = None, pinch_radius: float = 0.04) -> dict[str, float]:
    """Means over frames, pinch closure rate, jitter and the E_dist split (``dist_split``).

    Args:
        frames: per-frame metrics.
        qbar: ``(T, nq)`` robot configurations, for the jitter.
        pinch_radius: where :func:`distance_split` puts the pinch / free boundary.
    """
    out = {
        "e_dir_deg": float(np.mean([f.e_dir_deg for f in frames])),
        "e_key": float(np.mean([f.e_key for f in frames])),
        "e_dist_mm": float(np.mean([f.e_dist_mm for f in frames])),
        "e_dist_norm": float(np.mean([f.e_dist_norm for f in frames])),
        "e_frame_deg": float(np.mean([f.e_frame_deg for f in frames])),
    }
    ph = np.array([f.pinch_human for f in frames])
    pr = np.array([f.pinch_robot for f in frames])
    pinched = (ph < PINCH_CLOSED_M) & np.isfinite(pr)
    out["pinch_events"] = int(pinched.sum())
    out["pinch_closure_rate"] = float(np.mean(pr[pinched] < PINCH_CLOSED_M)) if pinched.any() else float("nan")
    sr = np.array([f.size_robot for f in frames])
    sh = np.array([f.size_human for f in frames])
    if np.all(np.isfinite(sr)) and np.all(np.isfinite(sh)):
        out["dist_split"] = distance_split(ph, pr, sr, sh, pinch_radius)  # type: ignore[assignment]
    if qbar is not None and len(qbar) > 1:
        out["jitter_rad"] = float(np.mean(np.linalg.norm(np.diff(qbar, axis=0), axis=1)))
    return out


def timing_stats(solve_s: np.ndarray, duplicate: np.ndarray) -> dict[str, float]:
    """Solve-time statistics (ms) over frames whose input changed; duplicates reported apart.

    ``solve_ms_mean_all_frames``: the mean over every frame, duplicates included (the paper's
    "mean solve time" over its recording); the others cover changed frames only.
    """
    t = np.asarray(solve_s)[~np.asarray(duplicate)] * 1000.0
    d = np.asarray(solve_s)[np.asarray(duplicate)] * 1000.0
    return {
        "solve_ms_mean_all_frames": float(np.mean(np.asarray(solve_s))) * 1000.0,
        "solve_ms_mean": float(np.mean(t)),
        "solve_ms_median": float(np.median(t)),
        "solve_ms_p95": float(np.percentile(t, 95)),
        "solve_ms_max": float(np.max(t)),
        "frames": len(solve_s),
        "duplicates": int(np.sum(duplicate)),
        "duplicate_solve_ms_mean": float(np.mean(d)) if len(d) else float("nan"),
    }
