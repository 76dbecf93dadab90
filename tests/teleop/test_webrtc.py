"""WebRTC video to the headset: aiortc on both ends over loopback (no STUN/TURN, host candidates on 127.0.0.1).

aioice leaves 127.0.0.1 out of its host candidates; the sender itself restricts them to its listen
address (``video.ice.restrict_host_addresses``), and the ``loopback_ice`` fixture patches
``aioice.ice.get_host_addresses`` to ``["127.0.0.1"]`` as well, so the test receiver gathers on loopback.
"""

from __future__ import annotations

import asyncio
import io
import json
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from teleopit_teleop.video import aiortc_available

_why = aiortc_available()
pytestmark = pytest.mark.skipif(_why is not None, reason=_why or "")

ROOT = Path(__file__).resolve().parents[2]
if _why is None:
    import aioice.ice

    _AIOICE_HOST_ADDRESSES = aioice.ice.get_host_addresses  # aioice's own, before any test or sender replaces it


@pytest.fixture
def loopback_ice(monkeypatch):
    import aioice.ice

    monkeypatch.setattr(aioice.ice, "get_host_addresses", lambda use_ipv4=True, use_ipv6=False: ["127.0.0.1"])


def _jpeg(rgb: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="JPEG", quality=80)
    return buf.getvalue()


class Producer:
    """Offers ``pattern(k)`` as JPEG (as the camera process makes them) at ``rate_hz`` on a thread."""

    def __init__(self, sender, rate_hz: float = 10.0) -> None:
        from teleopit_teleop.video.pattern import pattern

        self.sender, self.period = sender, 1.0 / rate_hz
        self.jpegs = [_jpeg(pattern(k)) for k in range(300)]
        self.handed: dict[int, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        k, t0 = 0, time.monotonic()
        while not self._stop.is_set() and k < len(self.jpegs):
            self.handed[k] = time.monotonic_ns()
            self.sender.offer_frame(self.jpegs[k])
            k += 1
            self._stop.wait(max(0.0, t0 + k * self.period - time.monotonic()))

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(2.0)


@pytest.fixture
def sender(loopback_ice):
    from teleopit_teleop.video.sender import VideoConfig, WebRTCVideoSender

    events = []
    s = WebRTCVideoSender(VideoConfig(port=0, peer_timeout_s=2.0), on_event=lambda k, d: events.append((k, d)))
    s.start()
    s.events = events
    yield s
    s.stop()


_RX_LOOP = asyncio.new_event_loop()  # one loop for every test receiver: aiortc objects stay on the loop that made them


def _run(coro):
    return _RX_LOOP.run_until_complete(coro)


def _receive(url: str, n: int, on_frame=None, timeout_s: float = 10.0, close: bool = True):
    from teleopit_teleop.video.client import VideoReceiver

    async def go():
        rx = VideoReceiver(url, on_frame)
        await rx.connect()
        ok = await rx.wait_frames(n, timeout_s)
        if close:
            await rx.close()
        return rx, ok

    return _run(go())


def _wait(cond, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.05)
    return cond()


def test_frames_arrive_and_match_the_sent_image(sender):
    from teleopit_teleop.video.pattern import mean_abs_error, pattern, read_id

    sender.arm("test")
    got = []
    with Producer(sender):
        rx, ok = _receive(sender.url, 15, lambda rgb, t: got.append(rgb))
    assert ok and len(got) >= 15 and rx.error is None
    ids = [read_id(rgb) for rgb in got]
    assert ids == sorted(ids) and len(set(ids)) >= 10  # in order, new frames (not one frame repeated)
    for rgb, k in zip(got[3:], ids[3:], strict=True):
        assert rgb.shape == (240, 320, 3)
        # VP8 after JPEG: ~3 grey levels off the source image; the neighbouring frames and black are > 60 off.
        assert mean_abs_error(rgb, pattern(k)) < 10
        assert min(mean_abs_error(rgb, pattern(k + 1)), mean_abs_error(rgb, pattern(k - 1))) > 30
        assert mean_abs_error(rgb, np.zeros_like(rgb)) > 30
    st = sender.stats()
    assert st["answers"] == 1 and st["peers_connected"] == 1 and st["frames_new"] >= 15 and st["sender_errors"] == 0
    assert ("video_peer_connected", "peer 1") in sender.events


def test_only_loopback_candidates_and_sockets(monkeypatch):
    """With aioice's own address list (this machine's interfaces), the sender still gathers on 127.0.0.1 only."""
    from teleopit_teleop.video.ice import sdp_candidates
    from teleopit_teleop.video.sender import VideoConfig, WebRTCVideoSender

    assert _AIOICE_HOST_ADDRESSES.__module__ == "aioice.ice"
    monkeypatch.setattr(aioice.ice, "get_host_addresses", _AIOICE_HOST_ADDRESSES)  # every non-loopback interface
    s = WebRTCVideoSender(VideoConfig(port=0))
    s.start()
    s.arm("test")
    sockets = []

    def on_frame(rgb, t):
        if not sockets:
            psutil = pytest.importorskip("psutil")
            sockets.extend(c for c in psutil.Process().net_connections(kind="inet") if c.laddr)

    try:
        assert s.address[0] == "127.0.0.1"
        with Producer(s):
            rx, ok = _receive(s.url, 3, on_frame)
    finally:
        s.stop()
    assert ok
    for sdp in (rx.answer_sdp, rx.offer_sdp):
        cands = sdp_candidates(sdp)
        assert cands and all(c.address == "127.0.0.1" and c.type == "host" for c in cands), cands
        assert "typ srflx" not in sdp and "typ relay" not in sdp
    assert sockets and {c.laddr.ip for c in sockets} <= {"127.0.0.1"}, sorted({c.laddr.ip for c in sockets})


def test_latest_only_hub_and_repeat_of_the_last_frame():
    from teleopit_teleop.video.hub import FrameHub
    from teleopit_teleop.video.track import VIDEO_CLOCK_RATE, LatestFrameTrack

    hub = FrameHub()
    track = LatestFrameTrack(hub, max_fps=100.0, repeat_after_s=0.2)
    a, b, c = (np.full((32, 48, 3), v, np.uint8) for v in (10, 20, 30))

    async def go():
        hub.offer(a)
        f1 = await track.recv()  # subscribes
        hub.offer(b)
        hub.offer(c)  # replaces the unread b
        f2 = await track.recv()
        t0 = time.monotonic()
        f3 = await track.recv()  # nothing new: the last frame again after repeat_after_s
        dt = time.monotonic() - t0
        track.stop()
        return f1, f2, f3, dt

    f1, f2, f3, dt = asyncio.run(go())
    assert [int(f.to_ndarray(format="rgb24")[0, 0, 0]) for f in (f1, f2, f3)] == [10, 30, 30]
    assert hub.overwritten == 1 and track.frames_new == 2 and track.frames_repeated == 1
    assert 0.18 <= dt < 0.5
    assert f1.pts < f2.pts < f3.pts and (f3.pts - f2.pts) / VIDEO_CLOCK_RATE == pytest.approx(dt, abs=0.05)


def test_bad_frames_are_counted_and_skipped():
    from teleopit_teleop.video.hub import FrameError, FrameHub, decode_frame
    from teleopit_teleop.video.track import LatestFrameTrack

    with pytest.raises(FrameError, match="must be even"):
        decode_frame(np.zeros((31, 48, 3), np.uint8))
    with pytest.raises(FrameError, match="not a decodable image"):
        decode_frame(b"not a jpeg")
    with pytest.raises(TypeError, match="JPEG bytes or an RGB array"):
        FrameHub().offer("a string")
    hub = FrameHub()
    track = LatestFrameTrack(hub, max_fps=100.0, repeat_after_s=5.0)

    async def go():
        hub.offer(b"\xff\xd8 truncated jpeg")
        task = asyncio.ensure_future(track.recv())
        await asyncio.sleep(0.05)
        hub.offer(_jpeg(np.full((32, 48, 3), 200, np.uint8)))
        return await asyncio.wait_for(task, 2.0)

    frame = asyncio.run(go())
    assert abs(int(frame.to_ndarray(format="rgb24")[16, 24, 0]) - 200) <= 3
    assert hub.bad_frames == 1 and track.frames_skipped_bad == 1


def test_offer_requests_are_validated(sender):
    from teleopit_teleop.video.client import SignallingError, post_offer
    from teleopit_teleop.video.ice import drop_mdns_candidates
    from teleopit_teleop.video.sender import OfferError, parse_offer

    with pytest.raises(OfferError, match="'type' must be 'offer', got 'answer'"):
        parse_offer(json.dumps({"type": "answer", "sdp": "v=0"}).encode())
    with pytest.raises(OfferError, match="field 'sdp'"):
        parse_offer(json.dumps({"type": "offer", "sdp": 3}).encode())
    with pytest.raises(OfferError, match="not UTF-8 JSON"):
        parse_offer(b"{")
    with pytest.raises(OfferError, match="no 'm=video'"):
        parse_offer(json.dumps({"type": "offer", "sdp": "v=0\r\nm=audio 9 UDP/TLS/RTP/SAVPF 0\r\n"}).encode())
    sdp = "v=0\r\na=candidate:1 1 udp 2122 abc.local 5000 typ host\r\na=candidate:2 1 udp 2122 127.0.0.1 5001 typ host\r\n"
    kept, dropped = drop_mdns_candidates(sdp)
    assert dropped == 1 and "abc.local" not in kept and "127.0.0.1 5001" in kept
    with pytest.raises(SignallingError, match="HTTP 409.*StartReceivePcCamera"):  # not armed
        post_offer(sender.url, {"type": "offer", "sdp": "v=0\r\nm=video 9 UDP/TLS/RTP/SAVPF 96\r\n"})
    sender.arm("test")
    with pytest.raises(SignallingError, match="HTTP 400.*negotiation_failed"):  # armed, but not a real SDP
        post_offer(sender.url, {"type": "offer", "sdp": "v=0\r\nm=video 9 UDP/TLS/RTP/SAVPF 96\r\n"})
    req = urllib.request.Request(sender.url.replace("/offer", "/nope"), b"{}", method="POST")
    with pytest.raises(urllib.error.HTTPError) as info:
        urllib.request.urlopen(req, timeout=5)
    assert info.value.code == 404
    st = sender.stats()
    assert st["rejected"] == {"not_armed": 1, "negotiation_failed": 1} and st["peers"] == 0


_CHILD = """
import asyncio, sys
from teleopit_teleop.video.client import VideoReceiver
from teleopit_teleop.video.ice import restrict_host_addresses
restrict_host_addresses("127.0.0.1")
async def main():
    rx = VideoReceiver(sys.argv[1])
    await rx.connect()
    await rx.wait_frames(3, 10)
    print("frames", rx.frames, flush=True)
    await asyncio.sleep(60)
asyncio.run(main())
"""


def test_sender_survives_receivers_that_vanish_close_or_break_the_codec(sender, monkeypatch):
    sender.arm("test")
    with Producer(sender):
        # 1. a receiver process killed (no goodbye): the peer times out (no RTCP for 2 s) and is counted
        child = subprocess.Popen([sys.executable, "-c", _CHILD, sender.url], cwd=ROOT, stdout=subprocess.PIPE, text=True)
        try:
            assert child.stdout.readline().startswith("frames"), "the child receiver got no frames"
            assert sender.num_peers() == 1
        finally:
            child.kill()
            child.wait(5)
        assert _wait(lambda: sender.num_peers() == 0, 6.0)
        assert sender.stats()["peers_closed"] == {"peer_timeout": 1}
        # 2. a receiver that closes its connection
        _, ok = _receive(sender.url, 3)
        assert ok and _wait(lambda: sender.stats()["peers_closed"].get("closed_by_peer") == 1, 5.0)
        # 3. the encoder raises: aiortc's send loop ends, the peer is closed and counted
        from aiortc.codecs import vpx

        calls = []
        real = vpx.Vp8Encoder.encode

        def failing(self, frame, force_keyframe=False):
            calls.append(1)
            if len(calls) == 3:
                raise RuntimeError("injected codec error")
            return real(self, frame, force_keyframe)

        monkeypatch.setattr(vpx.Vp8Encoder, "encode", failing)
        rx, _ = _receive(sender.url, 10, timeout_s=3.0, close=False)
        assert _wait(lambda: sender.stats()["sender_errors"] == 1, 5.0)
        assert rx.frames == 2 and sender.stats()["peers_closed"].get("sender_error") == 1
        _run(rx.close())
        monkeypatch.setattr(vpx.Vp8Encoder, "encode", real)
        # still serving
        _, ok = _receive(sender.url, 3)
        assert ok and sender.running
    st = sender.stats()
    assert st["answers"] == 4 and st["peers_connected"] == 4 and st["loop_errors"] == 0


def test_start_and_stop_by_the_bridge_camera_functions(sender):
    from teleopit_teleop.bridge.client import ClientConfig, HeadsetClient
    from teleopit_teleop.bridge.functions import START_CAMERA, STOP_CAMERA
    from teleopit_teleop.bridge.server import BridgeConfig, BridgeServer
    from teleopit_teleop.video.client import SignallingError, post_offer
    from teleopit_teleop.video.control import BridgeCameraControl

    server = BridgeServer(BridgeConfig(port=0))
    host, port = server.start()
    control = BridgeCameraControl(lambda: server)
    stop = threading.Event()

    def poll():  # the runtime's video worker does this at 10 Hz
        while not stop.is_set():
            control.poll(sender)
            time.sleep(0.05)

    poller = threading.Thread(target=poll, daemon=True)
    poller.start()
    headset = HeadsetClient(ClientConfig(host=host, port=port))
    headset.connect()
    try:
        with Producer(sender):
            with pytest.raises(SignallingError, match="HTTP 409"):
                post_offer(sender.url, {"type": "offer", "sdp": "v=0\r\nm=video 9 UDP/TLS/RTP/SAVPF 96\r\n"})
            headset.send_function(START_CAMERA, json.dumps({"resolution": "320x240"}))
            assert _wait(lambda: sender.armed, 3.0)
            rx, ok = _receive(sender.url, 3, close=False)
            assert ok and sender.num_peers() == 1
            headset.send_function(STOP_CAMERA)
            assert _wait(lambda: sender.num_peers() == 0 and not sender.armed, 3.0)
            _run(rx.close())
            assert sender.stats()["peers_closed"] == {"disarmed": 1}
            with pytest.raises(SignallingError, match="HTTP 409"):
                post_offer(sender.url, {"type": "offer", "sdp": "v=0\r\nm=video 9 UDP/TLS/RTP/SAVPF 96\r\n"})
            headset.send_function(START_CAMERA)
            assert _wait(lambda: sender.armed, 3.0)
            _, ok = _receive(sender.url, 3)
            assert ok
    finally:
        stop.set()
        poller.join(2.0)
        headset.close()
        server.stop()
    kinds = [k for k, _ in sender.events]
    assert kinds.count("video_armed") == 2 and kinds.count("video_disarmed") == 1


def test_runtime_sends_the_neck_camera_and_keeps_control_when_video_fails(short_session, loopback_ice):
    """``TeleopConfig(video="webrtc")`` on the sim robot: the rendered camera arrives; a killed video worker and
    stopped sender threads are restarted by the supervisor while control runs on."""
    from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopRuntime
    from teleopit_teleop.sources import ReplaySource

    class Zero:
        use_history = True

        def __call__(self, obs, hist=None):
            return np.zeros((1, 29))

    cfg = TeleopConfig(robot="sim", camera=True, auto_mocap_s=None, video="webrtc", video_port=0)
    rt = TeleopRuntime(cfg, policy=Zero(), source=ReplaySource(short_session, transport="tcp"))
    result: dict = {}

    def client() -> None:
        try:
            assert _wait(lambda: rt.video.running and rt.camera.frames >= 2, 30.0)
            frames: list = []
            rx, result["ok1"] = _receive(rt.video.url, 5, lambda rgb, t: frames.append(rgb), timeout_s=10.0)
            # the most textured of the first frames: a zero-action G1 can sink and put its neck camera under the
            # floor (a black frame, docs/teleop.md) before the last of them is sent
            result["frame"] = max(frames, key=lambda f: float(f.std())) if frames else rx.last
            steps = rt.control.policy_steps
            rt.supervisor.workers["video"].kill()  # the worker dies: restarted, the sender keeps running
            assert _wait(lambda: rt.supervisor.workers["video"].restarts == 1, 5.0)
            rt.video.stop()  # the sender's threads go away: the worker raises and its restart starts them again
            assert _wait(lambda: rt.supervisor.workers["video"].restarts == 2 and rt.video.running, 5.0)
            _, result["ok2"] = _receive(rt.video.url, 3, timeout_s=10.0)
            result["steps"] = (steps, rt.control.policy_steps)
        except BaseException as exc:  # noqa: BLE001 - reported by the test body
            result["error"] = exc
        finally:
            rt.supervisor.stop_requested.set()

    thread = threading.Thread(target=client, daemon=True)

    def on_tick(r):
        if not thread.is_alive() and "started" not in result:
            result["started"] = True
            thread.start()
        if time.monotonic() - r.t_start > 45:
            r.supervisor.stop_requested.set()

    assert rt.run(on_tick) == 0
    thread.join(5.0)
    assert "error" not in result, result.get("error")
    assert result["ok1"] and result["ok2"]
    frame = result["frame"]
    assert frame.shape == (240, 320, 3) and frame.std() > 5  # a rendered scene, not a flat or black image
    assert result["steps"][1] > result["steps"][0] and not rt.supervisor.critical_failed.is_set()
    summary = rt.summary()["video"]
    assert summary["armed"] and summary["answers"] == 2 and summary["frames_offered"] >= 5
    kinds = rt.events.kinds()
    assert "video_armed" in kinds and "video_peer_connected" in kinds and kinds.count("worker_restarted") >= 2


def test_video_option_errors_are_clear(capsys):
    from teleopit_teleop.cli import teleop_main
    from teleopit_teleop.runtime.runtime import TeleopConfig

    with pytest.raises(ValueError, match="TeleopConfig.video='rtsp'; valid: none, webrtc"):
        TeleopConfig(video="rtsp")
    policy = ROOT / "assets" / "policies" / "g1track.pt"
    if not policy.exists():
        pytest.skip(f"{policy} not found (the CLI refuses to start without a policy before it looks at --video)")
    assert teleop_main(["--robot", "fake", "--video", "webrtc", "--no-keyboard", "--transport", "inproc"]) == 2
    assert "--video webrtc needs the neck camera: --robot sim with --camera on" in capsys.readouterr().err
