"""``teleopit view``: the reasons it refuses (exit 2), and dm_control's viewer on a virtual display with the
shipped policy acting, step for step as a headless rollout of the same dm env."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dm_control", reason="dm-control is not installed (the [dmc] extra)")

from teleopit.view import main

REPO = Path(__file__).resolve().parents[2]
POLICY = REPO / "assets" / "policies" / "g1track.pt"
SUMMARY = re.compile(r"teleopit view: g1track, (\d+) steps, (\d+) episode\(s\), return (\S+), policy (\S+); ended: (.+)")


def test_refusals_exit_2_with_one_line_saying_why(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("MUJOCO_GL", "egl")  # restored afterwards, whatever the command sets
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["--task", "g1track"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "needs a display" in err and "DISPLAY" in err
    monkeypatch.setenv("DISPLAY", ":4242")
    assert main(["--task", "g1track", "--policy", str(tmp_path / "none.pt")]) == 2
    assert "none.pt: no such policy file" in capsys.readouterr().err
    assert main(["--task", "handretarget", "--policy", str(POLICY)]) == 2
    assert "takes no policy" in capsys.readouterr().err


def test_a_display_that_does_not_answer_exits_2():
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env.update(DISPLAY=":4242", MUJOCO_GL="egl")  # no X server there
    out = subprocess.run([sys.executable, "-m", "teleopit.cli", "view", "--task", "g1track"], env=env, cwd=REPO,
                         capture_output=True, text=True, timeout=120, check=False)  # fmt: skip
    assert out.returncode == 2, out.stderr
    assert "teleopit view: GLFW could not open the display ':4242'" in out.stderr


def _xwd_rgb(path: Path) -> np.ndarray:
    """(H, W, 3) pixels of Xvfb's ``-fbdir`` screen file (X window dump, 32 bits per pixel, BGRX)."""
    import struct

    raw = path.read_bytes()
    hdr = struct.unpack(">25I", raw[:100])
    size, w, h, bits, line, ncolors = hdr[0], hdr[4], hdr[5], hdr[11], hdr[12], hdr[19]
    assert bits == 32, f"{path}: {bits} bits per pixel"
    start = size + 12 * ncolors
    px = np.frombuffer(raw[start : start + line * h], dtype=np.uint8).reshape(h, line)[:, : 4 * w].reshape(h, w, 4)
    return px[:, :, [2, 1, 0]].astype(int)


def _headless_return(steps: int) -> float:
    from teleopit_agents.policy import TrackingPolicy
    from teleopit_envs.dm import load

    policy = TrackingPolicy.load(POLICY)
    env = load("g1track", seed=0, motions="builtin", eval=True)
    ts, total = env.reset(), 0.0
    for _ in range(steps):
        ts = env.step(policy.act_from_env_obs(ts.observation).astype(np.float32))
        total += float(ts.reward)
    env.close()
    return total


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb is not installed (apt-get install --no-install-recommends xvfb); "
                    "teleopit view needs a display")  # fmt: skip
@pytest.mark.skipif(not POLICY.exists(), reason=f"{POLICY} not found")
def test_view_runs_the_policy_in_dm_controls_viewer_on_a_virtual_display(tmp_path):
    n = next(k for k in range(90, 200) if not os.path.exists(f"/tmp/.X11-unix/X{k}") and not os.path.exists(f"/tmp/.X{k}-lock"))
    xvfb = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1280x1024x24", "-fbdir", str(tmp_path), "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    screen = tmp_path / "Xvfb_screen0"
    view = None
    try:
        t0 = time.monotonic()
        while not (screen.exists() and os.path.exists(f"/tmp/.X11-unix/X{n}")) and time.monotonic() - t0 < 20:
            time.sleep(0.05)
        # MUJOCO_GL=egl as the project exports it: the command must switch to GLFW itself
        env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
        env.update(DISPLAY=f":{n}", MUJOCO_GL="egl", PYOPENGL_PLATFORM="egl")
        cmd = [sys.executable, "-m", "teleopit.cli", "view", "--task", "g1track", "--policy", str(POLICY), "--steps", "60"]
        view = subprocess.Popen(cmd, env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        frames = []
        while view.poll() is None and time.monotonic() - t0 < 240:
            img = _xwd_rgb(screen)
            if img.std() > 10:  # a rendered scene, not the empty screen
                frames.append(img)
            time.sleep(0.3)
        out, err = view.communicate(timeout=30)
        assert view.returncode == 0, err
        m = SUMMARY.search(out)
        assert m, out
        assert (m[1], m[2], m[5]) == ("60", "1", "60 steps")
        assert float(m[3]) == _headless_return(60)  # the viewer ran the policy on the task, step for step
        assert len(frames) >= 2, "the viewer's window never showed a scene"
        # seed 0 starts the builtin "stepping" clip: the robot moves in the window
        moved = (np.abs(frames[0] - frames[-1]).max(axis=2) > 24).sum()
        assert moved > 500, f"the window did not follow the simulation ({moved} pixels changed)"
    finally:
        if view is not None and view.poll() is None:
            view.kill()
            view.wait(10)
        xvfb.terminate()
        xvfb.wait(10)
