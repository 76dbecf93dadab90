"""``teleopit bench teleop``: the runtime on a replayed stream over loopback TCP, measured.

Reports per path latency from frame arrival to command out (body = control loop publishing joint
targets, hands = hand driver command, view = neck command) p50 / p99, with the compute part alone;
achieved rate and jitter of every loop; dropped (overwritten) and stale counts; CPU use of the
process; the machine's load average. Goals (camera off): p99 <= 10 ms per path, control loops within
5 % of their rates, no drift over a soak (``--soak 600``; 120 s in CI: ``tests/teleop/test_soak.py``).

``--soak S [--window W]`` runs one session for S seconds (the replay loops) and reports per window of
W seconds (default 30) each loop's achieved tick rate and command rate, each path's latency and
compute p50 / p99, stale / overwritten / late counts, the process tree's RSS and CPU, the load
average, and the drift between the first and the last window (rate change %, p99 change, RSS growth
and the least-squares RSS slope over all windows). The soak runs with the camera off unless
``--camera on``. The windows come from :meth:`TeleopRuntime.stats_snapshot` (read-only copies).

Example:
    teleopit bench teleop --policy assets/policies/g1track.pt --duration 30 --json bench_teleop.json
    teleopit bench teleop --soak 600 --window 30 --json soak.json
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from collections import Counter
from collections.abc import Sequence

import numpy as np

from teleopit_teleop.runtime.runtime import DEFAULT_POLICY, TeleopConfig, TeleopError, TeleopRuntime

PATHS = (("body", "control"), ("hands", "hands"), ("view", "view"))  # path -> the loop that commands it
PATH_NAMES = tuple(p for p, _ in PATHS)


def _cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def run_bench(policy: str, duration_s: float, robot: str = "sim", input_spec: str = "replay:builtin",
              camera: bool = True) -> dict:  # fmt: skip
    """Run the runtime for ``duration_s`` and return the measurements."""

    cfg = TeleopConfig(input=input_spec, robot=robot, policy=policy, duration_s=duration_s, auto_mocap_s=1.0, camera=camera)
    rt = TeleopRuntime(cfg)
    load_before = os.getloadavg()
    cpu0, wall0 = _cpu_s(), time.monotonic()
    code = rt.run()
    cpu, wall = _cpu_s() - cpu0, time.monotonic() - wall0
    s = rt.summary()
    loops = s["loops"]
    rates = {"robot_link": rt.config.robot_hz, "control": rt.config.control_hz}
    drift = {}
    for name, target in rates.items():
        st = loops[name]
        drift[name] = {"target_hz": target, "achieved_hz": st.get("rate_hz", 0.0),
                       "within_5pct": abs(st.get("rate_hz", 0.0) - target) <= 0.05 * target}  # fmt: skip
    paths = {}
    for path, loop in PATHS:
        st = loops[loop]
        paths[path] = {k: st.get(k) for k in ("latency_ms_p50", "latency_ms_p99", "compute_ms_p50", "compute_ms_p99")}
    return {
        "exit_code": code, "duration_s": wall, "paths": paths, "loops": loops, "rates": drift,
        "xr": s["xr"], "reference_stale_ticks": s["reference_stale_ticks"], "events": s["events"], "final_mode": s["mode"],
        "robot_link_stale_commands": rt.link.stale_commands,
        "cpu": {"process_cpu_s": cpu, "cores_used": cpu / wall if wall else 0.0, "ncpu": os.cpu_count()},
        "load_avg": {"before": load_before, "after": os.getloadavg()},
    }  # fmt: skip


# ---------------------------------------------------------------------------------------------- soak
def new_samples(prev: Sequence[float], cur: Sequence[float]) -> list[float]:
    """The samples appended to a bounded (oldest-dropping) buffer between two copies of it.

    ``cur`` is ``(prev + new)[-maxlen:]``, so the new samples follow the longest suffix of ``prev``
    that ``cur`` starts with. With no overlap (more new samples than the buffer holds, or ``prev``
    empty) all of ``cur`` is new: the window's newest ``maxlen`` samples.
    """
    if not cur:
        return []
    if not prev:
        return list(cur)
    p, c = np.asarray(prev, float), np.asarray(cur, float)
    for j in np.flatnonzero(p == c[0]):  # smallest j first: the longest overlap
        m = len(p) - int(j)
        if m <= len(c) and np.array_equal(p[j:], c[:m]):
            return list(cur[m:])
    return list(cur)


def ls_slope(x: Sequence[float], y: Sequence[float]) -> float:
    """Least-squares slope dy/dx of a straight line through the points (0 with fewer than two)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2 or np.ptp(x) == 0:
        return 0.0
    xc = x - x.mean()
    return float(np.dot(xc, y - y.mean()) / np.dot(xc, xc))


def _pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(np.asarray(values) * 1e3, q)) if values else None


class ProcessTree:
    """RSS and CPU time of this process and its children (hand / camera / viewer processes), via psutil."""

    def __init__(self) -> None:
        try:
            import psutil
        except ImportError as exc:  # pragma: no cover - psutil is in the [bench] extra
            raise RuntimeError("bench teleop --soak needs psutil: pip install -e '.[bench]'") from exc
        self._psutil = psutil
        self.root = psutil.Process()
        self._cpu: dict[int, float] = {}

    def sample(self) -> dict:
        """``rss_mb`` (sum over the tree), ``cpu_s`` (CPU time used since the previous sample), ``procs``."""
        ps = self._psutil
        procs = [self.root]
        try:
            procs += self.root.children(recursive=True)
        except ps.Error:
            pass
        rss, cpu_delta, seen = 0, 0.0, {}
        for proc in procs:
            try:
                with proc.oneshot():
                    mem, t = proc.memory_info().rss, proc.cpu_times()
            except ps.Error:  # exited between listing and reading
                continue
            rss += mem
            seen[proc.pid] = t.user + t.system
            cpu_delta += max(0.0, seen[proc.pid] - self._cpu.get(proc.pid, 0.0))
        self._cpu = seen
        return {"rss_mb": rss / 2**20, "cpu_s": cpu_delta, "procs": len(seen)}


def soak_window(a: dict, b: dict, tree: dict, t0: float) -> dict:
    """One window from two :meth:`TeleopRuntime.stats_snapshot` results ``a`` (start) and ``b`` (end)."""
    wall = b["t"] - a["t"]
    loops = {}
    for name, lb in b["loops"].items():
        la = a["loops"].get(name, {"ticks": 0, "late": 0, "outputs": 0, "t_last": 0.0, "restarts": 0})
        ticks, dt = lb["ticks"] - la["ticks"], lb["t_last"] - la["t_last"]
        loops[name] = {"ticks": ticks, "rate_hz": ticks / dt if ticks > 0 and dt > 0 and la["ticks"] else ticks / wall,
                       "output_hz": (lb["outputs"] - la["outputs"]) / wall, "late": lb["late"] - la["late"],
                       "restarts": lb["restarts"] - la["restarts"], "target_hz": lb["rate_hz"], "alive": lb["alive"]}  # fmt: skip
    paths = {}
    for path, loop in PATHS:
        la, lb = a["loops"].get(loop), b["loops"].get(loop)
        if lb is None:
            continue
        lat = new_samples(la["latency_s"] if la else [], lb["latency_s"])
        comp = new_samples(la["compute_s"] if la else [], lb["compute_s"])
        paths[path] = {"latency_ms_p50": _pct(lat, 50), "latency_ms_p99": _pct(lat, 99), "n_latency": len(lat),
                       "compute_ms_p50": _pct(comp, 50), "compute_ms_p99": _pct(comp, 99), "n_compute": len(comp)}  # fmt: skip
    counts = {"xr_published": b["xr"]["published"] - a["xr"]["published"],
              "xr_overwritten": b["xr"]["overwritten"] - a["xr"]["overwritten"],
              "reference_stale_ticks": b["reference_stale_ticks"] - a["reference_stale_ticks"],
              **{f"link_{k}": v - a["link"][k] for k, v in b["link"].items()},
              "policy_steps": b["policy_steps"] - a["policy_steps"]}  # fmt: skip
    return {"t_end_s": b["t"] - t0, "wall_s": wall, "mode": b["mode"], "loops": loops, "paths": paths, "counts": counts,
            "rss_mb": tree["rss_mb"], "cpu_cores": tree["cpu_s"] / wall if wall > 0 else 0.0, "procs": tree["procs"],
            "load_avg": tree["load_avg"]}  # fmt: skip


def soak_drift(windows: list[dict], rss_start_mb: float) -> dict:
    """First vs last window: rate change % per fixed-rate loop, p99 change per path, RSS growth and slope."""
    first, last = windows[0], windows[-1]
    rates = {}
    for name, lf in first["loops"].items():
        ll = last["loops"].get(name)
        if lf["target_hz"] and ll is not None:
            change = 100.0 * (ll["rate_hz"] - lf["rate_hz"]) / lf["rate_hz"] if lf["rate_hz"] else None
            rates[name] = {"first_hz": lf["rate_hz"], "last_hz": ll["rate_hz"], "change_pct": change}
    p99 = {}
    for path, pf in first["paths"].items():
        pl = last["paths"].get(path, {})
        for key in ("latency_ms_p99", "compute_ms_p99"):
            f, l_ = pf.get(key), pl.get(key)
            change = l_ - f if f is not None and l_ is not None else None
            p99.setdefault(path, {})[key.replace("_ms_p99", "_p99_change_ms")] = change
    t_min = [w["t_end_s"] / 60.0 for w in windows]
    rss = [w["rss_mb"] for w in windows]
    return {"rates": rates, "p99": p99, "rss_growth_mb": last["rss_mb"] - first["rss_mb"],
            "rss_growth_from_start_mb": last["rss_mb"] - rss_start_mb, "rss_slope_mb_per_min": ls_slope(t_min, rss)}  # fmt: skip


def run_soak(policy: str, duration_s: float, window_s: float = 30.0, robot: str = "sim", input_spec: str = "replay:builtin",
             camera: bool = False, record: str | None = None, hands_process: bool = True) -> dict:  # fmt: skip
    """One session of ``duration_s`` (the replay loops), reported per window of ``window_s``.

    The runtime runs without its own duration; its supervision callback takes a snapshot at each
    window boundary and stops the run after the last one (``record``: the MCAP file covers the run).
    """

    if not duration_s > 0:
        raise ValueError(f"bench teleop --soak must be > 0 s, got {duration_s}")
    if not 0 < window_s <= duration_s:
        raise ValueError(f"bench teleop --window must be in (0, --soak={duration_s}] s, got {window_s}")
    cfg = TeleopConfig(input=input_spec, robot=robot, policy=policy, duration_s=None, auto_mocap_s=1.0, camera=camera,
                       record=record, hands_process=hands_process)  # fmt: skip
    rt = TeleopRuntime(cfg)
    tree = ProcessTree()
    bounds = [float(b) for b in np.arange(window_s, duration_s - 1e-9, window_s)] + [float(duration_s)]
    state: dict = {"snaps": [], "trees": [], "t0": None}
    load_before = os.getloadavg()

    def take(r) -> None:
        state["snaps"].append(r.stats_snapshot())
        state["trees"].append({**tree.sample(), "load_avg": os.getloadavg()})

    def on_tick(r) -> None:
        now = time.monotonic()
        if state["t0"] is None:
            state["t0"] = now
            take(r)
            return
        k = len(state["snaps"]) - 1  # windows done
        if k < len(bounds) and now - state["t0"] >= bounds[k]:
            take(r)
            if k + 1 == len(bounds):
                r.supervisor.stop_requested.set()

    wall0 = time.monotonic()
    code = rt.run(on_tick)
    wall = time.monotonic() - wall0
    snaps, trees, t0 = state["snaps"], state["trees"], state["t0"]
    windows = [soak_window(a, b, tr, t0) for a, b, tr in zip(snaps, snaps[1:], trees[1:], strict=False)]
    s = rt.summary()
    mode_changes = [detail for _, kind, detail in list(rt.events.events) if kind == "mode"]
    res = {
        "exit_code": code, "duration_s": wall, "soak_s": duration_s, "window_s": window_s, "completed": len(windows) == len(bounds),
        "config": {"robot": robot, "input": input_spec, "policy": policy, "camera": camera, "record": record},
        "final_mode": s["mode"], "failure": s["failure"], "mode_changes": mode_changes, "events": dict(Counter(s["events"])),
        "restarts": {name: st["restarts"] for name, st in s["loops"].items()}, "loops": s["loops"], "xr": s["xr"],
        "windows": windows, "drift": soak_drift(windows, trees[0]["rss_mb"]) if windows else None,
        "rss_start_mb": trees[0]["rss_mb"] if trees else None,
        "load_avg": {"before": load_before, "after": os.getloadavg()}, "ncpu": os.cpu_count(),
    }  # fmt: skip
    if rt.recorder is not None:
        res["recorder"] = {"messages": rt.recorder.messages, "error": rt.recorder.error, "dropped": dict(rt.recorder.dropped)}
    return res


def _f(v: float | None, fmt: str = ".2f") -> str:
    return "-" if v is None else format(v, fmt)


def print_soak(res: dict) -> None:
    print(f"bench teleop --soak {res['soak_s']:.0f} s (window {res['window_s']:.0f} s): {res['duration_s']:.1f} s, exit "
          f"{res['exit_code']}, final mode {res['final_mode']}, camera {'on' if res['config']['camera'] else 'off'}")  # fmt: skip
    print("  t_end  link_Hz  ctrl_Hz  hands/s  view/s  body_p99  hands_p99  view_p99  (ms; n)  overwr  stale  late  "
          "rss_MB  cores  load1  mode")  # fmt: skip
    for w in res["windows"]:
        lp, pa, c = w["loops"], w["paths"], w["counts"]
        p99 = [f"{_f(pa.get(p, {}).get('latency_ms_p99'), '.1f')};{pa.get(p, {}).get('n_latency', 0)}" for p in PATH_NAMES]
        late = sum(v["late"] for v in lp.values())
        print(f"  {w['t_end_s']:5.0f}  {lp['robot_link']['rate_hz']:7.1f}  {lp['control']['rate_hz']:7.2f}  "
              f"{lp.get('hands', {}).get('output_hz', 0.0):7.1f}  {lp.get('view', {}).get('output_hz', 0.0):6.1f}  "
              f"{p99[0]:>8}  {p99[1]:>9}  {p99[2]:>8}            {c['xr_overwritten']:6d}  {c['reference_stale_ticks']:5d}  "
              f"{late:4d}  {w['rss_mb']:6.1f}  {w['cpu_cores']:5.2f}  {w['load_avg'][0]:5.2f}  {w['mode']}")  # fmt: skip
    d = res["drift"]
    if d:
        rates = ", ".join(f"{n} {_f(r['change_pct'], '+.2f')} %" for n, r in d["rates"].items())
        p99 = ", ".join(f"{p} {_f(v['latency_p99_change_ms'], '+.1f')} ms" for p, v in d["p99"].items())
        print(f"  drift first -> last window: rate {rates}; latency p99 {p99}; RSS {d['rss_growth_mb']:+.1f} MB "
              f"({d['rss_growth_from_start_mb']:+.1f} MB from start), slope {d['rss_slope_mb_per_min']:+.2f} MB/min")  # fmt: skip
    print(f"  restarts {res['restarts']}; failure {res['failure']}; mode changes {res['mode_changes']}")
    print(f"  load {res['load_avg']['before']} -> {res['load_avg']['after']} on {res['ncpu']} cpus")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="teleopit bench teleop", description=__doc__.splitlines()[0])
    p.add_argument("--policy", default=str(DEFAULT_POLICY))
    p.add_argument("--duration", type=float, default=30.0, help="seconds (one report over the run)")
    p.add_argument("--soak", type=float, default=None, metavar="S", help="soak: one S-second session reported per window "
                   "(600 for the 10-minute soak); --duration is then unused")  # fmt: skip
    p.add_argument("--window", type=float, default=30.0, metavar="W", help="soak window in seconds (default 30)")
    p.add_argument("--camera", default=None, choices=("on", "off"), help="neck camera process (sim; default on, off with --soak)")
    p.add_argument("--robot", default="sim", choices=("sim", "fake"))
    p.add_argument("--json", default=None, help="write the results here")
    args = p.parse_args(argv)
    try:
        if args.soak is not None:
            res = run_soak(args.policy, args.soak, args.window, args.robot, camera=args.camera == "on")
        else:
            res = run_bench(args.policy, args.duration, args.robot, camera=args.camera != "off")
    except (TeleopError, ValueError) as exc:
        print(f"bench teleop: {exc}", file=sys.stderr)
        return 2
    if args.soak is not None:
        print_soak(res)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(res, fh, indent=1, default=str)
        return 0 if res["exit_code"] == 0 and res["failure"] is None else 1
    print(f"bench teleop: {res['duration_s']:.1f} s, exit {res['exit_code']}, final mode {res['final_mode']}")
    for path, st in res["paths"].items():
        print(f"  {path:<6} arrival->command p50 {st['latency_ms_p50'] or float('nan'):.2f} / p99 {st['latency_ms_p99'] or float('nan'):.2f} ms; "
              f"compute p50 {st['compute_ms_p50'] or float('nan'):.2f} / p99 {st['compute_ms_p99'] or float('nan'):.2f} ms")  # fmt: skip
    for name, st in res["loops"].items():
        print(f"  loop {name:<11} {st.get('rate_hz', 0.0):7.2f} Hz ticks, {st.get('output_hz', 0.0):7.2f} Hz commands, jitter p99 {st.get('jitter_ms_p99', float('nan')):.2f} ms, "
              f"{int(st['late'])} late, {st['restarts']} restarts")  # fmt: skip
    print(f"  xr: {res['xr']}; stale ticks {res['reference_stale_ticks']}")
    print(
        f"  cpu {res['cpu']['cores_used']:.2f} cores of {res['cpu']['ncpu']}; load {res['load_avg']['before']} -> {res['load_avg']['after']}"
    )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1, default=str)
    return 0 if res["exit_code"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
