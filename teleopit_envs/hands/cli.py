"""``teleopit bench hands``: compare hand retargeters on one recording.

Example::

    OPENBLAS_NUM_THREADS=1 teleopit bench hands --hands all --methods ours,mink --out out/hands
    OPENBLAS_NUM_THREADS=1 teleopit bench hands --hands paper --out out/paper

``--hands paper``: the paper's six hands, ``ours`` on each and the two ablations on L20, one
untimed warm-up pass over the recording; also writes ``paper_tables.md`` (the paper's three
tables, published rows from ``paper_tables.json`` beside ours, ratio per cell).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from teleopit_envs import paths
from teleopit_envs.hands.bench import (
    PAPER_ABLATION_HAND,
    PAPER_HANDS,
    PAPER_METHODS,
    WARMUP_FRAMES,
    load_paper_tables,
    prepare_frames,
    run_benchmark,
    save_results,
)  # fmt: skip
from teleopit_envs.hands.config import HandConfigError, list_hands
from teleopit_envs.hands.frame_range import format_frame_range, parse_frame_range, select_frames
from teleopit_envs.hands.kinematics import HandKinematics
from teleopit_envs.hands.methods import METHODS
from teleopit_envs.hands.mirror import load_hand_or_mirror
from teleopit_envs.hands.objective import ObjectiveWeights
from teleopit_envs.hands.plots import plot_bars, plot_pose_strip
from teleopit_envs.hands.recordings import RecordingError, load_recording
from teleopit_envs.hands.retargeter import SolverSettings
from teleopit_envs.hands.video import from_video_main as run


def _limit_threads() -> str:
    try:
        from threadpoolctl import threadpool_limits  # type: ignore[import-not-found]
    except ImportError:
        return "threadpoolctl not installed: set OPENBLAS_NUM_THREADS=1 for single-thread timings"
    threadpool_limits(1)
    return "BLAS limited to 1 thread (threadpoolctl)"


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of ``teleopit bench hands``."""
    p = argparse.ArgumentParser(prog="teleopit bench hands", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    p.add_argument("--recording", type=Path, default=None,
                   help="keypoint recording (.npz, dex-retargeting .pkl, or a teleop session .mcap "
                        "from `teleopit teleop --record`); default: the shared "
                        "data's hand_recordings/human_joint_right.pkl")  # fmt: skip
    p.add_argument("--side", choices=("right", "left"), default=None,
                   help="which human hand of a recording that carries both (.mcap sessions; default "
                        "right); a hand of the other side follows it mirrored (keypoints.match_side)")  # fmt: skip
    p.add_argument("--hands", default="all",
                   help=f"'all', 'paper' (the paper's six hands and tables) or a comma list of {list_hands()}; "
                        "<base>_left without a config of its own: <base>_right mirrored (hands.mirror)")  # fmt: skip
    p.add_argument("--methods", default=None,
                   help=f"comma list of {list(METHODS)} (default ours,ours-no-dist,ours-no-frame,mink; "
                        "with --hands paper: ours, plus the ablations on L20)")  # fmt: skip
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--frames", type=parse_frame_range, default=None, metavar="START:STOP",
                   help="use only these frames of the recording (Python slice, e.g. 0:310 or 310:); "
                        "applied before --stride and --max-frames")  # fmt: skip
    p.add_argument("--max-frames", type=int, default=None, help="use only the first N frames (after --frames, --stride)")
    p.add_argument("--stride", type=int, default=1, help="use every S-th frame (after --frames)")
    p.add_argument("--max-iter", type=int, default=60, help="SLSQP iterations (paper: 60)")
    p.add_argument("--ftol", type=float, default=1e-6, help="SLSQP ftol (paper: 1e-6)")
    p.add_argument("--landmark-ema", type=float, default=None, help="input EMA weight (ref. 0.65)")
    p.add_argument("--output-ema", type=float, default=None, help="output EMA weight (ref. 0.92)")
    p.add_argument("--distance-scale", type=float, default=1.0, help="rho_hat = s * d_human")
    p.add_argument("--pinch-radius", type=float, default=None, help="activation radius (m; ref. 0.04)")
    p.add_argument("--pinch-ema", type=float, default=None, help="activation EMA weight (ref. 0.3)")
    p.add_argument("--pinch-weight-scale", type=float, default=1.0, help="multiply the four pinch weights")
    p.add_argument("--smoothing", type=float, default=None, help="lambda of the smoothing term (ref. 1e-3)")
    p.add_argument("--warmup", default=None,
                   help=f"untimed warm-up: a frame count or 'pass' (whole recording); default {30}, 'pass' with --hands paper")  # fmt: skip
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    return p


def bench_hands_main(argv: list[str] | None = None) -> int:
    """Entry point of ``teleopit bench hands``; returns the exit status."""
    args = build_parser().parse_args(argv)
    from dataclasses import replace

    thread_note = _limit_threads()
    try:
        rec_path = args.recording or paths.require_data("hand_recordings/human_joint_right.pkl")
        rec = load_recording(rec_path, side=args.side)
        kp = select_frames(rec.keypoints, args.frames, args.stride, args.max_frames)
        paper_mode = args.hands == "paper"
        if paper_mode:
            names = list(PAPER_HANDS.values())
        elif args.hands == "all":
            names = list_hands()
        else:
            names = [h.strip() for h in args.hands.split(",") if h.strip()]
        hands = [load_hand_or_mirror(n) for n in names]
        default = "ours" if paper_mode else "ours,ours-no-dist,ours-no-frame,mink"
        methods = [m.strip() for m in (args.methods or default).split(",") if m.strip()]
        bad = [m for m in methods if m not in METHODS]
        if bad:
            raise ValueError(f"unknown method(s) {bad}; valid: {list(METHODS)}")
        methods_for = None
        if paper_mode:
            methods_for = {PAPER_ABLATION_HAND: [*methods, *(m for m in PAPER_METHODS if m not in methods)]}
        warmup: int | str = args.warmup or ("pass" if paper_mode else WARMUP_FRAMES)
        if warmup != "pass":
            warmup = int(warmup)
        weights = ObjectiveWeights(distance_scale=args.distance_scale)
        base = ObjectiveWeights()
        weights = replace(
            weights,
            pinch=tuple(w * args.pinch_weight_scale for w in base.pinch),
            pinch_radius=args.pinch_radius if args.pinch_radius is not None else base.pinch_radius,
            pinch_ema=args.pinch_ema if args.pinch_ema is not None else base.pinch_ema,
            smoothing=args.smoothing if args.smoothing is not None else base.smoothing,
        )
        settings = SolverSettings(max_iter=args.max_iter, ftol=args.ftol,
                                  landmark_ema=args.landmark_ema, output_ema=args.output_ema)  # fmt: skip
    except (HandConfigError, RecordingError, paths.DataNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    side_note = f"{rec.side} hand" if rec.side else "side not recorded: fed as it is"
    picked = f"--frames {format_frame_range(args.frames)}, stride {args.stride}"
    print(f"{rec.source}: {len(kp)} frames ({picked}; {rec.num_bad} bad frames held; {side_note}); {thread_note}")
    results, solutions = run_benchmark(hands, methods, kp, weights, settings, human_side=rec.side,
                                       warmup=warmup, methods_for=methods_for)  # fmt: skip
    results["settings"]["recording"] = str(rec.source)
    results["settings"]["frame_range"] = format_frame_range(args.frames)
    results["settings"]["bad_frames_held"] = rec.num_bad
    results["settings"]["threads"] = thread_note
    results["settings"]["command"] = "teleopit bench hands " + " ".join(argv if argv is not None else sys.argv[1:])
    save_results(args.out, results, load_paper_tables() if paper_mode else False)
    if not args.no_plots:
        plot_bars(results, args.out)
        ours = {h.name: HandKinematics(h) for h in hands if "ours" in solutions.get(h.name, {})}
        if ours:
            frames_w, _ = prepare_frames(kp)
            plot_pose_strip(frames_w, ours, {n: solutions[n]["ours"] for n in ours}, args.out)
    extra = f" and {args.out / 'paper_tables.md'}" if paper_mode else ""
    print(f"wrote {args.out / 'results.json'} and {args.out / 'tables.md'}{extra}")
    return 0


def from_video_main(argv: list[str] | None = None) -> int:
    """Entry point of ``teleopit hands from-video`` (:mod:`teleopit_envs.hands.video`)."""
    return run(argv)


if __name__ == "__main__":
    raise SystemExit(bench_hands_main())
