"""``teleopit bench env [--json]``: tracking-env throughput against the physics ceiling of the same model.

Reports single-env steps/s; batched env-steps/s for N in {16, 64, 256} with 1 and 2 threads; and the
physics ceiling: a seeded benchmark rollout (actions: seeded Gaussian, std 0.3, on the NoHistory train
env; resets included) records every control step's ctrl and the states written by resets, and the same
sequence is replayed with physics alone (``mujoco.batch`` stepping 4 substeps, no MDP terms) on the
same batched model. ``ratio`` = best single-thread batched env rate / replay rate of that N.
With ``--json`` the last stdout line is one JSON object; progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import gymnasium as gym
import mujoco.batch
import numpy as np

import teleopit_envs  # noqa: F401
from benchmarks.machine import machine_record, snapshot
from teleopit_envs.tracking.factory import make_g1track_vector


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _make_vector(n: int, threads: int, motions: str):
    return make_g1track_vector(n, history=True, rewind=True, motions=motions, nthread=threads)


def run_env(n: int, threads: int, steps: int, motions: str, record: bool = False):
    """Env-steps/s of the full vector env (history + rewind + autoreset by mask); optionally record for replay."""
    env = _make_vector(n, threads, motions)
    core = env.unwrapped.core
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.normal(0.0, 0.3, size=(steps, n, 29)).astype(np.float32)
    rec = {"ctrl": [], "reset": []}
    t0 = time.perf_counter()
    for k in range(steps):
        _, _, te, tr, _ = env.step(actions[k])
        if record:
            rec["ctrl"].append(core.ctrl.copy())
        done = te | tr
        if done.any():
            env.reset(options={"reset_mask": done})
            if record:
                rec["reset"].append((k, np.nonzero(done)[0], core.qpos[done].copy(), core.qvel[done].copy()))
    rate = steps * n / (time.perf_counter() - t0)
    if record:
        rec["qpos0"], rec["qvel0"] = None, None
    return rate, env, rec


def replay_physics(env, rec: dict, threads: int, qpos0: np.ndarray, qvel0: np.ndarray) -> float:
    """Env-steps/s of physics alone over the recorded sequence (same batched model, 4 substeps a step)."""
    core = env.unwrapped.core
    batch = mujoco.batch.Batch(core.model, nsim=core.num_envs, nthread=threads)
    qpos, qvel, ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
    qpos[:], qvel[:] = qpos0, qvel0
    batch.forward()
    resets = {k: (ids, q, v) for k, ids, q, v in rec["reset"]}
    steps = len(rec["ctrl"])
    t0 = time.perf_counter()
    for k in range(steps):
        ctrl[:] = rec["ctrl"][k]
        batch.step(nstep=core.cfg.decimation)
        if k in resets:
            ids, q, v = resets[k]
            qpos[ids], qvel[ids] = q, v
    return steps * core.num_envs / (time.perf_counter() - t0)


def run_single(steps: int, motions: str) -> float:
    env = gym.make("Teleopit/G1Track-v0", motions=motions)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, te, tr, _ = env.step(rng.normal(0.0, 0.3, 29).astype(np.float32))
        if te or tr:
            env.reset()
    return steps / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="teleopit bench env", description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="last stdout line = one JSON object")
    parser.add_argument("--sizes", type=int, nargs="+", default=[16, 64, 256])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--env-steps", type=int, default=20000, help="env-steps per measurement (split over N)")
    parser.add_argument("--motions", default="builtin", help="clips: 'builtin' (default, no data needed) or a path")
    args = parser.parse_args(argv)

    start = snapshot()
    results: dict = {"single_env_steps_per_s": None, "batched": {}, "ceiling": {}}
    _log("single env ...")
    results["single_env_steps_per_s"] = run_single(min(2000, args.env_steps), args.motions)
    _log(f"  {results['single_env_steps_per_s']:.0f} steps/s")
    for n in args.sizes:
        steps = max(50, args.env_steps // n)
        for threads in args.threads:
            # Record on the single-thread run; the replay starts from the state after its first reset.
            env0 = _make_vector(n, threads, args.motions)
            env0.reset(seed=0)
            q0, v0 = env0.unwrapped.core.qpos.copy(), env0.unwrapped.core.qvel.copy()
            rate, env, rec = run_env(n, threads, steps, args.motions, record=True)
            replay = replay_physics(env, rec, threads, q0, v0)
            results["batched"][f"n{n}_t{threads}"] = rate
            results["ceiling"][f"n{n}_t{threads}"] = replay
            _log(
                f"N={n:4d} threads={threads}: env {rate:8.0f} env-steps/s   physics replay {replay:8.0f}   ratio {rate / replay:.2f}"
            )
    best_n = max(args.sizes, key=lambda n: results["batched"].get(f"n{n}_t1", 0))
    results["ratio"] = results["batched"][f"n{best_n}_t1"] / results["ceiling"][f"n{best_n}_t1"]
    results["ratio_n"] = best_n
    if 2 in args.threads and 1 in args.threads:
        results["thread_scaling"] = {f"n{n}": results["batched"][f"n{n}_t2"] / results["batched"][f"n{n}_t1"] for n in args.sizes}
    results["action_source"] = "seeded Gaussian actions (std 0.3), train mode, resets by mask"
    results["machine"] = machine_record(start, snapshot())
    print(f"ratio (best 1-thread env / physics replay, N={best_n}): {results['ratio']:.2f}")
    if args.json:
        print(json.dumps(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
