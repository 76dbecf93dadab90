"""The runtime on a fake robot: modes, Kp ramp, hands and view, staleness, safety, and worker kills."""

import time

import numpy as np
import pytest

from teleopit_envs.robots import g1_constants as g1
from teleopit_teleop.hands_driver import MockHandDriver
from teleopit_teleop.robot.fake import FakeRobot
from teleopit_teleop.runtime.modes import ButtonMapper, Mode, ModeMachine
from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopRuntime
from teleopit_teleop.runtime.safety import KpRamp, SafetyConfig, SafetyMonitor
from teleopit_teleop.runtime.workers import EventLog
from teleopit_teleop.sources import ReplaySource


class ZeroPolicy:
    use_history = True

    def __init__(self):
        self.calls = 0

    def __call__(self, obs, hist=None):
        assert obs.shape == (1, 167) and hist.shape == (1, 10, 167)
        self.calls += 1
        return np.zeros((1, 29))


def _runtime(session, **kw):
    loop = kw.pop("loop", True)
    cfg = TeleopConfig(
        robot="fake",
        auto_mocap_s=kw.pop("auto_mocap_s", 0.2),
        safety=SafetyConfig(kp_ramp_s=0.3),
        hands_process=kw.pop("hands_process", False),
        **kw,
    )
    src = ReplaySource(session, loop=loop, transport="inproc")
    robot = FakeRobot()
    return TeleopRuntime(cfg, policy=ZeroPolicy(), robot=robot, hand_driver=MockHandDriver(12), source=src), robot


def _run_for(rt, seconds, until=None):
    t0 = time.monotonic()

    def on_tick(r):
        if time.monotonic() - t0 > seconds or (until is not None and until(r)):
            r.supervisor.stop_requested.set()

    return rt.run(on_tick)


def test_mode_rules():
    ev = EventLog()
    mm = ModeMachine(ev)
    mm.request(Mode.MOCAP)
    assert mm.apply(fresh=False) == [] and mm.mode == Mode.STANDING  # not armed without a fresh reference
    mm.request(Mode.MOCAP)
    assert mm.apply(fresh=True) == [(Mode.STANDING, Mode.MOCAP)]
    mm.request(Mode.ARMS)
    mm.apply(True)
    assert mm.mode == Mode.MOCAP  # ARMS only from STANDING
    mm.request(Mode.PAUSE)
    mm.request(Mode.MOCAP)  # resume
    assert [n for _, n in mm.apply(True)] == [Mode.PAUSE, Mode.MOCAP]
    mm.force_damping("test")
    mm.request(Mode.MOCAP)
    mm.apply(True)
    assert mm.mode == Mode.DAMPING  # only STANDING leaves DAMPING
    mm.request(Mode.STANDING)
    mm.apply(False)
    assert mm.mode == Mode.STANDING
    assert "mode_refused" in ev.kinds()


def test_buttons_rising_edges():
    from types import SimpleNamespace as NS

    bm = ButtonMapper()
    up = NS(primary_button=False, secondary_button=False, menu_button=False)
    a = NS(primary_button=True, secondary_button=False, menu_button=False)
    assert bm.update(NS(right_controller=a, left_controller=up)) == [Mode.MOCAP]
    assert bm.update(NS(right_controller=a, left_controller=up)) == []  # held: no repeat
    menu = NS(primary_button=False, secondary_button=False, menu_button=True)
    assert bm.update(NS(right_controller=up, left_controller=menu)) == [Mode.DAMPING]


def test_kp_ramp_and_safety_monitor():
    r = KpRamp(1.0)
    assert r.scale(5.0) == 0.0
    r.restart(10.0)
    assert r.scale(10.5) == pytest.approx(0.5) and r.scale(12.0) == 1.0
    m = SafetyMonitor(SafetyConfig(joint_vel_limit=10.0, vel_ticks=2))
    up, z = np.array([1.0, 0, 0, 0]), np.array([0, 0, 0.8])
    fast = np.full(29, 11.0)
    assert m.check(fast, z, up) is None and "velocity" in m.check(fast, z, up)
    tilted = np.array([np.cos(0.6), np.sin(0.6), 0, 0])  # 1.2 rad about x
    assert "tilt" in m.check(np.zeros(29), z, tilted)
    assert "height" in m.check(np.zeros(29), np.array([0, 0, 0.2]), up)


def test_runtime_modes_ramp_hands_view(short_session):
    rt, robot = _runtime(short_session)
    code = _run_for(rt, 30.0, until=lambda r: r.control.policy_steps > 60 and r.modes.mode == Mode.MOCAP)
    assert code == 0
    s = rt.summary()
    assert rt.modes.mode == Mode.MOCAP and "mode" in s["events"]
    kp = [c.kp_scale for c in robot.commands]
    assert kp[0] < 0.2 and max(kp) == 1.0 and np.all(np.diff(kp[: len(kp) // 2]) >= -1e-12)  # ramp up
    assert rt.hand_driver.sent > 10 and np.abs(rt.hand_driver.read()).max() > 0.05  # hands move
    assert np.abs(robot.neck).max() > 0.0  # view moves
    for c in robot.commands:
        assert np.all(c.body_q >= robot.joint_lower) and np.all(c.body_q <= robot.joint_upper)
    assert rt.reference_vector().shape == (50,)
    assert robot.stopped


def test_stale_reference_holds_then_stands(short_session):
    rt, _robot = _runtime(short_session, loop=False, auto_mocap_s=0.0)
    seen = []

    def until(r):
        seen.append(r.modes.mode)
        return Mode.MOCAP in seen and r.modes.mode == Mode.STANDING

    assert _run_for(rt, 10.0, until) == 0
    assert Mode.MOCAP in seen and rt.modes.mode == Mode.STANDING  # stale > 1 s -> back to standing
    assert "stale" in [d for _, k, d in rt.events.events if k == "reference"]


def test_fall_detector_damps(short_session):
    rt, robot = _runtime(short_session)

    def until(r):
        if r.control.policy_steps > 20:
            robot.tip(1.4)
        return r.modes.mode == Mode.DAMPING

    assert _run_for(rt, 4.0, until) == 0
    assert rt.modes.mode == Mode.DAMPING and robot.kp_scale == 0.0
    assert any("fall" in d for _, k, d in rt.events.events if k == "mode")


@pytest.mark.parametrize("name", ["hands", "view", "recording"])
def test_killed_noncritical_worker_is_restarted(short_session, tmp_path, name):
    rt, _robot = _runtime(short_session, record=str(tmp_path / "s.mcap"))
    killed = []

    def until(r):
        if r.control.policy_steps > 10 and not killed:
            r.supervisor.workers[name].kill()
            killed.append(time.monotonic())
        return killed and r.supervisor.workers[name].restarts >= 1 and r.supervisor.workers[name].alive

    assert _run_for(rt, 5.0, until) == 0
    assert rt.supervisor.workers[name].restarts == 1 and "worker_restarted" in rt.events.kinds()
    assert not rt.supervisor.critical_failed.is_set()


@pytest.mark.parametrize("name", ["xr_capture", "control", "robot_link"])
def test_killed_critical_worker_damps_and_stops(short_session, name):
    rt, robot = _runtime(short_session)
    state = {}

    def until(r):
        if r.control.policy_steps > 20 and "t" not in state:
            state["damps_before"] = len(robot.damp_times)
            r.supervisor.workers[name].kill()
            state["t"] = time.monotonic()
        return False

    assert _run_for(rt, 5.0, until) == 1
    w = rt.supervisor.workers[name]
    assert rt.summary()["failure"].startswith(name)
    damp_t = robot.damp_times[state["damps_before"]]
    assert damp_t - w.failed_at < 1.0 / 50.0  # damped within one control period of the failure
    assert rt.modes.mode == Mode.DAMPING


def test_missing_policy_and_g1_fail_clearly(capsys):
    from teleopit_teleop.cli import teleop_main

    assert teleop_main(["--policy", "/nonexistent/g1track.pt", "--duration", "1", "--no-keyboard"]) == 2
    assert "not found" in capsys.readouterr().err
    from teleopit_teleop.runtime.runtime import TeleopError, load_policy

    with pytest.raises(TeleopError, match="teleopit train"):
        load_policy("/nonexistent.pt")
    from teleopit_teleop.robot import make_robot
    from teleopit_teleop.robot.unitree import RobotBackendError

    with pytest.raises(RobotBackendError, match="unitree_sdk2py|not implemented"):
        make_robot("g1")
    _ = g1


def test_hand_process_moves_hands_and_is_restarted_when_killed(short_session):
    rt, _robot = _runtime(short_session, hands_process=True)
    state = {}

    def until(r):
        hp = r.hand_process
        if "killed" not in state and r.hand_driver.sent >= 5:
            state["killed"], state["sent"] = True, r.hand_driver.sent
            hp.process.kill()
        return "killed" in state and r.supervisor.workers["hands"].restarts >= 1 and r.hand_driver.sent >= state["sent"] + 5

    assert _run_for(rt, 25.0, until) == 0
    assert rt.supervisor.workers["hands"].restarts >= 1
    assert np.abs(rt.hand_driver.read()).max() > 0.05
    assert rt.summary()["loops"]["hands"]["latency_ms_p50"] < 100


def test_pause_freezes_and_resume_reanchors_arms_keeps_legs(short_session):
    from teleopit_envs.robots import g1_constants as g1

    rt, _robot = _runtime(short_session)
    st = {"phase": 0}

    def until(r):
        cmd = r.control.out.latest()
        if cmd is None:
            return False
        mode, pose = cmd.value.mode, cmd.value.ref_pose
        if st["phase"] == 0 and mode == Mode.MOCAP and r.control.policy_steps > 30:
            r.modes.request(Mode.PAUSE, "test")
            st["phase"] = 1
        elif st["phase"] == 1 and mode == Mode.PAUSE:
            st.setdefault("frozen", []).append(pose.joint_pos.copy())
            if len(st["frozen"]) > 10:
                st["reanchors"] = r.control.processor.reanchors
                r.modes.request(Mode.MOCAP, "resume")
                st["phase"] = 2
        elif st["phase"] == 2 and mode == Mode.MOCAP:
            r.modes.request(Mode.STANDING, "test")
            st["phase"] = 3
        elif st["phase"] == 3 and mode == Mode.STANDING:
            r.modes.request(Mode.ARMS, "test")
            st["phase"] = 4
        elif st["phase"] == 4 and mode == Mode.ARMS:
            st.setdefault("arms", []).append(pose.joint_pos.copy())
            return len(st["arms"]) > 10
        return False

    assert _run_for(rt, 8.0, until) == 0
    frozen = np.array(st["frozen"])
    assert np.abs(frozen - frozen[0]).max() == 0.0  # PAUSE: the reference stands still
    assert rt.control.processor.reanchors > st["reanchors"]  # resume re-anchored
    arms = np.array(st["arms"])
    np.testing.assert_allclose(arms[:, :12], np.tile(g1.default_joint_pos()[:12], (len(arms), 1)))  # legs standing
    assert np.ptp(arms[:, 15:], axis=0).max() > 0.01  # arms from the operator


def test_full_disk_stops_recording_but_not_control(short_session, tmp_path):
    import errno

    rt, _robot = _runtime(short_session, record=str(tmp_path / "full.mcap"), duration_s=30.0)
    st = {}

    def until(r):
        if "t" not in st and r.control.policy_steps > 10:
            r.recorder._fail(OSError(errno.ENOSPC, "No space left on device"))  # what a full disk raises
            st["t"], st["steps"] = time.monotonic(), r.control.policy_steps
        return "t" in st and time.monotonic() - st["t"] > 1.0

    assert _run_for(rt, 10.0, until) == 0
    assert "recording_failed" in rt.events.kinds() and rt.recorder.failed
    assert rt.control.policy_steps > st["steps"] + 20  # control kept running


def test_missing_hand_models_hold_the_open_pose(short_session, monkeypatch):
    import teleopit_envs.hands.model as hm

    def missing(*a, **k):
        raise FileNotFoundError("no hand model files")

    import teleopit_envs.hands.retargeter as hr
    import teleopit_envs.hands.sides as hs

    monkeypatch.setattr(hm, "load_hand", missing)
    monkeypatch.setattr(hr, "load_hand", missing)
    monkeypatch.setattr(hs, "load_hand", missing)  # the thread loop's side_hands
    monkeypatch.setattr("teleopit_teleop.runtime.wiring.load_hand", missing)  # hand_model_available
    rt, _robot = _runtime(short_session, hands_process=True)
    assert rt.hand_process is None  # falls back to the thread loop
    assert _run_for(rt, 1.5) == 0
    assert "hands_unavailable" in rt.events.kinds()
    np.testing.assert_array_equal(rt.hand_driver.read(), np.zeros(12))
