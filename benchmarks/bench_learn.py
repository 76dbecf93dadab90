"""``teleopit bench learn --minutes M``: one figure for "how well the tracker learns" at a wall-time budget.

Trains a fresh policy for ``M`` minutes of wall time (``teleopit_agents.ppo.train`` with ``max_wall_s``),
exports it, and evaluates it in eval mode on the dataset spec's **validation** windows (10 s windows every
2.5 s by default) with the tracking benchmark's own rollout and metrics. Writes ``learn.json``: survival, SR,
MPJPE, env-steps done, env-steps/s, the training curve (env-steps, episode length, reward per step) and
the load the run was under (other processes' CPU at start and end, and sampled while it trained).

Variants are compared by running it once per variant with ``field=value`` overrides on the same machine on
the same day, one change at a time (``--resume CKPT`` starts every arm from the same checkpoint instead, for
variants that keep the network), e.g.::

    teleopit bench learn --minutes 20 --out out/learn/base
    teleopit bench learn --minutes 20 --out out/learn/kl002 ppo.desired_kl=0.02

Never run it beside a training job (pause it with ``kill -STOP PID``, resume with ``kill -CONT PID``).

``--env-steps N`` budgets env-steps instead of wall time (it stops at the first iteration boundary at or past N
env-steps done in this run): that figure is *learning per env-step*, which other load on the machine does not
move, so arms run on a shared machine stay comparable; throughput is then measured apart, on a quiet machine,
by ``teleopit bench ppo`` (learning per CPU-hour is the two together).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

from benchmarks import machine
from benchmarks.bench_ppo import OthersMonitor
from benchmarks.bench_tracking import BenchCfg, Subset, run_benchmark
from teleopit_agents import ppo
from teleopit_agents.config import apply_overrides, preset
from teleopit_agents.critic_swap import CriticSwap
from teleopit_agents.export import export
from teleopit_envs.motion.dataset import DEFAULT_SPEC


def curve(progress_csv: Path) -> list[dict]:
    """The per-iteration rows that matter for learning, from a run's ``progress.csv``."""
    keep = ("iteration", "env_steps", "wall_s", "episode_length", "reward_per_step", "timeout_share", "steps_per_s")
    out = []
    with open(progress_csv) as f:
        for row in csv.DictReader(f):
            out.append({k: float(row[k]) if row.get(k) not in (None, "") else None for k in keep})
    return out


def evaluate_val(policy_path: Path, spec: str, split: str, stride_s: float, max_windows: int | None) -> dict:
    """The tracking benchmark's summary of ``policy_path`` on ``split`` of ``spec`` (no baselines)."""

    cfg = BenchCfg(stride_s=stride_s, max_windows=max_windows, progress=False)
    table, _ = run_benchmark([str(policy_path)], [Subset(split, spec)], cfg, baselines=())
    return table[split][policy_path.stem]


def run(
    minutes: float | None,
    config: str,
    overrides: list[str],
    out: Path,
    spec: str,
    split: str,
    stride_s: float,
    max_windows: int | None = None,
    resume: Path | None = None,
    env_steps: int | None = None,
    new_critic: CriticSwap | None = None,
) -> dict:
    """Train under one budget (``minutes`` of wall time, or ``env_steps`` done in this run), then evaluate.

    ``new_critic`` (with ``resume``): the actor resumed, a new critic warmed up first; the warm-up's env-steps are
    part of the budget."""
    if (minutes is None) == (env_steps is None):
        raise ValueError(f"give exactly one budget: minutes={minutes!r}, env_steps={env_steps!r}")

    ck = ppo.load_checkpoint(resume) if resume is not None else None
    base = ppo.cfg_from_dict(ck["cfg"]) if ck is not None else preset(config)
    cfg = apply_overrides(base, overrides)
    cfg = dataclasses.replace(cfg, log_dir=str(out / "run"), checkpoint_every=10**9)
    steps0, it0 = (int(ck["env_steps"]), int(ck["iteration"])) if ck is not None else (0, 0)
    # ppo.train counts iterations from the checkpoint's; the budget is this run's.
    max_iterations = it0 + math.ceil(env_steps / (cfg.num_envs * cfg.ppo.steps_per_env)) if env_steps is not None else None
    max_wall_s = 60.0 * minutes if minutes is not None else None
    start = machine.snapshot()
    with OthersMonitor() as others:
        t0 = time.perf_counter()
        last = ppo.train(
            cfg, resume=resume, progress=False, max_wall_s=max_wall_s, max_iterations=max_iterations, new_critic=new_critic
        )
        train_s = time.perf_counter() - t0
    paths = export(out / "run" / "checkpoint.pt", out / "policy", formats=("torchscript",))
    t1 = time.perf_counter()
    summary = evaluate_val(paths["torchscript"], spec, split, stride_s, max_windows)
    eval_s = time.perf_counter() - t1
    end = machine.snapshot()
    rows = curve(out / "run" / "progress.csv")
    steps_per_s = (
        (rows[-1]["env_steps"] - rows[0]["env_steps"]) / (rows[-1]["wall_s"] - rows[0]["wall_s"]) if len(rows) > 1 else None
    )
    return {
        "config": config,
        "resumed_from": str(resume) if resume else None,
        "new_critic": dataclasses.asdict(new_critic) if new_critic is not None else None,
        "overrides": overrides,
        "budget_minutes": minutes,
        "budget_env_steps": env_steps,
        "env_steps": int(last.get("env_steps", 0)),
        "env_steps_this_run": int(last.get("env_steps", 0)) - steps0,
        "iterations": int(last.get("iteration", 0)),
        "train_wall_s": train_s,
        "env_steps_per_s": steps_per_s,
        "eval_wall_s": eval_s,
        "val": {
            "spec": spec,
            "split": split,
            "stride_s": stride_s,
            "windows": summary["windows"],
            "survival": summary["survival"],
            "sr": summary["sr"],
            "sr_ci95": summary["sr_ci95"],
            "mpjpe_mm": summary.get("mpjpe"),
            "termination_causes": summary["termination_causes"],
        },
        "curve": rows,
        "machine": {**machine.machine_record(start, end), "others_during_training": others.record()},
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="teleopit bench learn",
        description=__doc__.splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n", 1)[1],
    )
    budget = p.add_mutually_exclusive_group(required=True)
    budget.add_argument("--minutes", type=float, help="training wall-time budget")
    budget.add_argument("--env-steps", type=int, help="env-steps budget (this run's): learning per env-step, load-independent")
    p.add_argument("--config", default="cpu", choices=["cpu", "paper"])
    p.add_argument("--out", type=Path, default=Path("out/bench_learn"))
    p.add_argument("--spec", default=str(DEFAULT_SPEC), help="dataset spec whose split is evaluated")
    p.add_argument("--split", default="val")
    p.add_argument("--stride", type=float, default=2.5, help="seconds between window starts")
    p.add_argument("--max-windows", type=int, default=None, help="first N windows only (smoke runs)")
    p.add_argument(
        "--resume",
        type=Path,
        default=None,
        help="start from this checkpoint instead of from scratch (variants that keep the network: the "
        "campaign's next M minutes under each)",
    )
    p.add_argument(
        "--new-critic",
        type=int,
        default=None,
        metavar="WARMUP_ITERATIONS",
        help="with --resume: keep the actor, a new critic (its network fields may change), value-only warm-up first",
    )
    p.add_argument("overrides", nargs="*", help="field=value, e.g. ppo.desired_kl=0.02 num_envs=512")
    args = p.parse_args(argv)
    if args.new_critic is not None and args.resume is None:
        p.error("--new-critic needs --resume")
    if args.minutes is not None and args.minutes <= 0:
        p.error(f"--minutes must be > 0, got {args.minutes}")
    if args.env_steps is not None and args.env_steps <= 0:
        p.error(f"--env-steps must be > 0, got {args.env_steps}")
    args.out.mkdir(parents=True, exist_ok=True)
    result = run(
        args.minutes,
        args.config,
        args.overrides,
        args.out,
        args.spec,
        args.split,
        args.stride,
        args.max_windows,
        args.resume,
        args.env_steps,
        CriticSwap(args.new_critic) if args.new_critic is not None else None,
    )
    (args.out / "learn.json").write_text(json.dumps(result, indent=2))
    v = result["val"]
    print(
        f"{args.config} {' '.join(args.overrides) or '(preset)'}: {result['env_steps_this_run']:,} env-steps in "
        f"{result['train_wall_s']:.0f} s ({result['env_steps_per_s'] or float('nan'):.0f}/s); val n={v['windows']} "
        f"survival {v['survival']:.3f} SR {v['sr']:.2f}; contended={result['machine']['contended']}"
    )
    print(f"wrote {args.out / 'learn.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
