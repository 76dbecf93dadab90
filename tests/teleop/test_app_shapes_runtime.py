"""The runtime through every shape the PICO app sends, over a real loopback bridge.

A stand-in speaks as the app does (:mod:`app_shapes`: ``CONNECT "SN|-1"``, ``PicoBridge|1.0.0``,
raw-object ``Tracking`` values at 72 Hz, uptime stamps), playing the synthetic operator in phases:
everything tracked; the left hand out of view; one insane frame (pelvis at 1e6 m); the body without
signal; controllers only. The runtime must stay in MOCAP (no DAMPING, exit 0), hold the left hand's
last pose then open it, and hold the body reference while the body has no signal.
"""

from __future__ import annotations

import socket
import threading
import time

import app_shapes as app
import numpy as np

from teleopit_teleop.bridge.protocol import HEAD_TO_HOST, Command, pack
from teleopit_teleop.bridge.server import BridgeConfig
from teleopit_teleop.hands_driver import MockHandDriver
from teleopit_teleop.robot.fake import FakeRobot
from teleopit_teleop.runtime.modes import Mode
from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopRuntime
from teleopit_teleop.runtime.safety import SafetyConfig
from teleopit_teleop.sources import BridgeSource

PHASES = (("all", 1.0), ("left_hand_out", 3.0), ("insane", 0.0), ("body_no_signal", 1.0), ("controllers_only", 0.5))
"""(phase, seconds); the first lasts until the runtime is in MOCAP as well."""


class ZeroPolicy:
    use_history = True

    def __call__(self, obs, hist=None):
        return np.zeros((1, 29))


def _joints(pose7: np.ndarray) -> list:
    return [(p[:3], p[3:]) for p in np.asarray(pose7)]


def app_text(frame, phase: str, stamp_ns: int) -> str:
    """One synthetic-operator frame written as the app writes a message in this phase."""
    ctrls = app.controllers(app.controller("left", (-0.24, 1.08, -0.38)), app.controller("right", (0.24, 1.08, -0.38)))
    if phase == "controllers_only":
        return app.message(ctrls, stamp_ns=stamp_ns)
    head = app.head(frame.head_pose7_u[:3], frame.head_pose7_u[3:])
    left = None if phase != "all" else _joints(frame.left_hand.joints_pose7_u)
    hands = app.hands(app.hand("leftHand", left), app.hand("rightHand", _joints(frame.right_hand.joints_pose7_u)))
    body7 = np.array(frame.body_pose7_u)
    if phase == "insane":
        body7[0, :3] = (1e6, 0.95, 0.0)
    body = app.body(None if phase == "body_no_signal" else _joints(body7))
    return app.message(head, ctrls, hands, body, app.motion(), stamp_ns=stamp_ns)


class AppStandIn(threading.Thread):
    def __init__(self, address, session, ready) -> None:
        super().__init__(daemon=True)
        self.address, self.session, self.ready = address, session, ready
        self.phase = "connecting"
        self.done = threading.Event()
        self.stop = threading.Event()
        self.started_ns = time.monotonic_ns()

    def run(self) -> None:
        with socket.create_connection(self.address, timeout=2.0) as sock:
            sock.sendall(pack(HEAD_TO_HOST, Command.CONNECT, app.connect_payload("PA7N10MGH1234567")))
            sock.sendall(pack(HEAD_TO_HOST, Command.SEND_VERSION, app.VERSION_PAYLOAD))
            i = 0
            t0 = time.monotonic()
            for phase, duration in PHASES:
                self.phase = phase
                end = time.monotonic() + duration
                while True:
                    frame = self.session.frames[i % len(self.session.frames)]
                    text = app_text(frame, phase, time.monotonic_ns() - self.started_ns)
                    sock.sendall(pack(HEAD_TO_HOST, Command.TO_CONTROLLER_FUNCTION, app.payload(text)))
                    i += 1
                    self.stop.wait(max(0.0, t0 + i / 72.0 - time.monotonic()))
                    in_mocap = phase != "all" or self.ready() or time.monotonic() > end + 20.0
                    if self.stop.is_set() or (time.monotonic() >= end and in_mocap):
                        break
            self.phase = "end"
        self.done.set()


def test_runtime_holds_mocap_through_every_app_shape(builtin_session):
    src = BridgeSource(BridgeConfig(port=0))
    cfg = TeleopConfig(robot="fake", auto_mocap_s=0.2, safety=SafetyConfig(kp_ramp_s=0.3), hands_process=False)
    rt = TeleopRuntime(cfg, policy=ZeroPolicy(), robot=FakeRobot(), hand_driver=MockHandDriver(12), source=src)
    samples: list[tuple[str, str, np.ndarray, float | None]] = []
    sender: AppStandIn | None = None

    def on_tick(r) -> None:
        nonlocal sender
        if sender is None:
            sender = AppStandIn(src.server.address, builtin_session, lambda: r.modes.mode == Mode.MOCAP)
            sender.start()
        samples.append((sender.phase, r.modes.mode.value, r.hand_driver.read(), r.control.processor.newest_time_s))
        if sender.done.is_set() or time.monotonic() - r.t_start > 60.0:
            r.supervisor.stop_requested.set()

    try:
        code = rt.run(on_tick)
    finally:
        if sender is not None:
            sender.stop.set()
    assert sender is not None and sender.done.is_set()
    assert code == 0 and rt.supervisor.failure is None
    st = src.server.stats()
    assert st.dropped == {"far_from_origin": 1}  # the insane frame, nothing else
    assert st.absent["left_hand"] > 0 and st.absent["body"] > 0
    modes = [m for phase, m, _, _ in samples if phase not in ("connecting", "all")]
    assert modes and set(modes) == {Mode.MOCAP.value}  # MOCAP from the first phase on, through every shape
    assert Mode.DAMPING.value not in [m for _, m, _, _ in samples]
    # the left hand: moved while tracked, then held, then open (the mock driver's open pose is 0)
    left_all = [q[:6] for phase, _, q, _ in samples if phase == "all"]
    left_out = [q[:6] for phase, _, q, _ in samples if phase == "left_hand_out"]
    assert np.abs(left_all[-1]).max() > 0.05
    np.testing.assert_allclose(left_out[0], left_all[-1], atol=0.05)  # held at first
    np.testing.assert_allclose(left_out[-1], 0.0, atol=1e-9)  # then relaxed open
    # the body reference holds (no new pose enters the timeline) while the body has no signal
    no_signal = [t for phase, _, _, t in samples if phase == "body_no_signal"]
    after = {t for phase, _, _, t in samples if phase == "controllers_only"}
    assert no_signal and after == {no_signal[-1]}
    kinds = rt.events.kinds()
    assert "bridge_connected" in kinds and "bridge_dropped" in kinds
