"""Heartbeats: a stalled worker thread or a SIGSTOPped child process is detected, killed and restarted, with an event.

Real stalls only: a tick blocked on an event, a child stopped by ``SIGSTOP``. Every wait is bounded and
waits on a condition (sized for a loaded 2-core machine: the stall limit is 3 s, a new child takes seconds).
"""

import json
import os
import signal
import threading
import time

import numpy as np
import pytest

from teleopit_teleop.runtime.heartbeat import STALL_PERIODS, Heartbeat, HeartbeatWriter
from teleopit_teleop.runtime.workers import EventLog, Supervisor, Worker


def _wait(cond, timeout_s: float, poll=None) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if poll is not None:
            poll()
        if cond():
            return True
        time.sleep(0.01)
    return cond()


def test_heartbeat_silence_and_limits():
    hb = Heartbeat(period_s=0.1, stall_periods=30, startup_s=60.0)
    try:
        hb.started()
        t0 = time.monotonic_ns()
        silence, limit = hb.silence(t0 + int(10e9))
        assert limit == 60.0 and silence == pytest.approx(10.0, abs=0.5)  # before the first beat: start-up grace
        assert not hb.stalled(t0 + int(59e9)) and hb.stalled(t0 + int(61e9))
        child = HeartbeatWriter(hb.name, period_s=0.1)
        child.beat()
        beat_ns = hb.channel.read().stamp_ns
        assert hb.silence(beat_ns + int(1e9)) == (pytest.approx(1.0), pytest.approx(3.0))
        assert not hb.stalled(beat_ns + int(2.9e9)) and hb.stalled(beat_ns + int(3.1e9))
        child.beat()  # within a quarter period of the last: not written again
        assert child.beats == 1
        hb.started()  # a new child: the old beats do not count for it
        assert hb.silence()[1] == 60.0
        child.channel.close()
    finally:
        hb.close()


@pytest.mark.parametrize("critical", [False, True])
def test_stalled_worker_thread_is_reported_and_treated_as_dead(critical):
    events = EventLog()
    sup = Supervisor(events)
    release = threading.Event()
    ticks = {"n": 0, "blocked": 0}

    def tick():
        ticks["n"] += 1
        if ticks["n"] == 5 and not ticks["blocked"]:
            ticks["blocked"] = 1
            release.wait(60.0)  # a real stall: the tick does not return

    hooks = []
    sup.failure_hooks.append(lambda: hooks.append(time.monotonic()))
    w = sup.add(Worker("blocky", tick, 50.0, critical=critical))
    assert w.stall_s == pytest.approx(STALL_PERIODS * 0.1)
    sup.start()
    try:
        if critical:
            assert _wait(sup.critical_failed.is_set, 30.0, sup.poll)
            assert hooks and sup.stop_requested.is_set() and sup.failure.startswith("blocky")
            assert events.kinds()[:2] == ["worker_stalled", "critical_failure"]
        else:
            assert _wait(lambda: w.restarts >= 1 and ticks["n"] > 20, 30.0, sup.poll)
            kinds = events.kinds()
            assert kinds[:3] == ["worker_stalled", "worker_failed", "worker_restarted"] and not hooks
            assert "stalled" in next(d for _, k, d in events.events if k == "worker_failed")
            n = ticks["n"]
            release.set()  # the abandoned thread's tick returns: it exits without another tick or a failure
            assert _wait(lambda: ticks["n"] > n + 10, 10.0, sup.poll)
            assert w.alive and w.stalls == 1 and events.kinds().count("worker_failed") == 1
    finally:
        release.set()
        sup.stop()


def test_rates_are_what_was_delivered_over_the_run():
    from teleopit_teleop.runtime.workers import LoopStats

    st = LoopStats()
    for k in range(101):  # 100 Hz for 1 s, then nothing (a stalled loop) until the run ends at 4 s
        st.tick(10.0 + 0.01 * k)
        if k % 2:
            st.output(0.001)  # every other tick delivers
    assert st.summary(100.0)["rate_hz"] == pytest.approx(100.0)  # up to the last tick: looks healthy
    s = st.summary(100.0, t_end=14.0)
    assert s["rate_hz"] == pytest.approx(100 / 4.0) and s["output_hz"] == pytest.approx(50 / 4.0)


def test_a_worker_without_heartbeat_is_never_stalled():
    events = EventLog()
    sup = Supervisor(events)
    release = threading.Event()
    w = sup.add(Worker("keyboard", lambda: release.wait(60.0), None, critical=False, heartbeat=False))
    sup.start()
    try:
        assert _wait(lambda: w.beat_t is not None, 10.0)
        w.beat_t -= 10 * w.stall_s  # as if it had blocked that long
        sup.poll()
        assert w.silence_s(time.monotonic()) is None and events.kinds() == [] and w.alive
    finally:
        release.set()
        sup.stop()


class ZeroPolicy:
    use_history = True

    def __call__(self, obs, hist=None):
        return np.zeros((1, 29))


def _events_in(path):
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        return [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/events"])]


def _stop_test(child) -> None:
    """Leave no stopped process behind, whatever happened."""
    if child is not None and child.is_alive():
        os.kill(child.pid, signal.SIGKILL)


def _sigstop_run(rt, name: str, child_of, delivered, timeout_s: float = 150.0) -> dict:
    """Run ``rt``; once ``delivered(rt)`` counts 5 outputs, SIGSTOP the child ``child_of(rt)``; stop when the
    worker ``name`` was restarted and ``delivered`` grew by 5 more (or at ``timeout_s``)."""
    st: dict = {}

    def on_tick(r):
        child = child_of(r)
        if "stopped" not in st and child is not None and delivered(r) >= 5:
            st["child"], st["before"] = child, delivered(r)
            os.kill(child.pid, signal.SIGSTOP)
            st["stopped"] = time.monotonic()
        if "stopped" in st and "restarted" not in st and r.supervisor.workers[name].restarts >= 1:
            st["restarted"], st["at_restart"] = time.monotonic(), delivered(r)
        if "restarted" in st and delivered(r) >= st["at_restart"] + 5:
            st["flowing"] = time.monotonic()
            r.supervisor.stop_requested.set()
        if time.monotonic() - r.t_start > timeout_s:
            r.supervisor.stop_requested.set()

    try:
        assert rt.run(on_tick) == 0
    finally:
        _stop_test(st.get("child"))
    return st


def _check_stall_handled(rt, st, name, rec):
    assert "flowing" in st, f"{name}: stopped={'stopped' in st} restarted={'restarted' in st} events={rt.events.kinds()}"
    assert st["child"].exitcode == -signal.SIGKILL  # the stopped child was killed, not left behind
    kinds = rt.events.kinds()
    assert "child_stalled" in kinds and kinds.index("child_stalled") < kinds.index("worker_restarted")
    detail = next(d for _, k, d in rt.events.events if k == "child_stalled")
    assert detail.startswith(f"{name}: pid {st['child'].pid} silent")
    recorded = [e for e in _events_in(rec) if e["kind"] == "child_stalled"]
    assert recorded and recorded[0]["detail"] == detail  # in the MCAP /events channel like the other events
    assert st["restarted"] - st["stopped"] < 60.0


def test_sigstopped_hand_process_is_killed_and_restarted(short_session, tmp_path):
    from teleopit_teleop.hands_driver import MockHandDriver
    from teleopit_teleop.robot.fake import FakeRobot
    from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopRuntime
    from teleopit_teleop.runtime.safety import SafetyConfig
    from teleopit_teleop.sources import ReplaySource

    rec = tmp_path / "hands.mcap"
    cfg = TeleopConfig(robot="fake", auto_mocap_s=0.2, safety=SafetyConfig(kp_ramp_s=0.3), hands_process=True, record=str(rec))
    src = ReplaySource(short_session, loop=True, transport="inproc")
    rt = TeleopRuntime(cfg, policy=ZeroPolicy(), robot=FakeRobot(), hand_driver=MockHandDriver(12), source=src)
    assert rt.hand_process is not None
    st = _sigstop_run(rt, "hands", lambda r: r.hand_process.process, lambda r: r.hand_driver.sent)
    _check_stall_handled(rt, st, "hands", rec)
    assert rt.hand_process.process.pid != st["child"].pid
    s = rt.summary()["loops"]["hands"]
    assert s["restarts"] >= 1 and s["outputs"] == rt.hand_driver.sent


def test_sigstopped_camera_process_is_killed_and_restarted(short_session, tmp_path):
    pytest.importorskip("PIL")
    from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopRuntime
    from teleopit_teleop.sources import ReplaySource

    rec = tmp_path / "cam.mcap"
    cfg = TeleopConfig(robot="sim", record=str(rec), camera=True, auto_mocap_s=None, hands_process=False)
    rt = TeleopRuntime(cfg, policy=ZeroPolicy(), source=ReplaySource(short_session, transport="inproc"))
    st = _sigstop_run(rt, "camera", lambda r: r.camera.process, lambda r: r.camera.frames)
    _check_stall_handled(rt, st, "camera", rec)
    s = rt.summary()
    assert s["loops"]["camera"]["outputs"] == rt.camera.frames
    # Delivered, over the whole run (the stall included): below the 10 Hz target.
    assert s["camera"]["achieved_hz"] == pytest.approx(rt.camera.frames / (rt.t_stop - rt.t_start))
    assert s["camera"]["achieved_hz"] < s["camera"]["target_hz"]


def test_sigstopped_viewer_process_is_killed_and_restarted(short_session, tmp_path):
    """The viewer child beats too (its status updates stop while a browser is backlogged, its beats do not)."""
    pytest.importorskip("meshcat", reason="meshcat is not installed (the [teleop] extra)")
    from teleopit_teleop.hands_driver import MockHandDriver
    from teleopit_teleop.robot.fake import FakeRobot
    from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopRuntime
    from teleopit_teleop.runtime.safety import SafetyConfig
    from teleopit_teleop.sources import ReplaySource

    rec = tmp_path / "viewer.mcap"
    cfg = TeleopConfig(robot="fake", auto_mocap_s=0.2, safety=SafetyConfig(kp_ramp_s=0.3), hands_process=False,
                       viewer="meshcat", record=str(rec))  # fmt: skip
    rt = TeleopRuntime(cfg, policy=ZeroPolicy(), robot=FakeRobot(), hand_driver=MockHandDriver(12),
                       source=ReplaySource(short_session, loop=True, transport="inproc"))  # fmt: skip
    acc = {"start": 0, "base": 0.0, "last": 0.0}

    def updates(r) -> float:
        """The viewer children's updates over all starts (each start's status counts from 0)."""
        v = r.viewer
        if v.starts != acc["start"]:
            acc.update(start=v.starts, base=acc["base"] + acc["last"], last=0.0)
        acc["last"] = max(acc["last"], v.field("updates"))
        return acc["base"] + acc["last"]

    st = _sigstop_run(rt, "viewer", lambda r: r.viewer.process if r.viewer.ready() else None, updates)
    _check_stall_handled(rt, st, "viewer", rec)
    assert rt.viewer.process.pid != st["child"].pid and rt.viewer.starts >= 2
    assert not rt.supervisor.critical_failed.is_set()
