"""The bridge over loopback: session sequence, heartbeats, bad input, replacement, staleness."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

from teleopit_teleop.bridge import functions as fn
from teleopit_teleop.bridge.client import ClientConfig, HeadsetClient
from teleopit_teleop.bridge.discovery import discovery_datagram
from teleopit_teleop.bridge.protocol import HEAD_TO_HEADSET, HEAD_TO_HOST, Command, pack, parse_frame
from teleopit_teleop.bridge.server import BridgeConfig, BridgeEvent, BridgeServer
from teleopit_teleop.channels import FreshnessConfig, StaleGuard
from teleopit_teleop.sources import BridgeSource


def wait_for(cond, timeout_s: float = 3.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.005)
    return cond()


class Recorder:
    def __init__(self) -> None:
        self.tracking: list = []
        self.events: list[BridgeEvent] = []
        self.lock = threading.Lock()

    def on_tracking(self, tr, recv_ns):
        with self.lock:
            self.tracking.append((tr, recv_ns))

    def on_event(self, ev):
        with self.lock:
            self.events.append(ev)

    def kinds(self):
        with self.lock:
            return [e.kind for e in self.events]


@pytest.fixture()
def server():
    rec = Recorder()
    srv = BridgeServer(BridgeConfig(port=0), on_tracking=rec.on_tracking, on_event=rec.on_event)
    srv.start()
    srv.rec = rec
    yield srv
    srv.stop()


def client_for(srv, serial="PC2310TEST") -> HeadsetClient:
    host, port = srv.address
    c = HeadsetClient(ClientConfig(host=host, port=port, serial=serial))
    c.connect()
    return c


def test_defaults_bind_loopback_without_discovery():
    cfg = BridgeConfig()
    assert cfg.host == "127.0.0.1" and cfg.port == 63901 and not cfg.discovery
    srv = BridgeServer(BridgeConfig(port=0))
    srv.start()
    try:
        assert srv.address[0] == "127.0.0.1"
        assert not srv.discovery_running
    finally:
        srv.stop()


def test_discovery_needs_explicit_lan_address():
    with pytest.raises(ValueError, match="discovery"):
        BridgeConfig(discovery=True)
    assert BridgeConfig(host="0.0.0.0", discovery=True).discovery


def test_discovery_datagram_bytes():
    data = discovery_datagram("192.168.1.10", 63901, 0)
    frame = parse_frame(data)
    assert frame.head == HEAD_TO_HEADSET and frame.command == Command.TCPIP
    assert fn.decode_address(frame.payload) == ("192.168.1.10", 63901)
    assert data.hex() == "cf7e120000003139322e3136382e312e31307c36333930310000000000000000a5"


def test_session_sequence(server, short_session):
    """discovery payload (bytes only), CONNECT, version, tracking, heartbeats, camera start/stop."""
    ip, port = fn.decode_address(parse_frame(discovery_datagram("127.0.0.1", server.address[1])).payload)
    client = HeadsetClient(ClientConfig(host=ip, port=port, serial="PC2310TEST"))
    client.connect()
    try:
        assert wait_for(lambda: server.client_serial == "PC2310TEST")
        assert wait_for(lambda: server.client_version == "teleopit-xr-send/1")
        client.send_function(fn.START_CAMERA, "")
        assert wait_for(lambda: server.camera_requested)
        sent = client.play(((i / 72.0, f) for i, f in enumerate(short_session.frames[:36])), restamp=False)
        assert sent == 36
        client.send_heartbeat()
        assert wait_for(lambda: client.stats.received.get("CLIENT_HEARTBEAT", 0) >= 2)
        client.send_function(fn.STOP_CAMERA, "")
        assert wait_for(lambda: not server.camera_requested)
        assert wait_for(lambda: len(server.rec.tracking) == 36)
        assert server.send_function("Vibrate", "1")
        assert wait_for(lambda: client.stats.functions_received == ["Vibrate"])
    finally:
        client.close()
    assert wait_for(lambda: "disconnected" in server.rec.kinds())
    assert not server.connected
    kinds = server.rec.kinds()
    for kind in ("connected", "connected_sn", "version", "camera_start", "camera_stop", "disconnected"):
        assert kind in kinds, kind
    assert kinds.index("camera_start") < kinds.index("camera_stop")
    stats = server.stats()
    assert stats.tracking_ok == 36 and stats.heartbeats_echoed >= 2 and stats.dropped == {}
    np.testing.assert_allclose(server.rec.tracking[5][0].body_pose7_u, short_session.frames[5].body_pose7_u, atol=1e-6)


def test_malformed_input_is_dropped_and_counted(server):
    client = client_for(server)
    try:
        bad = [
            b"\x00\x11garbage-before-a-head",
            pack(HEAD_TO_HOST, Command.TO_CONTROLLER_FUNCTION, b"not json"),
            pack(HEAD_TO_HOST, Command.TO_CONTROLLER_FUNCTION, fn.encode_function(fn.TRACKING, "{broken")),
            pack(
                HEAD_TO_HOST,
                Command.TO_CONTROLLER_FUNCTION,
                fn.encode_function(fn.TRACKING, {"Head": {"pose": "NaN,0,0,0,0,0,1"}}),
            ),
            pack(
                HEAD_TO_HOST,
                Command.TO_CONTROLLER_FUNCTION,
                fn.encode_function(fn.TRACKING, {"Body": {"joints": [{"p": "0,1,0,0,0,0,1"}] * 23, "len": 23}}),
            ),
            pack(HEAD_TO_HOST, Command.TO_CONTROLLER_FUNCTION, b"\xff\xfe"),
            pack(HEAD_TO_HOST, Command.CLIENT_HEARTBEAT)[:-1] + b"\x00",  # bad end byte
            b"\x3f\x23" + (5 * 1024 * 1024).to_bytes(4, "little"),  # length over 4 MiB
        ]
        for b in bad:
            client.send_raw(b)
        client.send_heartbeat()
        assert wait_for(lambda: client.stats.received.get("CLIENT_HEARTBEAT", 0) >= 1)
        stats = server.stats()
        for reason in ("bad_head", "not_json", "non_finite", "missing_joints", "not_utf8", "bad_end", "oversize"):
            assert stats.dropped.get(reason, 0) >= 1, (reason, stats.dropped)
        assert stats.tracking_ok == 0 and not server.rec.tracking
    finally:
        client.close()


def test_fuzz_garbage_over_tcp_never_stops_the_server(server):
    rng = np.random.default_rng(11)
    client = client_for(server)
    try:
        for _ in range(200):
            client.send_raw(rng.integers(0, 256, size=int(rng.integers(1, 200)), dtype=np.uint8).tobytes())
    finally:
        client.close()
    # The server still serves a new, well-behaved client.
    client = client_for(server)
    try:
        client.send_heartbeat()
        assert wait_for(lambda: client.stats.received.get("CLIENT_HEARTBEAT", 0) >= 1)
    finally:
        client.close()
    assert server.stats().dropped


def test_second_client_is_refused_and_reconnect_works(server):
    first = client_for(server, "FIRST")
    assert wait_for(lambda: server.client_serial == "FIRST")
    second = client_for(server, "SECOND")
    try:
        assert wait_for(lambda: "refused" in server.rec.kinds())
        assert server.client_serial == "FIRST" and server.stats().refused == 1
        assert server.stats().clients_replaced == 0
        with pytest.raises(OSError):  # the refused client's link is closed
            for _ in range(50):
                second.send_heartbeat()
                time.sleep(0.01)
        first.send_heartbeat()
        assert wait_for(lambda: first.stats.received.get("CLIENT_HEARTBEAT", 0) >= 1)
    finally:
        first.close()
        second.close()
    assert wait_for(lambda: not server.connected)
    third = client_for(server, "THIRD")  # the bridge is free again after a disconnect
    try:
        assert wait_for(lambda: server.client_serial == "THIRD")
    finally:
        third.close()


def test_client_that_stops_sending_goes_stale_then_hold_then_resume(short_session):
    src = BridgeSource(BridgeConfig(port=0))
    src.start()
    host, port = src.server.address
    guard: StaleGuard[object, str] = StaleGuard("default-pose", FreshnessConfig(max_age_s=0.08, resume_after=3))
    client = HeadsetClient(ClientConfig(host=host, port=port))
    client.connect()
    try:
        frames = short_session.frames
        for i in range(5):
            client.send_tracking(frames[i])
            assert wait_for(lambda i=i: src.channel.published == i + 1)
            out = guard.step(src.latest(), lambda f: f"cmd@{f.timestamp_ns}")
        assert out.fresh and out.command.startswith("cmd@")
        held = out.command
        time.sleep(0.15)  # the headset goes silent
        out = guard.step(src.latest(), lambda f: "never")
        assert not out.fresh and out.command == held and out.state.value == "stale"
        outs = []
        for i in range(5, 9):
            client.send_tracking(frames[i])
            assert wait_for(lambda i=i: src.channel.published == i + 1)
            outs.append(guard.step(src.latest(), lambda f: "resumed"))
        assert [o.fresh for o in outs] == [False, False, True, True]  # resumes after a run of 3
        assert outs[0].command == held and outs[-1].command == "resumed"
    finally:
        client.close()
        src.stop()


def test_server_stop_is_prompt_with_a_connected_client(short_session):
    srv = BridgeServer(BridgeConfig(port=0))
    srv.start()
    host, port = srv.address
    client = client_for(srv)
    t0 = time.monotonic()
    srv.stop()
    assert time.monotonic() - t0 < 2.0
    client.close()
    with pytest.raises(OSError):
        socket.create_connection((host, port), timeout=0.2)
