"""Where the fingertip-distance error comes from, and what the shared parameters do to it.

``python -m teleopit_envs.hands.dist_analysis --out DIR`` runs ``ours`` on the paper's six
hands for each variant of the shared parameters (one factor at a time from the reference
set, plus the preprocessing variants: the reference's live EMAs, frames repeated as a
higher-rate tracker's duplicates would be) and writes ``dist_sweep.json`` and
``dist_sweep.md``: E_dir, E_dist and E_dist's split (:func:`~teleopit_envs.hands.metrics.distance_split`)
per hand and variant (the split always at the reference 4 cm, whatever a variant's radius),
how many hands are at or below the paper's E_dir and E_dist, and ``dist_front.png`` (E_dir
against E_dist per hand, the published point beside). No solve times are recorded (the
runs skip the warm-up).

Example (a few CPU-minutes; ``--frames 0:310`` to choose on part of a recording, ``--frames 310:``
to check on the rest)::

    OPENBLAS_NUM_THREADS=1 nice -n 10 python -m teleopit_envs.hands.dist_analysis --out /tmp/dist
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from teleopit_envs import paths
from teleopit_envs.hands.bench import PAPER_HAND_LABELS, PAPER_HANDS, load_paper_tables, run_benchmark
from teleopit_envs.hands.cli import _limit_threads
from teleopit_envs.hands.frame_range import format_frame_range, parse_frame_range, select_frames
from teleopit_envs.hands.model import load_hand
from teleopit_envs.hands.objective import ObjectiveWeights
from teleopit_envs.hands.recordings import RecordingError, load_recording
from teleopit_envs.hands.retargeter import SolverSettings


@dataclass(frozen=True)
class Variant:
    """One point of the sweep: weight / solver overrides and a preprocessing option.

    Attributes:
        name: label.
        weights: :class:`ObjectiveWeights` field overrides (``pinch_scale`` multiplies the
            four pinch weights).
        settings: :class:`SolverSettings` field overrides.
        repeat: each frame repeated this many times (a tracker's duplicates at a higher
            rate; the per-frame EMAs and warm starts then see them).
    """

    name: str
    weights: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    repeat: int = 1


DEFAULT_VARIANTS: tuple[Variant, ...] = (
    Variant("reference"),
    Variant("live EMAs 0.65 / 0.92", settings={"landmark_ema": 0.65, "output_ema": 0.92}),
    Variant("frames x3 (duplicates)", repeat=3),
    Variant("activation EMA off (1.0)", weights={"pinch_ema": 1.0}),
    Variant("radius 6 cm", weights={"pinch_radius": 0.06}),
    Variant("radius 8 cm", weights={"pinch_radius": 0.08}),
    Variant("radius 12 cm", weights={"pinch_radius": 0.12}),
    Variant("radius 16 cm", weights={"pinch_radius": 0.16}),
    Variant("radius 12 cm, weights x4", weights={"pinch_radius": 0.12, "pinch_scale": 4.0}),
    Variant("pinch weights x4", weights={"pinch_scale": 4.0}),
    Variant("radius 8 cm, weights x4", weights={"pinch_radius": 0.08, "pinch_scale": 4.0}),
    Variant("distance scale 0.8", weights={"distance_scale": 0.8}),
    Variant("smoothing 1e-2", weights={"smoothing": 1e-2}),
)


def make_weights(overrides: dict) -> ObjectiveWeights:
    """Reference weights with a variant's overrides (``pinch_scale`` scales ``pinch``)."""
    over = dict(overrides)
    scale = over.pop("pinch_scale", 1.0)
    base = ObjectiveWeights()
    return replace(base, pinch=tuple(w * scale for w in base.pinch), **over)


def at_or_below(row: dict, published: list[float], columns: list[str]) -> bool:
    """Whether a measured row's E_dir and E_dist are both at or below the published row's."""
    pub = dict(zip(columns, published, strict=True))
    return row["e_dir_deg"] <= pub["e_dir_deg"] and row["e_dist_mm"] <= pub["e_dist_mm"]


def run_sweep(keypoints: np.ndarray, variants: tuple[Variant, ...], hand_names: list[str], log=print) -> dict:
    """``ours`` on every hand for every variant; returns ``{variant: {hand: row}}`` plus settings."""
    hands = [load_hand(n) for n in hand_names]
    out: dict = {"variants": {}, "definitions": {}}
    for v in variants:
        kp = np.repeat(keypoints, v.repeat, axis=0) if v.repeat > 1 else keypoints
        weights = make_weights(v.weights)
        settings = SolverSettings(**v.settings)
        res, _ = run_benchmark(hands, ["ours"], kp, weights, settings, log=lambda *_: None, warmup=0)
        out["variants"][v.name] = {h: rows["ours"] for h, rows in res["hands"].items()}
        out["definitions"][v.name] = {"weights": asdict(weights), "settings": asdict(settings), "repeat": v.repeat}
        rows = out["variants"][v.name]
        log(
            f"{v.name:28s} "
            + "  ".join(f"{h.split('_')[0][:7]}:{r['e_dir_deg']:.1f}/{r['e_dist_mm']:.1f}" for h, r in rows.items())
        )
    return out


def sweep_markdown(sweep: dict, paper: dict | None, recording: str) -> str:
    """Per variant and hand ``E_dir / E_dist`` (and pinch / free E_dist), hands at or below the paper."""
    cross = (paper or {}).get("hands_cross", {})
    cols, prow = cross.get("columns", []), cross.get("rows", {})
    by_name = {v: k for k, v in PAPER_HANDS.items()}
    variants = sweep["variants"]
    hands = list(next(iter(variants.values())))
    lines = [f"# E_dir / E_dist sweep of the shared parameters (ours, measured here, on {recording})", "",
             ("Cells: E_dir deg / E_dist mm (E_dist pinch / free mm). 'at or below': hands whose E_dir and "
             "E_dist are both at or below the published row (the paper's numbers, on the authors' recording)."), "",
             "| variant | " + " | ".join(PAPER_HAND_LABELS.get(by_name.get(h, ""), h) for h in hands) + " | at or below |",
             "|---" * (len(hands) + 2) + "|"]  # fmt: skip
    if prow:
        lines.append("| published, on the authors' recording | " + " | ".join(
            f"{dict(zip(cols, prow[by_name[h]], strict=True))['e_dir_deg']:.2f} / "
            f"{dict(zip(cols, prow[by_name[h]], strict=True))['e_dist_mm']:.2f}" if h in by_name and by_name[h] in prow else "–"
            for h in hands) + " | |")  # fmt: skip
    for name, rows in variants.items():
        cells, n_ok = [], 0
        for h in hands:
            r = rows[h]
            d = r.get("dist_split", {})
            cells.append(f"{r['e_dir_deg']:.2f} / {r['e_dist_mm']:.2f} ({d.get('e_dist_pinch_mm', float('nan')):.1f} / "
                         f"{d.get('e_dist_free_mm', float('nan')):.1f})")  # fmt: skip
            key = by_name.get(h)
            if key in prow and at_or_below(r, prow[key], cols):
                n_ok += 1
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {n_ok} / {len(hands)} |")
    return "\n".join(lines) + "\n"


def plot_front(sweep: dict, paper: dict | None, out: Path) -> Path:
    """E_dir against E_dist per hand, one point per variant, the published point as a star."""
    by_name = {v: k for k, v in PAPER_HANDS.items()}
    cross = (paper or {}).get("hands_cross", {})
    cols, prow = cross.get("columns", []), cross.get("rows", {})
    variants = sweep["variants"]
    hands = list(next(iter(variants.values())))
    fig = Figure(figsize=(4 * ((len(hands) + 1) // 2), 7))  # no pyplot: no global backend to choose, nothing to close
    axes = fig.subplots(2, (len(hands) + 1) // 2, squeeze=False)
    for ax, h in zip(axes.flat, hands, strict=False):
        for i, (name, rows) in enumerate(variants.items()):
            r = rows[h]
            ax.scatter(r["e_dist_mm"], r["e_dir_deg"], s=18, color=f"C{i % 10}", marker="o" if i < 10 else "s",
                       label=name)  # fmt: skip
        key = by_name.get(h)
        if key in prow:
            pub = dict(zip(cols, prow[key], strict=True))
            ax.scatter(pub["e_dist_mm"], pub["e_dir_deg"], marker="*", s=120, color="k",
                       label="published, on the authors' recording")  # fmt: skip
            ax.axvline(pub["e_dist_mm"], color="k", lw=0.5, ls=":")
            ax.axhline(pub["e_dir_deg"], color="k", lw=0.5, ls=":")
        ax.set_title(PAPER_HAND_LABELS.get(key or "", h), fontsize=9)
        ax.set_xlabel("E_dist (mm)")
        ax.set_ylabel("E_dir (deg)")
    axes.flat[0].legend(fontsize=6, loc="best")
    fig.tight_layout()
    path = out / "dist_front.png"
    fig.savefig(path, dpi=110)
    return path


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``python -m teleopit_envs.hands.dist_analysis``."""
    p = argparse.ArgumentParser(prog="python -m teleopit_envs.hands.dist_analysis", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    p.add_argument("--recording", type=Path, default=None, help="default: hand_recordings/human_joint_right.pkl")
    p.add_argument("--hands", default=None, help="comma list (default: the paper's six)")
    p.add_argument("--variants", default=None, help="comma list of variant names (default: all)")
    p.add_argument("--frames", type=parse_frame_range, default=None, metavar="START:STOP",
                   help="use only these frames (Python slice, e.g. 0:310 or 310:); applied before --stride")  # fmt: skip
    p.add_argument("--stride", type=int, default=1)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    try:
        _limit_threads()
        rec = load_recording(args.recording or paths.require_data("hand_recordings/human_joint_right.pkl"))
        kp = select_frames(rec.keypoints, args.frames, args.stride)
    except (RecordingError, paths.DataNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    names = [h.strip() for h in args.hands.split(",")] if args.hands else list(PAPER_HANDS.values())
    variants = DEFAULT_VARIANTS
    if args.variants:
        want = [v.strip() for v in args.variants.split(",")]
        variants = tuple(v for v in DEFAULT_VARIANTS if v.name in want)
    sweep = run_sweep(kp, variants, names)
    sweep["recording"] = str(rec.source)
    sweep["frame_range"] = format_frame_range(args.frames)
    sweep["frames"] = len(kp)
    sweep["command"] = "python -m teleopit_envs.hands.dist_analysis " + " ".join(argv if argv is not None else sys.argv[1:])
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "dist_sweep.json").write_text(json.dumps(sweep, indent=2, default=float))
    rng = f" frames {sweep['frame_range']}" if args.frames is not None else ""
    label = f"{Path(str(rec.source)).name}{rng} ({len(kp)} frames)"
    paper = load_paper_tables()
    (args.out / "dist_sweep.md").write_text(sweep_markdown(sweep, paper, label))
    plot_front(sweep, paper, args.out)
    print(f"wrote {args.out / 'dist_sweep.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
