"""What the meshcat viewer costs during a teleop run: ``python -m teleopit_teleop.viewer.bench``.

Runs the runtime as ``teleopit teleop --input replay:builtin --robot sim --viewer meshcat`` would
(shipped policy, neck camera on, no recording) for ``--duration`` seconds, optionally with a headless
chromium (software WebGL) connected to the viewer, and prints the viewer process's update rate and
CPU share after loading, the browser's CPU share, and the runtime's loop rates. ``--json F`` saves it.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from teleopit_teleop.runtime.runtime import DEFAULT_POLICY, TeleopConfig, TeleopRuntime


def chromium_command(url: str, profile: str, size: str = "800,600") -> list[str]:
    """Debian's chromium, headless, software WebGL, no background traffic, a throwaway profile."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        raise FileNotFoundError("chromium is not installed (apt-get install --no-install-recommends chromium)")
    return [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
            "--use-angle=swiftshader", "--enable-unsafe-swiftshader", f"--window-size={size}", url]  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m teleopit_teleop.viewer.bench", description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--browser", action="store_true", help="connect a headless chromium to the viewer")
    p.add_argument("--no-viewer", action="store_true", help="the same run without the viewer (the baseline)")
    p.add_argument("--policy", default=None)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    import psutil

    viewer = "none" if args.no_viewer else "meshcat"
    rt = TeleopRuntime(TeleopConfig(policy=args.policy or str(DEFAULT_POLICY), viewer=viewer, duration_s=args.duration))
    state: dict = {"browser": None}
    profile = tempfile.mkdtemp(prefix="teleopit-chromium-")

    def on_tick(r) -> None:
        if args.browser and state["browser"] is None and r.viewer is not None and r.viewer.ready():
            state["browser"] = subprocess.Popen(chromium_command(r.viewer.web_url, profile), stdout=subprocess.DEVNULL,
                                                stderr=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
            state["t_browser"] = time.monotonic()
        b = state["browser"]
        if b is not None and "cpu0" not in state and time.monotonic() - state["t_browser"] > 5.0:  # after the page loaded
            procs = [psutil.Process(b.pid), *psutil.Process(b.pid).children(recursive=True)]
            state["procs"], state["t0"] = procs, time.monotonic()
            state["cpu0"] = sum(sum(x.cpu_times()[:2]) for x in procs)
        if "cpu0" in state:
            try:
                state["cpu1"] = sum(sum(x.cpu_times()[:2]) for x in state["procs"])
                state["t1"] = time.monotonic()
            except psutil.NoSuchProcess:
                pass

    code = rt.run(on_tick)
    summary = rt.summary()
    if state["browser"] is not None:
        os.killpg(state["browser"].pid, signal.SIGTERM)
        state["browser"].wait(20)
    shutil.rmtree(profile, ignore_errors=True)
    out = {"viewer": summary.get("viewer"), "browser_cpu_cores": None, "load_avg": list(psutil.getloadavg()),
           "loops": {k: round(v.get("rate_hz", 0.0), 1) for k, v in summary["loops"].items()}}  # fmt: skip
    if "cpu1" in state:
        out["browser_cpu_cores"] = (state["cpu1"] - state["cpu0"]) / (state["t1"] - state["t0"])
    print(json.dumps(out, indent=1, default=str))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1, default=str)
    return code


if __name__ == "__main__":
    sys.exit(main())
