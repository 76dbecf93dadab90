"""The hand-retargeting benchmark: every method on every hand, same frames, same metrics.

Solve time is the solver call alone, after an untimed warm-up pass (the first
``WARMUP_FRAMES`` frames, or the whole recording with ``warmup="pass"``, as the paper
measures); ``solve_ms_mean_all_frames`` is the mean over every frame (the paper's figure),
the other statistics cover frames whose input changed (exact duplicates counted apart).

``--hands paper`` (:data:`PAPER_HANDS`, :func:`paper_markdown`): the paper's three hand tables
(cross-hand, distance ablation on L20, thumb-frame ablation on L20) with its published rows
from ``paper_tables.json`` (data root) beside ours and the ratio ours / published per cell.
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from teleopit_envs import paths
from teleopit_envs.hands.keypoints import KEYPOINT_INDEX, match_side, to_wrist_frame
from teleopit_envs.hands.methods import MethodUnavailable, make_method
from teleopit_envs.hands.metrics import frame_metrics, summarize, timing_stats
from teleopit_envs.hands.model import HandModel
from teleopit_envs.hands.objective import ObjectiveWeights
from teleopit_envs.hands.retargeter import SolverSettings

WARMUP_FRAMES = 30
PINCH_SPLIT_M = 0.04  # E_dist split: the reference activation radius, whatever a run's weights say

# the paper's hand keys (paper_tables.json) -> our configs
PAPER_HANDS: dict[str, str] = {
    "dex5": "unitree_dex5_right",
    "inspire_dfq": "inspire_dfq_right",
    "linkerhand_l20": "linkerhand_l20_right",
    "linkerhand_l6": "linkerhand_l6_right",
    "rohand": "oymotion_rohand_right",
    "sharpa_wave": "sharpa_wave_right",
}
PAPER_HAND_LABELS: dict[str, str] = {
    "dex5": "Dex5", "inspire_dfq": "Inspire DFQ", "linkerhand_l20": "LinkerHand L20",
    "linkerhand_l6": "LinkerHand L6", "rohand": "RoHand", "sharpa_wave": "Sharpa Wave",
}  # fmt: skip
# the paper's ablation rows -> our methods (None: no counterpart here, said so in the table)
PAPER_ABLATIONS: dict[str, tuple[str, dict[str, str | None]]] = {
    "hands_distance_ablation": ("Distance-objective ablation", {"no_distance": "ours-no-dist", "full": "ours"}),
    "hands_frame_ablation": ("Thumb-frame-objective ablation", {"no_frame": "ours-no-frame", "full": "ours"}),
}
PAPER_ROW_LABELS = {"no_distance": "w/o distance", "no_frame": "w/o frame", "full": "full"}
# paper column -> (our result key, header)
PAPER_COLUMNS: dict[str, tuple[str, str]] = {
    "active": ("active", "active"),
    "passive": ("passive", "passive"),
    "e_dir_deg": ("e_dir_deg", "E_dir deg"),
    "e_key": ("e_key", "E_key"),
    "e_dist_mm": ("e_dist_mm", "E_dist mm"),
    "e_frame_deg": ("e_frame_deg", "E_frame deg"),
    "solve_ms_mean": ("solve_ms_mean_all_frames", "mean solve ms"),
}
_CROSS_COLUMNS = ("active", "passive", "e_dir_deg", "e_key", "e_dist_mm", "solve_ms_mean")
_ABLATION_COLUMNS = {
    "hands_distance_ablation": ("e_dist_mm", "e_dir_deg", "e_key", "solve_ms_mean"),
    "hands_frame_ablation": ("e_frame_deg", "e_dir_deg", "e_key", "solve_ms_mean"),
}
PAPER_METHODS: tuple[str, ...] = ("ours", "ours-no-dist", "ours-no-frame")
PAPER_ABLATION_HAND = "linkerhand_l20_right"


def load_paper_tables(path: Path | None = None) -> dict | None:
    """The paper's published tables (``paper_tables.json`` in the data root), or None if absent."""
    if path is None:
        root = paths.data_root()
        if root is None:
            return None
        path = Path(root) / "paper_tables.json"
    path = Path(path)
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def prepare_frames(keypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wrist-frame keypoints and the exact-duplicate mask (frame equal to its predecessor)."""
    kp = np.asarray(keypoints, dtype=float)
    dup = np.zeros(len(kp), dtype=bool)
    dup[1:] = np.all(kp[1:] == kp[:-1], axis=(1, 2))
    return np.stack([to_wrist_frame(k) for k in kp]), dup


def run_method(
    method: str, hand: HandModel, frames_w: np.ndarray, duplicate: np.ndarray,
    weights: ObjectiveWeights | None = None, settings: SolverSettings | None = None,
    warmup: int | str = WARMUP_FRAMES,
) -> tuple[dict[str, float], np.ndarray]:  # fmt: skip
    """Run one method over the frames; returns its summary row and ``(T, nq)`` solutions.

    ``warmup``: untimed frames solved first (then the method is reset), or ``"pass"``: one
    untimed pass over every frame.
    """
    solver = make_method(method, hand, weights, settings)
    n_warm = len(frames_w) if warmup == "pass" else int(warmup)
    for kp in frames_w[:n_warm]:
        solver.retarget(kp)
    solver.reset()
    fm, solve_s, qbar = [], [], []
    frame_idx = solver.kin.hand.config.thumb_frame

    fidx = tuple(KEYPOINT_INDEX[k] for k in frame_idx)
    for kp in frames_w:
        res = solver.retarget(kp)
        solve_s.append(res.solve_s)
        qbar.append(res.qbar)
        fm.append(frame_metrics(solver.kin.points(res.q), kp, fidx))  # type: ignore[arg-type]
    qbar_arr = np.array(qbar)
    row = summarize(fm, qbar_arr, pinch_radius=PINCH_SPLIT_M)
    row.update(timing_stats(np.array(solve_s), duplicate))
    cpl = solver.kin.coupling
    row["active"], row["passive"] = int(cpl.n), int(cpl.nq - cpl.n)
    return row, qbar_arr


def machine_info() -> dict[str, object]:
    """Where the numbers were measured."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "blas_threads_env": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")},
        "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


def run_benchmark(
    hands: list[HandModel], methods: list[str], keypoints: np.ndarray,
    weights: ObjectiveWeights | None = None, settings: SolverSettings | None = None,
    log=print, human_side: str | None = None, warmup: int | str = WARMUP_FRAMES,
    methods_for: dict[str, list[str]] | None = None,
) -> tuple[dict, dict[str, dict[str, np.ndarray]]]:  # fmt: skip
    """All methods on all hands. Returns ``results`` (JSON-able) and the solutions.

    ``human_side`` (``"right"`` / ``"left"``, where the recording says which hand it is):
    each hand follows ``match_side(keypoints, human_side, hand side)``, i.e. the recording
    mirrored for a hand of the other side. ``None`` (unknown): every hand gets it as it is.
    ``warmup``: see :func:`run_method`. ``methods_for``: per-hand method lists overriding
    ``methods`` (``--hands paper`` runs the ablations on L20 alone, as the paper does).
    """
    results_load_before = machine_info()["load_average"]
    weights = weights or ObjectiveWeights()
    settings = settings or SolverSettings()
    prepared: dict[bool, tuple[np.ndarray, np.ndarray]] = {}
    mirrored: list[str] = []
    results: dict = {"hands": {}, "skipped": {}}
    solutions: dict[str, dict[str, np.ndarray]] = {}
    for hand in hands:
        mirror = human_side is not None and human_side != hand.config.side
        if mirror not in prepared:
            kp = match_side(keypoints, human_side, hand.config.side) if human_side is not None else keypoints
            prepared[mirror] = prepare_frames(kp)
        frames_w, dup = prepared[mirror]
        if mirror:
            mirrored.append(hand.name)
        results["hands"][hand.name] = {}
        solutions[hand.name] = {}
        for method in (methods_for or {}).get(hand.name, methods):
            try:
                row, qbar = run_method(method, hand, frames_w, dup, weights, settings, warmup)
            except MethodUnavailable as err:
                results["skipped"].setdefault(method, {})[hand.name] = str(err)  # {method: {hand: reason}}
                log(f"  skip {method}: {err}")
                continue
            results["hands"][hand.name][method] = row
            solutions[hand.name][method] = qbar
            log(f"  {hand.name:24s} {method:14s} E_dir {row['e_dir_deg']:6.2f} deg  E_dist "
                f"{row['e_dist_mm']:6.2f} mm  E_frame {row['e_frame_deg']:6.2f} deg  solve mean "
                f"{row['solve_ms_mean']:.2f} med {row['solve_ms_median']:.2f} p95 {row['solve_ms_p95']:.2f} ms")  # fmt: skip
    results["settings"] = {
        "weights": asdict(weights),
        "solver": asdict(settings),
        "filters": {
            "landmark_ema": settings.landmark_ema,
            "output_ema": settings.output_ema,
            "pinch_activation_ema": weights.pinch_ema,
        },
        "mink": "iterated to convergence (max 50 steps, dt 0.1, tol 1e-4); mink-step: one step per frame",
        "warmup_frames": warmup,
        "frames": len(keypoints),
        "human_side": human_side,
        "mirrored_hands": mirrored,
    }
    results["machine"] = machine_info()
    results["machine"]["load_average_before"] = results_load_before
    return results, solutions


def markdown_tables(results: dict) -> str:
    """Paper-layout tables: cross-hand, distance ablation, frame ablation."""
    hands = results["hands"]
    lines = ["# Hand retargeting benchmark", "",
             ("Published numbers: `--hands paper` writes `paper_tables.md`, the paper's three hand "
              "tables with its published rows (paper_tables.json) beside ours; this file holds ours only."), "",
             "## Cross-hand (ours)", "",
             "| hand | E_dir (deg) | E_key | E_dist (mm) | E_frame (deg) | pinch closure | solve mean / median / p95 (ms) |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for hand, rows in hands.items():
        r = rows.get("ours")
        if r:
            lines.append(f"| {hand} | {r['e_dir_deg']:.2f} | {r['e_key']:.3f} | {r['e_dist_mm']:.2f} | "
                         f"{r['e_frame_deg']:.2f} | {r['pinch_closure_rate']:.2f} | {r['solve_ms_mean']:.2f} / "
                         f"{r['solve_ms_median']:.2f} / {r['solve_ms_p95']:.2f} |")  # fmt: skip
    for title, abl, key, unit in (("Distance ablation", "ours-no-dist", "e_dist_mm", "mm"),
                                  ("Frame ablation", "ours-no-frame", "e_frame_deg", "deg")):  # fmt: skip
        lines += ["", f"## {title}", "", f"| hand | ours {key} ({unit}) | {abl} {key} ({unit}) |",
                  "|---|---|---|"]  # fmt: skip
        for hand, rows in hands.items():
            if "ours" in rows and abl in rows:
                lines.append(f"| {hand} | {rows['ours'][key]:.2f} | {rows[abl][key]:.2f} |")
    lines += ["", "## All methods", "", "| hand | method | E_dir | E_key | E_dist (mm) | E_frame | solve mean / p95 (ms) | jitter (rad) |",
              "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for hand, rows in hands.items():
        for m, r in rows.items():
            lines.append(f"| {hand} | {m} | {r['e_dir_deg']:.2f} | {r['e_key']:.3f} | {r['e_dist_mm']:.2f} | "
                         f"{r['e_frame_deg']:.2f} | {r['solve_ms_mean']:.2f} / {r['solve_ms_p95']:.2f} | "
                         f"{r.get('jitter_rad', float('nan')):.4f} |")  # fmt: skip
    for m, by_hand in results.get("skipped", {}).items():
        for hand, why in by_hand.items():
            lines.append(f"\nSkipped {m} on {hand}: {why}")
    return "\n".join(lines) + "\n"


def _fmt(v: object, key: str) -> str:
    if v is None:
        return "–"
    if key in ("active", "passive"):
        return str(int(v))  # type: ignore[call-overload]
    v = float(v)  # type: ignore[arg-type]
    if not np.isfinite(v):
        return "–"
    return f"{v:.3f}" if key == "e_key" else f"{v:.2f}"


def _ratio(ours: object, pub: object, key: str) -> str:
    if ours is None or pub is None:
        return "–"
    if key in ("active", "passive"):
        return "same" if int(ours) == int(pub) else f"{int(ours)} vs {int(pub)}"  # type: ignore[call-overload]
    o, p = float(ours), float(pub)  # type: ignore[arg-type]
    if not (np.isfinite(o) and np.isfinite(p)) or p == 0:
        return "–"
    return f"{o / p:.2f}"


def recording_label(results: dict) -> str:
    """``<file name>[ frames START:STOP] (<frames> frames, <duplicates> exact duplicates)`` of a results dict."""
    st = results.get("settings", {})
    name = Path(str(st.get("recording", "the recording"))).name
    dups = next((r.get("duplicates") for rows in results.get("hands", {}).values() for r in rows.values()), None)
    dup = f", {dups} exact duplicates" if dups is not None else ""
    rng = st.get("frame_range")
    part = f" frames {rng}" if rng not in (None, ":") else ""
    return f"{name}{part} ({st.get('frames', '?')} frames{dup})"


def paper_markdown(results: dict, paper: dict | None) -> str:
    """The paper's three hand tables: published rows, our measured rows, ratio ours / published.

    Published rows are quoted from ``paper_tables.json`` and never mixed with ours; a paper row
    with no counterpart here (or one not run) says so instead of showing a number.
    """
    rec = recording_label(results)
    meas = f"measured here, on {rec}"
    m = results.get("machine", {})
    load = m.get("load_average")
    lines = ["# Hand retargeting: the paper's tables, published and measured", ""]
    if paper is None:
        lines += ["`paper_tables.json` not found under the data root: published rows unavailable.", ""]
    pub_rec = (paper or {}).get("hands_cross", {}).get("recording", "the authors' recording")
    lines += [
        (
            f"Published: the paper's numbers (`paper_tables.json`), on the authors' recording ({pub_rec}). "
            f"Measured: this run, on {rec}. Different recordings: the ratios compare methods across "
            "data, not on the same frames."
        ),
        "",
        (
            "Solve time as the paper measures it: SLSQP call alone, after one untimed warm-up pass "
            f"(warm-up: {results.get('settings', {}).get('warmup_frames')}); 'mean solve ms' is the mean over every "
            "frame, 'per changed frame' over frames whose input differs from the previous one. "
            f"Machine: {m.get('processor', '?')}, {m.get('cpu_count', '?')} CPUs, load average {load} "
            "(other jobs beside it: contended timings)."
        ),
        "",
    ]
    hands = results.get("hands", {})
    cols = list((paper or {}).get("hands_cross", {}).get("columns", _CROSS_COLUMNS))
    # cross-hand
    lines += ["## Cross-hand retargeting (shared parameters)", "", "### published, on the authors' recording", ""]
    lines += ["| hand | " + " | ".join(PAPER_COLUMNS[c][1] for c in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    prow = (paper or {}).get("hands_cross", {}).get("rows", {})
    for key in PAPER_HANDS:
        if key in prow:
            lines.append(
                f"| {PAPER_HAND_LABELS[key]} | " + " | ".join(_fmt(v, c) for c, v in zip(cols, prow[key], strict=True)) + " |"
            )
    lines += ["", f"### {meas}", ""]
    lines += ["| hand | config | " + " | ".join(PAPER_COLUMNS[c][1] for c in cols) +
              " | solve ms per changed frame | E_frame deg |", "|---" * (len(cols) + 4) + "|"]  # fmt: skip
    for key, name in PAPER_HANDS.items():
        r = hands.get(name, {}).get("ours")
        if r is None:
            lines.append(f"| {PAPER_HAND_LABELS[key]} | {name} | " + " | ".join("not run" for _ in cols) + " | – | – |")
            continue
        vals = " | ".join(_fmt(r.get(PAPER_COLUMNS[c][0]), c) for c in cols)
        lines.append(f"| {PAPER_HAND_LABELS[key]} | {name} | {vals} | {_fmt(r.get('solve_ms_mean'), 'x')} | "
                     f"{_fmt(r.get('e_frame_deg'), 'x')} |")  # fmt: skip
    lines += ["", "### ratio ours / published (below 1: ours lower)", ""]
    lines += ["| hand | " + " | ".join(PAPER_COLUMNS[c][1] for c in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for key, name in PAPER_HANDS.items():
        r = hands.get(name, {}).get("ours")
        if r is None or key not in prow:
            continue
        lines.append(f"| {PAPER_HAND_LABELS[key]} | " + " | ".join(
            _ratio(r.get(PAPER_COLUMNS[c][0]), v, c) for c, v in zip(cols, prow[key], strict=True)) + " |")  # fmt: skip
    # ablations
    for table, (title, mapping) in PAPER_ABLATIONS.items():
        pt = (paper or {}).get(table, {})
        hand_key = pt.get("hand", "linkerhand_l20")
        hand = PAPER_HANDS.get(hand_key, PAPER_ABLATION_HAND)
        acols = list(pt.get("columns", _ABLATION_COLUMNS[table]))
        rows = pt.get("rows", {})
        variants = list(rows) or list(mapping)
        label = PAPER_HAND_LABELS.get(hand_key, hand_key)
        lines += ["", f"## {title} ({label})", "", "### published, on the authors' recording", ""]
        lines += ["| variant | " + " | ".join(PAPER_COLUMNS[c][1] for c in acols) + " |", "|---" * (len(acols) + 1) + "|"]
        for v in rows:
            lines.append(
                f"| {PAPER_ROW_LABELS.get(v, v)} | " + " | ".join(_fmt(x, c) for c, x in zip(acols, rows[v], strict=True)) + " |"
            )
        lines += ["", f"### {meas} ({hand})", ""]
        lines += ["| variant | method | " + " | ".join(PAPER_COLUMNS[c][1] for c in acols) +
                  " | solve ms per changed frame |", "|---" * (len(acols) + 3) + "|"]  # fmt: skip
        ratio_lines = []
        for v in variants:
            method = mapping.get(v)
            vl = PAPER_ROW_LABELS.get(v, v)
            r = hands.get(hand, {}).get(method) if method else None
            if method is None:
                lines.append(f"| {vl} | no counterpart here | " + " | ".join("–" for _ in acols) + " | – |")
                continue
            if r is None:
                lines.append(f"| {vl} | {method} (not run) | " + " | ".join("–" for _ in acols) + " | – |")
                continue
            lines.append(f"| {vl} | {method} | " + " | ".join(_fmt(r.get(PAPER_COLUMNS[c][0]), c) for c in acols) +
                         f" | {_fmt(r.get('solve_ms_mean'), 'x')} |")  # fmt: skip
            if v not in rows:
                continue
            ratio_lines.append(f"| {vl} | " + " | ".join(
                _ratio(r.get(PAPER_COLUMNS[c][0]), x, c) for c, x in zip(acols, rows[v], strict=True)) + " |")  # fmt: skip
        lines += ["", "### ratio ours / published", ""]
        lines += ["| variant | " + " | ".join(PAPER_COLUMNS[c][1] for c in acols) + " |", "|---" * (len(acols) + 1) + "|"]
        lines += ratio_lines
    lines += ["", "## Where E_dist comes from (ours, every hand run)", "",
              ("Terms |d_R - d_H| per (frame, thumb-finger pair), split where the human pinches (d_H under the "
              f"reference activation radius, {PINCH_SPLIT_M * 100:.0f} cm) and free motion; contributions add up to E_dist. 'free, size-scaled': the free "
              "part against d_H L_R / L_H (L = wrist to middle MCP); 'best s': the least-squares uniform scale of "
              "d_R = s d_H over the free part, and the free error left against s d_H (what no hand size explains)."), "",
              ("| hand | E_dist mm | pinch share | E_dist pinch mm | E_dist free mm | pinch contrib mm | free contrib mm "
              "| signed pinch mm | signed free mm | free, size-scaled mm | L_R / L_H | best s | free vs s d_H mm |"),
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, rows_ in hands.items():
        r = rows_.get("ours")
        if not r or "dist_split" not in r:
            continue
        d = r["dist_split"]
        lines.append(f"| {name} | {r['e_dist_mm']:.2f} | {d['pinch_share']:.3f} | {d['e_dist_pinch_mm']:.2f} | "
                     f"{d['e_dist_free_mm']:.2f} | {d['pinch_contrib_mm']:.2f} | {d['free_contrib_mm']:.2f} | "
                     f"{d['signed_pinch_mm']:.2f} | {d['signed_free_mm']:.2f} | {d['e_dist_free_scaled_mm']:.2f} | "
                     f"{d['size_ratio']:.2f} | {d['free_best_scale']:.2f} | {d['e_dist_free_best_scale_mm']:.2f} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def save_results(out: Path, results: dict, paper: dict | None | bool = False) -> None:
    """Write ``results.json`` and ``tables.md`` (and ``paper_tables.md`` when ``paper`` is given:
    the published tables as a dict, or None where they were not found)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=2, default=float))
    (out / "tables.md").write_text(markdown_tables(results))
    if paper is not False:
        (out / "paper_tables.md").write_text(paper_markdown(results, paper or None))
