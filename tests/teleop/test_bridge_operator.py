"""One operator per bridge (refused / --takeover / same-serial reconnect / token / timeout), live input
validation (bounds, numbers before conversion, length fields) and one log line per drop reason."""

from __future__ import annotations

import json
import logging
import socket
import threading
import time

import app_shapes as app
import numpy as np
import pytest

from teleopit_teleop.bridge import functions as fn
from teleopit_teleop.bridge.client import ClientConfig, HeadsetClient
from teleopit_teleop.bridge.droplog import DropLog
from teleopit_teleop.bridge.protocol import HEAD_TO_HOST, MAX_PAYLOAD, Command, pack
from teleopit_teleop.bridge.server import BridgeConfig, BridgeServer
from teleopit_teleop.bridge.tracking import TrackingError, UnityTracking, parse_tracking
from teleopit_teleop.bridge.validate import PlausibilityConfig, TrackingValidator


def wait_for(cond, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.005)
    return cond()


class Bridge:
    """A loopback server recording what it delivers."""

    def __init__(self, **cfg) -> None:
        self.tracking: list[UnityTracking] = []
        self.events: list = []
        self.lock = threading.Lock()
        self.server = BridgeServer(BridgeConfig(port=0, **cfg), on_tracking=self._tr, on_event=self._ev)

    def _tr(self, tr, ns):
        with self.lock:
            self.tracking.append(tr)

    def _ev(self, ev):
        with self.lock:
            self.events.append(ev)

    def kinds(self) -> list[str]:
        with self.lock:
            return [e.kind for e in self.events]

    def detail(self, kind: str) -> str:
        with self.lock:
            return next(e.detail for e in self.events if e.kind == kind)

    def client(self, serial: str, token: str | None = None) -> HeadsetClient:
        host, port = self.server.address
        c = HeadsetClient(ClientConfig(host=host, port=port, serial=serial, token=token))
        c.connect()
        return c


@pytest.fixture()
def bridge(request):
    b = Bridge(**getattr(request, "param", {}))
    b.server.start()
    yield b
    b.server.stop()


def _head_only(x: float = 0.0) -> UnityTracking:
    return UnityTracking(1, head_pose7_u=np.array([x, 1.6, 0.0, 0.0, 0.0, 0.0, 1.0]))


def _heartbeat_echoed(c: HeadsetClient) -> bool:
    n = c.stats.received.get("CLIENT_HEARTBEAT", 0)
    c.send_heartbeat()
    return wait_for(lambda: c.stats.received.get("CLIENT_HEARTBEAT", 0) > n, 2.0)


def _link_closed(c: HeadsetClient) -> bool:
    try:
        for _ in range(100):
            c.send_heartbeat()
            time.sleep(0.01)
    except OSError:
        return True
    return False


# ----------------------------------------------------------------------------------- one operator
def test_second_headset_is_refused_logged_and_the_first_keeps_the_bridge(bridge, caplog):
    caplog.set_level(logging.WARNING, "teleopit_teleop.bridge.server")
    first = bridge.client("OPERATOR")
    assert wait_for(lambda: bridge.server.client_serial == "OPERATOR")
    second = bridge.client("INTRUDER")
    try:
        assert wait_for(lambda: "refused" in bridge.kinds())
        assert "INTRUDER" in bridge.detail("refused") and "OPERATOR" in bridge.detail("refused")
        assert any("refused" in r.message and "INTRUDER" in r.message for r in caplog.records)
        assert _link_closed(second)
        second.close()
        first.send_tracking(_head_only())
        assert wait_for(lambda: len(bridge.tracking) == 1)
        assert _heartbeat_echoed(first) and bridge.server.client_serial == "OPERATOR"
        st = bridge.server.stats()
        assert st.refused == 1 and st.clients_replaced == 0
    finally:
        first.close()
        second.close()


def test_a_flood_of_connections_is_refused_with_few_lines(bridge, caplog):
    caplog.set_level(logging.WARNING, "teleopit_teleop.bridge.server")
    first = bridge.client("OPERATOR")
    assert wait_for(lambda: bridge.server.client_serial == "OPERATOR")
    others = [bridge.client(f"FLOOD{i}") for i in range(20)]
    try:
        assert wait_for(lambda: bridge.server.stats().refused == 20)
        lines = [r for r in caplog.records if "(refused)" in r.getMessage()]
        assert 1 <= len(lines) <= 4 and 1 <= bridge.kinds().count("refused") <= 4  # about one a second
        assert _heartbeat_echoed(first)
    finally:
        for c in others:
            c.close()
        first.close()


def test_a_refused_headset_sends_nothing_through(bridge):
    first = bridge.client("OPERATOR")
    assert wait_for(lambda: bridge.server.client_serial == "OPERATOR")
    host, port = bridge.server.address
    with socket.create_connection((host, port)) as sock:  # tracking before (and without) CONNECT
        sock.sendall(pack(HEAD_TO_HOST, Command.TO_CONTROLLER_FUNCTION, fn.encode_function("Tracking", "{}")))
        assert wait_for(lambda: bridge.server.stats().dropped.get("not_operator", 0) == 1)
    assert bridge.tracking == []
    first.close()


@pytest.mark.parametrize("bridge", [{"takeover": True}], indirect=True)
def test_takeover_replaces_the_operator(bridge):
    first = bridge.client("FIRST")
    assert wait_for(lambda: bridge.server.client_serial == "FIRST")
    second = bridge.client("SECOND")
    try:
        assert wait_for(lambda: bridge.server.client_serial == "SECOND")
        # the swap is visible before its event goes out (the server emits after releasing its lock): wait for it
        assert wait_for(lambda: "replaced" in bridge.kinds()) and "FIRST" in bridge.detail("replaced")
        assert bridge.server.stats().clients_replaced == 1
        assert _link_closed(first)
        assert _heartbeat_echoed(second)
    finally:
        first.close()
        second.close()


def test_the_operators_own_serial_replaces_its_stale_link(bridge):
    stale = bridge.client("PA7N10MGH1234567")
    assert wait_for(lambda: bridge.server.client_serial == "PA7N10MGH1234567")
    again = bridge.client("PA7N10MGH1234567")  # the headset reconnecting after its Wi-Fi dropped
    try:
        assert wait_for(lambda: "reconnected" in bridge.kinds())
        assert _heartbeat_echoed(again) and _link_closed(stale)
    finally:
        stale.close()
        again.close()


@pytest.mark.parametrize("bridge", [{"client_timeout_s": 0.3}], indirect=True)
def test_a_silent_operator_times_out_and_frees_the_bridge(bridge):
    first = bridge.client("SILENT")
    assert wait_for(lambda: bridge.server.client_serial == "SILENT")
    assert wait_for(lambda: "timeout" in bridge.kinds())  # sends nothing for 0.3 s
    assert not bridge.server.connected and bridge.server.stats().timeouts == 1
    second = bridge.client("NEXT")
    try:
        assert wait_for(lambda: bridge.server.client_serial == "NEXT")
    finally:
        first.close()
        second.close()


@pytest.mark.parametrize("bridge", [{"token": "s3cret"}], indirect=True)
def test_token_needed_in_connect_when_configured(bridge):
    wrong = bridge.client("WRONG", token="guess")
    none = bridge.client("NONE")
    try:
        assert wait_for(lambda: bridge.server.stats().auth_failed == 2)
        assert "auth_failed" in bridge.kinds() and not bridge.server.connected  # the event: once per second
        assert _link_closed(wrong) and _link_closed(none)
    finally:
        wrong.close()
        none.close()
    good = bridge.client("GOOD", token="s3cret")
    try:
        assert wait_for(lambda: bridge.server.client_serial == "GOOD")
        good.send_tracking(_head_only())
        assert wait_for(lambda: len(bridge.tracking) == 1)
    finally:
        good.close()


@pytest.mark.parametrize("bridge", [{"token": "s3cret", "connect_timeout_s": 0.3}], indirect=True)
def test_a_connection_without_connect_is_closed(bridge):
    host, port = bridge.server.address
    with socket.create_connection((host, port)) as sock:
        sock.settimeout(3.0)
        assert sock.recv(100) == b""  # closed by the server
    assert "refused" in bridge.kinds() and "no CONNECT" in bridge.detail("refused")


def test_token_is_validated():
    with pytest.raises(ValueError, match="token"):
        BridgeConfig(token="a|b")
    with pytest.raises(ValueError, match="token"):
        BridgeConfig(token="")


def test_bridge_events_reach_the_runtime_event_log():
    """BridgeSource listeners see every event (the runtime turns them into ``bridge_<kind>`` in /events)."""
    from teleopit_teleop.runtime.workers import EventLog
    from teleopit_teleop.sources import BridgeSource

    log = EventLog()
    src = BridgeSource(BridgeConfig(port=0))
    src.add_event_listener(lambda ev: log.emit(f"bridge_{ev.kind}", ev.detail))
    src.start()
    try:
        host, port = src.server.address
        a = HeadsetClient(ClientConfig(host=host, port=port, serial="A"))
        a.connect()
        assert wait_for(lambda: "bridge_connected_sn" in log.kinds())
        b = HeadsetClient(ClientConfig(host=host, port=port, serial="B"))
        b.connect()
        assert wait_for(lambda: "bridge_refused" in log.kinds())
        a.close()
        b.close()
        assert wait_for(lambda: "bridge_disconnected" in log.kinds())
    finally:
        src.stop()
    kinds = log.kinds()
    assert kinds.index("bridge_connected") < kinds.index("bridge_refused") < kinds.index("bridge_disconnected")


# ----------------------------------------------------------------------------------- validation
def _tracking_json(pelvis_m: float = 0.95) -> str:
    joints = [((0.0, pelvis_m if i == 0 else 0.95 + 0.02 * i, -0.08), (0.0, 0.0, 0.0, 1.0)) for i in range(24)]
    return app.message(app.head((0.0, 1.6, 0.0)), app.body(joints), stamp_ns=1_000_000_000)


def test_validator_bounds():
    v = TrackingValidator(PlausibilityConfig(max_offset_m=3.0))
    ok = parse_tracking(_tracking_json())
    v.check(ok)
    np.testing.assert_allclose(v.calibration_u, [0.0, 1.6, 0.0])
    cases = {
        "far_from_origin": _tracking_json(pelvis_m=1e6),
        "far_from_calibration": app.message(app.head((0.0, 1.6, 4.0)), stamp_ns=1),
        "body_span": _tracking_json(pelvis_m=-1.5),
        "bad_quat_norm": app.message(app.head((0.0, 1.6, 0.0), (0.0, 0.0, 0.0, 2.0)), stamp_ns=1),
        "hand_span": app.message(
            app.hands(
                app.hand("leftHand", [((0, 1, 0), (0, 0, 0, 1))] * 25 + [((0, 1.5, 0), (0, 0, 0, 1))]),
                app.hand("rightHand", None),
            ),
            stamp_ns=1,
        ),
    }
    for reason, text in cases.items():
        with pytest.raises(TrackingError) as info:
            v.check(parse_tracking(text))
        assert info.value.reason == reason, text[:80]
    # untracked parts (zero quaternions, what the app sends) are not refused
    v.check(parse_tracking(app.message(app.head((0.0, 0.0, 0.0), (0, 0, 0, 0)), stamp_ns=1)))
    v.reset()
    v.check(parse_tracking(app.message(app.head((0.0, 1.6, 4.0)), stamp_ns=1)))  # a new calibration


def test_plausibility_config_names_the_bad_field():
    with pytest.raises(ValueError, match="max_offset_m"):
        PlausibilityConfig(max_offset_m=float("nan"))
    with pytest.raises(ValueError, match="max_offset_m"):
        PlausibilityConfig(max_offset_m=30.0, max_abs_m=20.0)


def _send_tracking_text(c: HeadsetClient, text: str) -> None:
    c.send(Command.TO_CONTROLLER_FUNCTION, app.payload(text))


def test_one_insane_frame_is_dropped_and_the_stream_goes_on(bridge, caplog):
    caplog.set_level(logging.WARNING, "teleopit_teleop.bridge.server")
    c = bridge.client("PA7N10MGH1234567")
    try:
        for pelvis in (0.95, 0.95, 1e6, 0.95, 0.95):
            _send_tracking_text(c, _tracking_json(pelvis))
        assert wait_for(lambda: len(bridge.tracking) == 4)
        st = bridge.server.stats()
        assert st.dropped == {"far_from_origin": 1} and st.tracking_ok == 4
        assert all(abs(t.body_pose7_u[0, 1] - 0.95) < 1e-9 for t in bridge.tracking)  # the insane one never came out
        assert "dropped" in bridge.kinds()
        assert not [r for r in caplog.records if r.exc_info]  # no traceback
    finally:
        c.close()


def test_huge_numbers_are_dropped_with_one_line_per_reason(bridge, caplog):
    caplog.set_level(logging.DEBUG, "teleopit_teleop.bridge.server")
    c = bridge.client("PA7N10MGH1234567")
    huge = "9" * 400
    try:
        good = json.loads(app.message(app.head((0.0, 1.6, 0.0)), stamp_ns=1))
        bad_grip = ',"Controller":{"left":{"pose":"0,1,0,0,0,0,1","grip":' + huge + "}}"
        for _ in range(50):
            _send_tracking_text(c, app.message(app.head((0.0, 1.6, 0.0)), bad_grip, stamp_ns=1))
            _send_tracking_text(c, json.dumps(dict(good, timeStampNs=int(huge))))
        _send_tracking_text(c, json.dumps(good))
        assert wait_for(lambda: len(bridge.tracking) == 1)
        st = bridge.server.stats()
        assert st.dropped == {"out_of_range": 50, "bad_timestamp": 50}
        lines = [r for r in caplog.records if "dropped" in r.getMessage()]
        assert 2 <= len(lines) <= 4  # one per reason (per second), not one per frame
        assert not [r for r in caplog.records if r.exc_info]
        assert not [r for r in caplog.records if "OverflowError" in r.getMessage()]
    finally:
        c.close()


@pytest.mark.parametrize("claimed", [MAX_PAYLOAD, 5 * 1024 * 1024, 70_000])
def test_a_length_field_over_the_limit_is_refused_from_the_header(bridge, claimed):
    """A header claiming 4 MiB is refused at once: the next frames are delivered without waiting."""
    c = bridge.client("PA7N10MGH1234567")
    try:
        c.send_raw(b"\x3f\x6d" + claimed.to_bytes(4, "little"))  # 6 header bytes, no payload follows
        for _ in range(3):
            c.send_tracking(_head_only())
        assert wait_for(lambda: len(bridge.tracking) == 3)
        assert bridge.server.stats().dropped.get("oversize") == 1
    finally:
        c.close()


def test_droplog_one_line_per_reason_per_period():
    now = [0.0]
    lines = []
    log = DropLog(logging.getLogger("test.droplog"), 1.0, on_report=lambda r, line: lines.append(line), clock=lambda: now[0])
    for i in range(100):
        now[0] = i / 50  # 2 s of drops at 50 Hz
        log.drop("bad_pose", f"frame {i}")
    log.drop("other", "x")
    assert len(lines) == 2 + 1  # t = 0 and t = 1.0 (then pending until the next line), and the other reason
    assert lines[0].startswith("dropped 1 frame(s) (bad_pose)") and "dropped 50 frame(s)" in lines[1]


def test_xr_send_with_the_token_reaches_a_tokened_bridge(bridge_token_server, capsys):
    from teleopit_teleop.cli import xr_send_main

    b = bridge_token_server
    host, port = b.server.address
    code = xr_send_main(["builtin", "--host", host, "--port", str(port), "--duration", "0.2", "--token", "s3cret"])
    assert code == 0, capsys.readouterr().err
    assert wait_for(lambda: len(b.tracking) >= 10)
    assert b.server.stats().auth_failed == 0


@pytest.fixture()
def bridge_token_server():
    b = Bridge(token="s3cret")
    b.server.start()
    yield b
    b.server.stop()
