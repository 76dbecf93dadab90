"""``teleopit bench ppo [--json]``: end-to-end PPO env-steps/s (collection + update), TorchRL recipe vs SB3.

For the ``cpu`` preset (network, PPO settings, ``num_envs``) with 1 and 2 threads (torch threads = env threads),
in one run:

- ``torchrl``: ``teleopit_agents.ppo.train`` for ``--iterations`` iterations; env-steps/s over the iterations
  after the first (read back from its ``progress.csv``), and the collector's share of the wall time;
- ``sim``: the same batched simulator alone (Gaussian actions with the preset's initial std, masked resets),
  which gives the simulator's share of each end-to-end env-step (= e2e rate / simulator rate) and the
  learner's share (the rest: policy inference during collection, tensordict plumbing, GAE, the update);
- ``sb3``: SB3 PPO (``teleopit_agents.sb3_baseline``) with the same network sizes and the same batched
  simulator, measured the same way; ``ratio_vs_sb3`` = torchrl rate / sb3 rate at the same thread count.

Never run it while a training job uses the cores (pause it: ``kill -STOP PID`` ... ``kill -CONT PID``).
With ``--json`` the last stdout line is one JSON object; progress goes to stderr.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Self

import numpy as np
import torch

from benchmarks.machine import _others_cpu_cores, machine_record, snapshot
from teleopit_agents.config import apply_overrides, preset
from teleopit_agents.ppo import make_vector_env, train
from teleopit_agents.sb3_baseline import train_sb3


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class OthersMonitor:
    """Samples other processes' CPU use (cores, 1 s windows) in a thread while a measurement runs."""

    def __init__(self):
        self.samples: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            v = _others_cpu_cores(1.0)
            if v is None:
                return
            self.samples.append(v)

    def __enter__(self) -> Self:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()

    def record(self) -> dict:
        if not self.samples:
            return {"mean": None, "max": None}
        return {"mean": float(np.mean(self.samples)), "max": float(np.max(self.samples))}


def bench_cfg(num_envs: int, threads: int, motions: str | None, log_dir: str):
    return dataclasses.replace(
        preset("cpu"),
        num_envs=num_envs,
        env_threads=threads,
        torch_threads=threads,
        motions=motions,
        log_dir=log_dir,
        checkpoint_every=10**9,
        total_env_steps=10**12,
    )


def run_torchrl(cfg, iterations: int) -> dict:
    """The recipe for ``iterations`` iterations; rates over all but the first (warm-up) iteration."""

    t0 = time.perf_counter()
    train(cfg, max_iterations=iterations, progress=False)
    wall = time.perf_counter() - t0
    with open(Path(cfg.log_dir) / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    rows = rows[1:] or rows
    frames = cfg.num_envs * cfg.ppo.steps_per_env
    times = np.array([frames / float(r["steps_per_s"]) for r in rows])
    collect = np.array([float(r["collect_share"]) for r in rows]) * times
    return {
        "env_steps_per_s": float(frames * len(times) / times.sum()),
        "collect_share": float(collect.sum() / times.sum()),
        "best_iteration_env_steps_per_s": float(frames / times.min()),
        "iterations_timed": len(times),
        "wall_s_incl_setup": wall,
        "kl_last": float(rows[-1]["kl"]),
        "lr_last": float(rows[-1]["lr"]),
    }


def run_sb3(cfg, iterations: int) -> dict:
    t0 = time.perf_counter()
    row = train_sb3(cfg, max_iterations=iterations)
    wall = time.perf_counter() - t0
    it = np.array(row["iteration_times"][1:] or row["iteration_times"])  # (k, 2): collect_s, update_s
    frames = cfg.num_envs * cfg.ppo.steps_per_env
    return {
        "env_steps_per_s": float(frames * len(it) / it.sum()),
        "collect_share": float(it[:, 0].sum() / it.sum()),
        "best_iteration_env_steps_per_s": float(frames / it.sum(axis=1).min()),
        "iterations_timed": len(it),
        "wall_s_incl_setup": wall,
    }


def run_sim(cfg, steps: int) -> float:
    """Env-steps/s of the batched simulator alone (history + rewind, masked resets), same N and threads."""

    env = make_vector_env(cfg)
    n = cfg.num_envs
    env.reset(seed=cfg.seed)
    rng = np.random.default_rng(0)
    actions = rng.normal(0.0, cfg.network.init_std, size=(steps, n, 29)).astype(np.float32)
    t0 = time.perf_counter()
    for k in range(steps):
        _, _, te, tr, _ = env.step(actions[k])
        done = te | tr
        if done.any():
            env.reset(options={"reset_mask": done})
    rate = steps * n / (time.perf_counter() - t0)
    env.close()
    return rate


def _fmt(run: dict) -> str:
    o = run["others_cpu_cores"]
    return "n/a" if o["mean"] is None else f"mean {o['mean']:.2f} / max {o['max']:.2f} cores"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="teleopit bench ppo", description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="last stdout line = one JSON object")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--num-envs", type=int, default=None, help="default: the cpu preset's (256)")
    parser.add_argument("--iterations", type=int, default=4, help="PPO iterations per run (the first is not timed)")
    parser.add_argument("--sim-steps", type=int, default=48, help="simulator-only steps per env")
    parser.add_argument("--motions", default="builtin", help="clips: 'builtin' (default, no data needed) or a path / spec")
    parser.add_argument("--no-sb3", action="store_true", help="skip the SB3 baseline")
    parser.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="LABEL=FIELD=VALUE[,FIELD=VALUE]",
        help="also time the recipe with these overrides (repeatable), e.g. nocritichist=network.critic_history=False",
    )
    args = parser.parse_args(argv)
    variants = {}
    for v in args.variant:
        label, sep, rest = v.partition("=")
        if not sep or not rest:
            parser.error(f"--variant {v!r}: expected LABEL=field=value[,field=value]")
        variants[label] = rest.split(",")

    num_envs = args.num_envs or preset("cpu").num_envs
    start = snapshot()
    results: dict = {
        "preset": "cpu",
        "num_envs": num_envs,
        "steps_per_env": preset("cpu").ppo.steps_per_env,
        "iterations": args.iterations,
        "motions": args.motions,
        "torch": torch.__version__,
        "runs": {},
    }
    with tempfile.TemporaryDirectory(prefix="bench_ppo_") as tmp:
        for threads in args.threads:
            key = f"t{threads}"
            entry: dict = {}
            cfg = bench_cfg(num_envs, threads, args.motions, f"{tmp}/torchrl_{key}")
            _log(f"threads={threads}: simulator alone ...")
            entry["sim_env_steps_per_s"] = run_sim(cfg, args.sim_steps)
            _log(f"  {entry['sim_env_steps_per_s']:.0f} env-steps/s")
            _log(f"threads={threads}: TorchRL PPO, {args.iterations} iterations ...")
            with OthersMonitor() as mon:
                entry["torchrl"] = run_torchrl(cfg, args.iterations)
            entry["torchrl"]["others_cpu_cores"] = mon.record()
            rate = entry["torchrl"]["env_steps_per_s"]
            entry["torchrl"]["sim_share"] = rate / entry["sim_env_steps_per_s"]
            entry["torchrl"]["learner_share"] = 1.0 - entry["torchrl"]["sim_share"]
            _log(
                f"  {rate:.0f} env-steps/s (collection {entry['torchrl']['collect_share']:.0%}, "
                f"simulator {entry['torchrl']['sim_share']:.0%} of each env-step; others' CPU {_fmt(entry['torchrl'])})"
            )
            for label, overrides in variants.items():
                _log(f"threads={threads}: TorchRL PPO, variant {label} ({', '.join(overrides)}) ...")
                vcfg = dataclasses.replace(apply_overrides(cfg, overrides), log_dir=f"{tmp}/torchrl_{key}_{label}")
                with OthersMonitor() as mon:
                    run = run_torchrl(vcfg, args.iterations)
                run["others_cpu_cores"] = mon.record()
                run["overrides"] = overrides
                run["sim_share"] = run["env_steps_per_s"] / entry["sim_env_steps_per_s"]
                run["vs_preset"] = run["env_steps_per_s"] / rate
                entry.setdefault("variants", {})[label] = run
                _log(
                    f"  {run['env_steps_per_s']:.0f} env-steps/s ({run['vs_preset']:.2f}x the preset; simulator "
                    f"{run['sim_share']:.0%} of each env-step; others' CPU {_fmt(run)})"
                )
            if not args.no_sb3:
                _log(f"threads={threads}: SB3 PPO, {args.iterations} iterations ...")
                sb3_cfg = dataclasses.replace(cfg, log_dir=f"{tmp}/sb3_{key}")
                with OthersMonitor() as mon:
                    entry["sb3"] = run_sb3(sb3_cfg, args.iterations)
                entry["sb3"]["others_cpu_cores"] = mon.record()
                sb3_rate = entry["sb3"]["env_steps_per_s"]
                entry["sb3"]["sim_share"] = sb3_rate / entry["sim_env_steps_per_s"]
                entry["sb3"]["learner_share"] = 1.0 - entry["sb3"]["sim_share"]
                entry["ratio_vs_sb3"] = rate / sb3_rate
                _log(
                    f"  {sb3_rate:.0f} env-steps/s (collection {entry['sb3']['collect_share']:.0%}; others' CPU {_fmt(entry['sb3'])}); "
                    f"TorchRL / SB3 = {entry['ratio_vs_sb3']:.2f}"
                )
            results["runs"][key] = entry
    best = max(results["runs"].values(), key=lambda e: e["torchrl"]["env_steps_per_s"])
    results["best_env_steps_per_s"] = best["torchrl"]["env_steps_per_s"]
    # Issue "The tracker learns more per CPU-hour": >= 2,500 env-steps/s end to end on 2 cores with the history
    # encoder, and >= 0.5 of the simulator-alone rate measured in the same run.
    results["goal"] = {"env_steps_per_s_2_cores": 2500, "sim_share": 0.5, "ratio_vs_sb3": 2.0}
    if "t2" in results["runs"]:
        t2 = results["runs"]["t2"]
        results["goal_met"] = {
            "env_steps_per_s_2_cores": bool(t2["torchrl"]["env_steps_per_s"] >= 2500),
            "sim_share": bool(t2["torchrl"]["sim_share"] >= 0.5),
            "ratio_vs_sb3": bool(t2["ratio_vs_sb3"] >= 2.0) if "sb3" in t2 else None,
        }
    results["machine"] = machine_record(start, snapshot())
    for key, e in results["runs"].items():
        line = f"{key}: torchrl {e['torchrl']['env_steps_per_s']:.0f} env-steps/s"
        if "sb3" in e:
            line += f", sb3 {e['sb3']['env_steps_per_s']:.0f}, ratio {e['ratio_vs_sb3']:.2f}"
        for label, run in e.get("variants", {}).items():
            line += f"; {label} {run['env_steps_per_s']:.0f} ({run['vs_preset']:.2f}x)"
        print(line)
    if args.json:
        print(json.dumps(results, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
