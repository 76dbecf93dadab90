"""``--robot g1`` (``UnitreeG1Link``) against a pure-Python fake ``unitree_sdk2py``: no DDS is ever initialised.

The fake has the SDK's module paths and the ``unitree_hg`` message field names (``LowCmd_``:
``mode_pr``, ``mode_machine``, ``motor_cmd[35]`` of ``mode q dq tau kp kd``, ``crc``; ``LowState_``:
``tick``, ``mode_machine``, ``imu_state`` ``quaternion gyroscope accelerometer``, ``motor_state[35]`` of
``q dq tau_est``). It records every published LowCmd and CRC call; tests feed LowStates by hand, or the
fake robot answers each LowCmd with a first-order step towards it (for the runtime run).
"""

from __future__ import annotations

import subprocess
import sys
import time
import types
from dataclasses import dataclass, field

import numpy as np
import pytest

from teleopit_envs.robots import g1_constants as g1
from teleopit_teleop.robot.base import JointCommand
from teleopit_teleop.robot.unitree_map import MOTOR_INDEX, NUM_MOTOR_SLOTS, from_motor, motor_of_joint, to_motor


def _kinematics_available() -> bool:
    try:
        from teleopit_envs.robots.g1_model import build_kinematic_model

        build_kinematic_model()
        return True
    except Exception:  # noqa: BLE001 - missing menagerie data
        return False


needs_model = pytest.mark.skipif(not _kinematics_available(), reason="G1 model (menagerie data) not available")


# ---------------------------------------------------------------------- the fake SDK
@dataclass
class MotorCmd:
    mode: int = 0
    q: float = 0.0
    dq: float = 0.0
    tau: float = 0.0
    kp: float = 0.0
    kd: float = 0.0
    reserve: int = 0


@dataclass
class LowCmd:
    mode_pr: int = 0
    mode_machine: int = 0
    motor_cmd: list = field(default_factory=lambda: [MotorCmd() for _ in range(NUM_MOTOR_SLOTS)])
    reserve: list = field(default_factory=lambda: [0] * 4)
    crc: int = 0


@dataclass
class MotorState:
    mode: int = 0
    q: float = 0.0
    dq: float = 0.0
    ddq: float = 0.0
    tau_est: float = 0.0


@dataclass
class IMUState:
    quaternion: list = field(default_factory=lambda: [1.0, 0.0, 0.0, 0.0])
    gyroscope: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    accelerometer: list = field(default_factory=lambda: [0.0, 0.0, 9.81])
    rpy: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    temperature: int = 0


@dataclass
class LowState:
    mode_pr: int = 0
    mode_machine: int = 5
    tick: int = 0
    imu_state: IMUState = field(default_factory=IMUState)
    motor_state: list = field(default_factory=lambda: [MotorState() for _ in range(NUM_MOTOR_SLOTS)])
    crc: int = 0


def _snapshot(cmd: LowCmd) -> dict:
    return {
        "mode_pr": cmd.mode_pr, "mode_machine": cmd.mode_machine, "crc": cmd.crc,
        **{k: np.array([getattr(m, k) for m in cmd.motor_cmd], dtype=float) for k in ("mode", "q", "dq", "tau", "kp", "kd")},
    }  # fmt: skip


class FakeBus:
    """What the fake SDK saw: init calls, published LowCmds (snapshots), CRC calls; a robot that answers."""

    def __init__(self, echo: bool = False, tau_s: float = 0.05) -> None:
        self.init_calls: list[tuple] = []
        self.published: list[dict] = []
        self.crc_calls = 0
        self.handler = None
        self.closed: list[str] = []
        self.release_calls = 0
        self.modes = ["ai", ""]  # CheckMode: a mode runs, then none after ReleaseMode
        self.echo = echo
        self.tau_s = tau_s
        self.q_motor = to_motor(g1.default_joint_pos())
        self.tick = 0

    def state(self, q_motor=None, dq_motor=None, tau_motor=None, quat=(1.0, 0.0, 0.0, 0.0), gyro=(0, 0, 0), tick=None):
        s = LowState(tick=self.tick if tick is None else tick)
        q = self.q_motor if q_motor is None else q_motor
        for i in range(NUM_MOTOR_SLOTS):
            s.motor_state[i].q = float(q[i])
            s.motor_state[i].dq = 0.0 if dq_motor is None else float(dq_motor[i])
            s.motor_state[i].tau_est = 0.0 if tau_motor is None else float(tau_motor[i])
        s.imu_state.quaternion = list(quat)
        s.imu_state.gyroscope = list(gyro)
        return s

    def feed(self, *args, **kw) -> None:
        self.tick += 1
        self.handler(self.state(*args, **kw))

    def on_write(self, cmd: LowCmd) -> None:
        snap = _snapshot(cmd)
        self.published.append(snap)
        if self.echo:  # the robot: joints move a first-order step towards the PD target, scaled by Kp
            kp_full = to_motor(g1.kp_array(), fill=1.0)
            a = min(1.0, 0.005 / self.tau_s) * np.clip(snap["kp"] / kp_full, 0.0, 1.0)
            self.q_motor = self.q_motor + a * (snap["q"] - self.q_motor)
            self.feed()


def install_fake_sdk(monkeypatch, bus: FakeBus) -> None:
    def mod(name: str, **attrs) -> types.ModuleType:
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, m)
        return m

    class ChannelPublisher:
        def __init__(self, topic, msg_type):
            assert topic == "rt/lowcmd" and msg_type is LowCmd
            self.ready = False

        def Init(self):
            self.ready = True

        def Write(self, cmd, timeout=None):
            assert self.ready
            bus.on_write(cmd)
            return True

        def Close(self):
            bus.closed.append("pub")

    class ChannelSubscriber:
        def __init__(self, topic, msg_type):
            assert topic == "rt/lowstate" and msg_type is LowState

        def Init(self, handler=None, queue_len=0):
            bus.handler = handler
            bus.feed()  # the robot publishes at 500 Hz; one state is there at once

        def Close(self):
            bus.closed.append("sub")

    class CRC:
        def Crc(self, cmd):
            bus.crc_calls += 1
            return (sum(int(m.kp * 1000) for m in cmd.motor_cmd) + 7 * bus.crc_calls) & 0xFFFFFFFF

    class MotionSwitcherClient:
        def SetTimeout(self, t):
            pass

        def Init(self):
            pass

        def CheckMode(self):
            return 0, {"form": "0", "name": bus.modes[min(bus.release_calls, len(bus.modes) - 1)]}

        def ReleaseMode(self):
            bus.release_calls += 1
            return 0, None

    def init(domain, iface=None):
        bus.init_calls.append((domain, iface))

    mod("unitree_sdk2py")
    mod("unitree_sdk2py.core")
    mod("unitree_sdk2py.core.channel", ChannelFactoryInitialize=init, ChannelPublisher=ChannelPublisher,
        ChannelSubscriber=ChannelSubscriber)  # fmt: skip
    mod("unitree_sdk2py.idl")
    mod("unitree_sdk2py.idl.default", unitree_hg_msg_dds__LowCmd_=LowCmd)
    for name in ("unitree_sdk2py.idl.unitree_hg", "unitree_sdk2py.idl.unitree_hg.msg"):
        mod(name)
    mod("unitree_sdk2py.idl.unitree_hg.msg.dds_", LowCmd_=LowCmd, LowState_=LowState)
    mod("unitree_sdk2py.utils")
    mod("unitree_sdk2py.utils.crc", CRC=CRC)
    mod("unitree_sdk2py.comm")
    mod("unitree_sdk2py.comm.motion_switcher")
    mod("unitree_sdk2py.comm.motion_switcher.motion_switcher_client", MotionSwitcherClient=MotionSwitcherClient)


class ZeroPolicy:
    use_history = True

    def __call__(self, obs, hist=None):
        assert obs.shape == (1, 167) and np.all(np.isfinite(obs))
        return np.zeros((1, 29))


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _link(monkeypatch, bus=None, clock=None, **cfg):
    from teleopit_teleop.robot.unitree import UnitreeG1Config, UnitreeG1Link

    bus = bus or FakeBus()
    install_fake_sdk(monkeypatch, bus)
    cfg.setdefault("release_poll_s", 0.001)
    cfg.setdefault("close_damping_s", 0.0)
    link = UnitreeG1Link(UnitreeG1Config(net_iface="enpTEST", **cfg), clock=clock or time.monotonic)
    return link, bus


# ---------------------------------------------------------------------- tests
def test_motor_table_matches_sdk_indices_and_round_trips():
    # Independent values: the SDK example's G1JointIndex (WaistYaw = 12, LeftShoulderPitch = 15, RightWristYaw = 28).
    assert MOTOR_INDEX["waist_yaw_joint"] == 12 and MOTOR_INDEX["left_shoulder_pitch_joint"] == 15
    assert MOTOR_INDEX["right_ankle_roll_joint"] == 11 and MOTOR_INDEX["right_wrist_yaw_joint"] == 28
    idx = motor_of_joint()
    assert sorted(idx.tolist()) == list(range(29))
    q = np.random.default_rng(0).normal(size=29)
    m = to_motor(q, fill=np.nan)
    assert np.all(np.isnan(m[29:])) and np.array_equal(from_motor(m), q)
    assert m[12] == q[g1.JOINT_NAMES.index("waist_yaw_joint")]


def test_import_never_imports_the_sdk():
    code = (
        "import sys; import teleopit_teleop.robot.unitree as u; import teleopit_teleop.robot as r; "
        "import teleopit_teleop.runtime.runtime; "
        "bad = [m for m in sys.modules if m.startswith(('unitree_sdk2py', 'cyclonedds'))]; "
        "assert not bad, bad; print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_missing_sdk_names_the_install(monkeypatch):
    from teleopit_teleop.robot import make_robot
    from teleopit_teleop.robot.unitree import RobotBackendError, import_sdk

    monkeypatch.setitem(sys.modules, "unitree_sdk2py", None)  # import fails as when not installed
    with pytest.raises(RobotBackendError, match="unitree_sdk2py"):
        import_sdk()
    monkeypatch.delitem(sys.modules, "unitree_sdk2py")
    import importlib.util

    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None)
    with pytest.raises(RobotBackendError, match="pip install"):
        make_robot("g1")


def test_config_rejects_bad_values():
    from teleopit_teleop.robot.unitree import UnitreeG1Config

    with pytest.raises(ValueError, match=r"kp\[3\] \(left_knee_joint\)"):
        UnitreeG1Config(kp=tuple(np.where(np.arange(29) == 3, -1.0, 10.0)))
    with pytest.raises(ValueError, match="kd: need 29"):
        UnitreeG1Config(kd=(1.0, 2.0))
    with pytest.raises(ValueError, match="stale_after_s"):
        UnitreeG1Config(stale_after_s=0)
    with pytest.raises(ValueError, match="mode_pr"):
        UnitreeG1Config(mode_pr=1)


@needs_model
def test_connect_releases_mode_and_starts_damped(monkeypatch):
    link, bus = _link(monkeypatch, domain_id=3)
    assert bus.init_calls == [] and not bus.published  # nothing before connect
    link.connect()
    assert bus.init_calls == [(3, "enpTEST")] and bus.release_calls == 1
    first = bus.published[0]  # damping first: kp 0, configured kd, enabled, on the 29 used slots only
    idx = motor_of_joint()
    assert np.all(first["kp"] == 0) and np.allclose(first["kd"][idx], g1.kd_array(), rtol=1e-12)
    assert np.all(first["mode"][idx] == 1) and np.all(first["mode"][29:] == 0) and np.all(first["kd"][29:] == 0)
    assert first["mode_machine"] == 5 and first["mode_pr"] == 0  # echoed from the LowState
    link.close()
    assert bus.closed == ["sub", "pub"]


@needs_model
def test_commands_map_gains_ramp_clip_and_crc(monkeypatch):
    link, bus = _link(monkeypatch)
    link.connect()
    n0 = len(bus.published)
    rng = np.random.default_rng(1)
    q = g1.default_joint_pos() + rng.uniform(-0.3, 0.3, 29)
    q[3] = 10.0  # left knee far above its limit
    q[22] = -10.0  # right shoulder pitch far below
    for scale in (0.0, 0.25, 1.0, 1.7):
        link.send(JointCommand(q, np.zeros(0), np.zeros(2), scale))
        link.step()
    cmds = bus.published[n0:]
    assert len(cmds) == 4 and bus.crc_calls == len(bus.published)  # one CRC per LowCmd
    kp, kd = g1.kp_array(), g1.kd_array()
    for c, scale in zip(cmds, (0.0, 0.25, 1.0, 1.0), strict=True):
        assert np.allclose(from_motor(c["kp"]), scale * kp) and np.allclose(from_motor(c["kd"]), kd)
        assert c["crc"] != 0 and np.all(c["dq"] == 0) and np.all(c["tau"] == 0)
    got = from_motor(cmds[-1]["q"])  # motor index -> our order
    lo, hi = link.joint_lower, link.joint_upper
    assert got[3] == hi[3] and got[22] == lo[22] and 0 < hi[3] < 10 and -10 < lo[22] < 0
    inside = np.ones(29, bool)
    inside[[3, 22]] = False
    assert np.allclose(got[inside], q[inside])  # our q -> motor index -> our q
    assert cmds[-1]["q"][MOTOR_INDEX["right_elbow_joint"]] == pytest.approx(q[g1.JOINT_NAMES.index("right_elbow_joint")])
    assert np.all(np.abs(cmds[-1]["q"][29:]) == 0)
    # gains from the config override g1_constants
    link2, bus2 = _link(monkeypatch, kp=tuple(np.full(29, 50.0)), kd=tuple(np.full(29, 1.5)), damping_kd=tuple(np.full(29, 4.0)))
    link2.connect()
    link2.send(JointCommand(g1.default_joint_pos(), np.zeros(0), np.zeros(2), 0.5))
    link2.step()
    assert np.allclose(from_motor(bus2.published[-1]["kp"]), 25.0) and np.allclose(from_motor(bus2.published[-1]["kd"]), 1.5)
    link2.damp()
    assert np.allclose(from_motor(bus2.published[-1]["kd"]), 4.0) and np.all(bus2.published[-1]["kp"] == 0)


@needs_model
def test_read_maps_state_and_reports_stale(monkeypatch):
    clock = Clock()
    link, bus = _link(monkeypatch, clock=clock, stale_after_s=0.05)
    m0 = link.read()
    assert m0.stale and "no LowState" in link.stale_reason  # before connecting
    link.connect()
    rng = np.random.default_rng(2)
    q = g1.default_joint_pos() + rng.uniform(-0.2, 0.2, 29)
    dq, tau = rng.normal(size=29), rng.normal(size=29)
    h = 0.1  # 0.2 rad about x
    bus.feed(to_motor(q), to_motor(dq), to_motor(tau), quat=(np.cos(h), np.sin(h), 0, 0), gyro=(0.1, -0.2, 0.3))
    m = link.read()
    assert not m.stale and np.allclose(m.joint_pos, q) and np.allclose(m.joint_vel, dq)
    assert np.allclose(link.latest_state().tau, tau) and np.allclose(m.base_ang_vel_b, [0.1, -0.2, 0.3])
    assert np.allclose(m.root_quat_w, [np.cos(h), np.sin(h), 0, 0]) and np.allclose(m.body_quat_w[0], m.root_quat_w)
    assert m.body_pos_w.shape == (14, 3) and m.neck_pos.shape == (2,) and m.hand_pos.shape == (0,)
    # standing at the default pose upright: pelvis at the default height (the foot model's own answer)
    bus.feed(to_motor(g1.default_joint_pos()))
    assert link.read().root_pos_w[2] == pytest.approx(g1.DEFAULT_ROOT_HEIGHT, abs=1e-9)
    clock.t += 0.04
    assert not link.read().stale
    clock.t += 0.02
    m = link.read()
    assert m.stale and "60 ms old" in link.stale_reason
    bus.feed(tick=bus.tick)  # same tick again: a frozen publisher does not refresh the state
    assert link.read().stale and link.states_repeated == 1
    bus.feed()
    assert not link.read().stale


@needs_model
def test_damp_writes_at_once_and_step_does_not_double(monkeypatch):
    link, bus = _link(monkeypatch)
    link.connect()
    link.send(JointCommand(g1.default_joint_pos(), np.zeros(0), np.zeros(2), 1.0))
    link.step()
    n = len(bus.published)
    link.damp()  # e.g. the critical-failure hook, from another thread
    assert len(bus.published) == n + 1 and np.all(bus.published[-1]["kp"] == 0)
    link.step()  # the same period: no second write
    assert len(bus.published) == n + 1
    link.step()  # still damped until a send with kp_scale > 0
    assert len(bus.published) == n + 2 and np.all(bus.published[-1]["kp"] == 0)


@needs_model
def test_close_leaves_the_robot_damped(monkeypatch):
    link, bus = _link(monkeypatch, close_damping_s=0.02)
    link.connect()
    link.send(JointCommand(g1.default_joint_pos(), np.zeros(0), np.zeros(2), 1.0))
    link.step()
    assert bus.published[-1]["kp"].max() > 0
    n = len(bus.published)
    link.close()
    tail = bus.published[n:]
    assert len(tail) == 4 and all(np.all(c["kp"] == 0) and c["kd"].max() > 0 for c in tail)
    assert not link.connected and bus.closed == ["sub", "pub"]
    with pytest.raises(Exception, match="before connect"):
        link.step()


@needs_model
def test_no_lowstate_or_mode_not_released_fails_clearly(monkeypatch):
    from teleopit_teleop.robot.unitree import RobotBackendError

    link, bus = _link(monkeypatch, connect_timeout_s=0.05)
    import unitree_sdk2py.core.channel as ch  # the fake

    ch.ChannelSubscriber.Init = lambda self, handler=None, queue_len=0: None  # robot silent
    with pytest.raises(RobotBackendError, match="no rt/lowstate .* enpTEST"):
        link.connect()
    link, bus = _link(monkeypatch, release_timeout_s=0.01)
    bus.modes = ["ai"]  # never released
    with pytest.raises(RobotBackendError, match="debug mode"):
        link.connect()


@needs_model
def test_runtime_drives_the_fake_g1(monkeypatch, short_session):
    """TeleopConfig(robot='g1') builds the link through make_robot; damped start, STANDING ramp, MOCAP, 200 Hz."""
    from teleopit_teleop.runtime.modes import Mode
    from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopRuntime
    from teleopit_teleop.runtime.safety import SafetyConfig
    from teleopit_teleop.sources import ReplaySource

    bus = FakeBus(echo=True)
    install_fake_sdk(monkeypatch, bus)
    cfg = TeleopConfig(robot="g1", net_iface="enpTEST", dds_domain=1, auto_mocap_s=0.2, safety=SafetyConfig(kp_ramp_s=0.3),
                       hands_process=False, input="replay:builtin")  # fmt: skip
    rt = TeleopRuntime(cfg, policy=ZeroPolicy(), source=ReplaySource(short_session, loop=True, transport="inproc"))
    link = rt.robot
    assert type(link).__name__ == "UnitreeG1Link" and not link.connected
    t0 = time.monotonic()
    state = {}

    def on_tick(r):
        el = time.monotonic() - t0
        if el > 0.4 and "standing" not in state:
            state["standing"] = len(bus.published)
            state["mode_before"] = r.modes.mode
            r.modes.request(Mode.STANDING, "test")
        if el > 3.0:
            r.supervisor.stop_requested.set()

    assert rt.run(on_tick) == 0
    assert bus.init_calls == [(1, "enpTEST")] and state["mode_before"] == Mode.DAMPING  # started damped
    kp_full = g1.kp_array()
    ramp = np.array([from_motor(c["kp"])[0] / kp_full[0] for c in bus.published])
    k = state["standing"]
    assert np.all(ramp[:k] == 0)  # damping only until STANDING
    assert ramp.max() == pytest.approx(1.0) and 0 < ramp[ramp > 0].min() < 0.3  # ramped in, not stepped
    first_full = int(np.argmax(ramp >= 1.0 - 1e-9))
    assert np.all(np.diff(ramp[k:first_full]) >= -1e-9)
    assert "MOCAP" in [d.split(" -> ")[-1].split(" ")[0] for _, kind, d in rt.events.events if kind == "mode"]
    assert bus.crc_calls == len(bus.published)
    s = rt.summary()["loops"]["robot_link"]
    assert 0 < s["rate_hz"] <= 200 * 1.05  # paced at 200 Hz, never faster (how close under load: `bench teleop`)
    assert np.all(bus.published[-1]["kp"] == 0) and not link.connected  # stop() left it damped
    assert rt.link.stale_ticks == 0


@needs_model
def test_runtime_damps_when_the_state_goes_stale(monkeypatch, short_session):
    from teleopit_teleop.runtime.modes import Mode
    from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopRuntime
    from teleopit_teleop.runtime.safety import SafetyConfig
    from teleopit_teleop.sources import ReplaySource

    bus = FakeBus(echo=True)
    install_fake_sdk(monkeypatch, bus)
    cfg = TeleopConfig(robot="g1", auto_mocap_s=None, safety=SafetyConfig(kp_ramp_s=0.2), hands_process=False)
    rt = TeleopRuntime(cfg, policy=ZeroPolicy(), source=ReplaySource(short_session, loop=True, transport="inproc"))
    rt.robot.start_damped = False
    t0 = time.monotonic()
    state = {}

    def on_tick(r):
        el = time.monotonic() - t0
        if el > 0.8 and "cut" not in state:
            state["cut"] = r.modes.mode
            bus.echo = False  # the robot stops answering
        if "cut" in state and r.modes.mode == Mode.DAMPING or el > 3.0:
            r.supervisor.stop_requested.set()

    assert rt.run(on_tick) == 0
    assert state["cut"] == Mode.STANDING and rt.modes.mode == Mode.DAMPING
    assert any("robot state stale" in d for _, k, d in rt.events.events if k == "mode")
    assert rt.link.stale_ticks > 0 and np.all(bus.published[-1]["kp"] == 0)


def test_cli_robot_g1_options_reach_the_config(monkeypatch, capsys):
    import teleopit_teleop.runtime.runtime as runtime_mod
    from teleopit_teleop.cli import teleop_main

    seen = {}

    class Capture:
        def __init__(self, config):
            seen["config"] = config
            raise runtime_mod.TeleopError("captured")

    monkeypatch.setattr(runtime_mod, "TeleopRuntime", Capture)
    assert teleop_main(["--robot", "g1", "--net-iface", "enp9s0", "--dds-domain", "2", "--no-keyboard"]) == 2
    c = seen["config"]
    assert (c.robot, c.net_iface, c.dds_domain) == ("g1", "enp9s0", 2) and "captured" in capsys.readouterr().err
