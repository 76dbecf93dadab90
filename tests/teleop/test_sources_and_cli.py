"""XRSource implementations, the session files and ``xr-send`` over loopback."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from teleopit_teleop.bridge.server import BridgeConfig, BridgeServer
from teleopit_teleop.cli import xr_send_main
from teleopit_teleop.session import SessionError, load_session, save_session
from teleopit_teleop.sources import ReplaySource, SourceOptions, make_source


def wait_for(cond, timeout_s: float = 3.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not cond():
        time.sleep(0.005)
    return cond()


@pytest.mark.parametrize("transport", ["tcp", "inproc"])
def test_replay_source_plays_at_real_rate(tiny_session, transport):
    short_session = tiny_session
    src = ReplaySource(short_session, loop=False, transport=transport)
    t0 = time.monotonic()
    with src:
        assert src.finished.wait(5.0)
        elapsed = time.monotonic() - t0
        assert wait_for(lambda: src.channel.published == len(short_session.frames))
    # paced, not dumped: never faster than the recording (a loaded machine may only make it later)
    assert short_session.duration_s - 0.1 <= elapsed <= short_session.duration_s + 3.0
    frame = src.latest().value
    assert frame.body_joint_pos_w.shape == (24, 3) and frame.right_hand.joint_pos_w.shape == (26, 3)
    if transport == "tcp":
        assert src.server is not None and src.server.address[0] == "127.0.0.1"
        assert not src.server.discovery_running
        assert src.stats()["tracking_ok"] == len(short_session.frames)


def test_make_source_specs(tmp_path, short_session):
    src = make_source("replay:builtin")
    assert isinstance(src, ReplaySource) and src.session.name == "builtin" and src.transport == "tcp"
    with pytest.raises(ValueError, match="discovery"):
        make_source("replay:builtin", SourceOptions(discovery=True))
    pico = make_source("pico")
    assert pico.server.config.host == "127.0.0.1" and not pico.server.config.discovery
    with pytest.raises(ValueError, match="unknown input"):
        make_source("bvh-tcp")  # bvh-udp, xrobotoolkit and .bvh replays: tests/teleop/test_{bvh,xrobotoolkit}_source*.py
    with pytest.raises(ValueError, match="unknown input"):
        make_source("webcam")
    with pytest.raises(SessionError):
        make_source(f"replay:{tmp_path / 'missing.jsonl'}")


def test_session_file_round_trip_and_bad_lines(tmp_path, short_session):
    path = tmp_path / "s.jsonl.gz"
    save_session(short_session, path)
    back = load_session(path)
    assert len(back.frames) == len(short_session.frames) and back.skipped == 0
    np.testing.assert_allclose(back.frames[7].body_pose7_u, short_session.frames[7].body_pose7_u, atol=1e-6)
    plain = tmp_path / "s.jsonl"
    lines = [
        json.dumps({"format": "teleopit-xr-session", "version": 1, "rate_hz": 72.0}),
        "not json",
        json.dumps({"t": 0.0, "value": {"Head": {"pose": "1,2"}}}),
        json.dumps({"t": 0.1, "value": {"Head": {"pose": "0,1.6,0,0,0,0,1"}}}),
    ]
    plain.write_text("\n".join(lines) + "\n")
    s = load_session(plain)
    assert len(s.frames) == 1 and s.skipped == 2
    (tmp_path / "bad.jsonl").write_text("{}\n")
    with pytest.raises(SessionError, match="not a"):
        load_session(tmp_path / "bad.jsonl")


def test_session_loops_seamlessly(short_session):
    times = [t for t, _ in short_session.timed(loop=True, max_loops=2)]
    assert len(times) == 2 * len(short_session.frames)
    assert np.allclose(np.diff(times), 1 / 72.0)


def test_xr_send_plays_a_file_to_a_bridge(tmp_path, short_session):
    path = tmp_path / "rec.jsonl"
    save_session(short_session, path)
    got = []
    with BridgeServer(BridgeConfig(port=0), on_tracking=lambda tr, ns: got.append(tr)) as srv:
        rc = xr_send_main([str(path), "--host", "127.0.0.1", "--port", str(srv.address[1]), "--duration", "0.5"])
        assert rc == 0
        assert wait_for(lambda: len(got) == 37)  # t = 0 .. 0.5 s at 72 Hz
        assert srv.stats().frames.get("CLIENT_HEARTBEAT", 0) >= 1
        assert srv.client_serial in (None, "TELEOPIT-XR-SEND")


def test_xr_send_reports_errors(tmp_path, capsys):
    assert xr_send_main([str(tmp_path / "nope.jsonl")]) == 2
    with BridgeServer(BridgeConfig(port=0)) as srv:
        port = srv.address[1]
    assert xr_send_main(["builtin", "--port", str(port), "--duration", "0.1"]) == 2  # nothing listens now
    assert "cannot connect" in capsys.readouterr().err
