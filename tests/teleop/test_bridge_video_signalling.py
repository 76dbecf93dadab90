"""Video to the headset over the app's own signalling, end to end on loopback.

aiortc plays the headset app's ``WebRtcCameraReceiver`` (``BotRunner64/pico-bridge``,
``Assets/Scripts/PicoBridge/Camera/WebRtcCameraReceiver.cs``) as its code does: send
``StartReceivePcCamera`` with its camera JSON; on ``WebRtcOffer`` read ``sdp``/``type`` by searching the
function JSON for the keys (``ExtractString``), set the remote offer, answer, send ``WebRtcAnswer``
``{"type":"answer","sdp":...}``; trickle its candidates as ``WebRtcIceCandidate``
``{"candidate","sdpMid","sdpMLineIndex"}`` (its answer leaves them out, as Unity WebRTC's answer made
before gathering ends does); add the PC's trickled candidates; ``StopReceivePcCamera`` with ``""``.
Everything binds 127.0.0.1.
"""

from __future__ import annotations

import asyncio
import io
import json
import re
import socket
import threading
import time

import app_shapes as app
import numpy as np
import pytest

from teleopit_teleop.bridge.protocol import HEAD_TO_HEADSET, HEAD_TO_HOST, Command, FrameDecoder, pack
from teleopit_teleop.bridge.server import BridgeConfig, BridgeServer
from teleopit_teleop.video import aiortc_available

_why = aiortc_available()
pytestmark = pytest.mark.skipif(_why is not None, reason=_why or "")

CAMERA_JSON = '{"codec":"webrtc","source":"test-pattern","width":320,"height":240,"fps":30,"bitrate":2000000}'


@pytest.fixture
def loopback_ice(monkeypatch):
    import aioice.ice

    monkeypatch.setattr(aioice.ice, "get_host_addresses", lambda use_ipv4=True, use_ipv6=False: ["127.0.0.1"])


def extract_string(json_text: str, key: str) -> str:
    """The app's ``ExtractString``: the first string after ``"key":`` in the raw text, unescaped."""
    i = json_text.find(f'"{key}"')
    if i < 0:
        return ""
    colon = json_text.find(":", i + len(key) + 2)
    start = json_text.find('"', colon + 1) if colon >= 0 else -1
    if start < 0:
        return ""
    out, esc = [], False
    for c in json_text[start + 1 :]:
        if esc:
            out.append({"n": "\n", "r": "\r", "t": "\t"}.get(c, c))
            esc = False
        elif c == "\\":
            esc = True
        elif c == '"':
            return "".join(out)
        else:
            out.append(c)
    return ""


def extract_int(json_text: str, key: str) -> int | None:
    """The app's ``ExtractNullableInt``."""
    m = re.search(rf'"{key}"\s*:\s*(\d+)', json_text)
    return int(m.group(1)) if m else None


def function_name(json_text: str) -> str:
    """``PicoTcpClient.HandleFunction``'s quick parse of ``functionName``."""
    return extract_string(json_text, "functionName")


class AppCameraReceiver:
    """The headset app's camera receiver, played by aiortc over a bridge connection."""

    def __init__(self, address) -> None:
        self.sock = socket.create_connection(address, timeout=2.0)
        self.loop = asyncio.new_event_loop()
        self.loop_thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.loop_thread.start()
        self.pc = None
        self.frames: list[np.ndarray] = []
        self.functions: list[str] = []
        self.offer_json: str | None = None
        self.errors: list[str] = []
        self._closed = threading.Event()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()
        self._send(Command.CONNECT, app.connect_payload("PA7N10MGH1234567"))
        self._send(Command.SEND_VERSION, app.VERSION_PAYLOAD)

    def _send(self, command: Command, payload: bytes) -> None:
        self.sock.sendall(pack(HEAD_TO_HOST, command, payload))

    def send_function(self, name: str, value_json: str) -> None:
        """``PicoTcpClient.SendFunction``: the value JSON inserted as it is."""
        self._send(Command.TO_CONTROLLER_FUNCTION, f'{{"functionName":"{name}","value":{value_json}}}'.encode())

    def _read(self) -> None:
        dec = FrameDecoder(heads=(HEAD_TO_HEADSET,))
        self.sock.settimeout(0.2)
        while not self._closed.is_set():
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                break
            if not data:
                break
            for frame in dec.feed(data):
                if frame.command != Command.FROM_CONTROLLER_COMMON_FUNCTION:
                    continue
                text = frame.payload.decode("utf-8")
                name = function_name(text)
                self.functions.append(name)
                if name == "WebRtcOffer":  # PicoBridgeManager.OnFunction -> HandleFunction
                    self.offer_json = text
                    asyncio.run_coroutine_threadsafe(self._handle_offer(text), self.loop)
                elif name == "WebRtcIceCandidate":
                    asyncio.run_coroutine_threadsafe(self._handle_remote_ice(text), self.loop)

    async def _handle_offer(self, text: str) -> None:
        from aiortc import RTCConfiguration, RTCPeerConnection, RTCSessionDescription

        try:
            sdp, kind = extract_string(text, "sdp"), extract_string(text, "type")
            assert sdp.startswith("v=0") and kind == "offer", (kind, sdp[:20])
            self.pc = pc = RTCPeerConnection(RTCConfiguration(iceServers=[]))

            @pc.on("track")
            def on_track(track) -> None:
                async def pull() -> None:
                    while True:
                        try:
                            frame = await track.recv()
                        except Exception:  # noqa: BLE001 - the track ended (MediaStreamError) or the peer closed
                            return
                        self.frames.append(frame.to_ndarray(format="rgb24"))

                asyncio.ensure_future(pull())

            await pc.setRemoteDescription(RTCSessionDescription(sdp=sdp, type="offer"))
            await pc.setLocalDescription(await pc.createAnswer())
            local = pc.localDescription.sdp
            no_candidates = "\r\n".join(
                ln for ln in local.split("\r\n") if not ln.startswith("a=candidate:") and not ln.startswith("a=end-of-candidates")
            )
            self.send_function("WebRtcAnswer", json.dumps({"type": "answer", "sdp": no_candidates}))
            index, mid = -1, None
            for line in local.split("\r\n"):  # OnIceCandidate, one function each
                if line.startswith("m="):
                    index, mid = index + 1, None
                elif line.startswith("a=mid:"):
                    mid = line[6:]
                elif line.startswith("a=candidate:"):
                    self.send_function(
                        "WebRtcIceCandidate",
                        "{" + f'"candidate":{json.dumps(line[2:])},"sdpMid":{json.dumps(mid)},"sdpMLineIndex":{index}' + "}",
                    )
        except Exception as exc:  # noqa: BLE001 - reported by the test
            self.errors.append(repr(exc))

    async def _handle_remote_ice(self, text: str) -> None:
        from aiortc.sdp import candidate_from_sdp

        if self.pc is None:
            return
        cand_text = extract_string(text, "candidate")
        if not cand_text:
            return
        cand = candidate_from_sdp(cand_text.split(":", 1)[1])
        cand.sdpMid, cand.sdpMLineIndex = extract_string(text, "sdpMid") or None, extract_int(text, "sdpMLineIndex")
        try:
            await self.pc.addIceCandidate(cand)
        except Exception as exc:  # noqa: BLE001
            self.errors.append(f"addIceCandidate: {exc!r}")

    def close(self) -> None:
        self._closed.set()
        if self.pc is not None:
            asyncio.run_coroutine_threadsafe(self.pc.close(), self.loop).result(5.0)
        self.sock.close()
        self.reader.join(2.0)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.loop_thread.join(2.0)


def _jpeg(rgb: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="JPEG", quality=85)
    return buf.getvalue()


def _wait(cond, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


def test_headset_receives_video_through_bridge_signalling(loopback_ice):
    from teleopit_teleop.video.control import BridgeCameraControl
    from teleopit_teleop.video.pattern import mean_abs_error, pattern, read_id
    from teleopit_teleop.video.sender import VideoConfig, WebRTCVideoSender
    from teleopit_teleop.video.signalling import BridgeVideoSignalling

    server = BridgeServer(BridgeConfig(port=0))
    server.start()
    sender = WebRTCVideoSender(VideoConfig(port=0))
    sender.start()
    control = BridgeCameraControl(lambda: server)
    signalling = BridgeVideoSignalling(sender, lambda: server)
    stop = threading.Event()
    jpegs = [_jpeg(pattern(k)) for k in range(200)]

    def video_worker() -> None:  # what the runtime's video worker and camera hook do, at 10 / 20 Hz
        k = 0
        while not stop.is_set():
            control.poll(sender)
            signalling.poll()
            sender.offer_frame(jpegs[k % len(jpegs)])
            k += 1
            stop.wait(0.05)

    worker = threading.Thread(target=video_worker, daemon=True)
    worker.start()
    headset = AppCameraReceiver(server.address)
    try:
        assert _wait(lambda: server.client_serial == "PA7N10MGH1234567", 5.0)
        headset.send_function("StartReceivePcCamera", CAMERA_JSON)
        assert _wait(lambda: len(headset.frames) >= 15, 20.0), (headset.functions, headset.errors, sender.stats())
        assert headset.errors == []
        # the offer went as a raw JSON object (the app's key search would not find an escaped one)
        offer = json.loads(headset.offer_json)
        assert offer["functionName"] == "WebRtcOffer" and isinstance(offer["value"], dict)
        assert offer["value"]["type"] == "offer" and "m=video" in offer["value"]["sdp"]
        assert "WebRtcIceCandidate" in headset.functions  # ours, trickled after the offer
        st = sender.stats()
        assert st["offers_made"] == 1 and st["answers_received"] == 1 and st["remote_candidates"] >= 1
        assert st["peers_connected"] == 1 and signalling.errors == {}
        got = headset.frames[-5:]
        ids = [read_id(rgb) for rgb in got]
        assert ids == sorted(ids)
        for rgb, k in zip(got, ids, strict=True):
            assert rgb.shape == (240, 320, 3) and mean_abs_error(rgb, pattern(k)) < 10
        assert server.stats().functions.get("WebRtcAnswer") == 1
        headset.send_function("StopReceivePcCamera", '""')
        assert _wait(lambda: sender.num_peers() == 0 and not sender.armed, 10.0)
    finally:
        stop.set()
        worker.join(2.0)
        headset.close()
        sender.stop()
        server.stop()


def test_bad_signalling_values_are_counted_not_raised(loopback_ice):
    from teleopit_teleop.video.sender import VideoConfig, WebRTCVideoSender
    from teleopit_teleop.video.signalling import BridgeVideoSignalling, sdp_candidate_messages

    sender = WebRTCVideoSender(VideoConfig(port=0))
    sender.start()
    try:
        sig = BridgeVideoSignalling(sender, lambda: None)
        sig._on_answer({"type": "answer", "sdp": "v=0"})  # before any offer
        assert sig.errors == {"unexpected_answer": 1}
        sender.arm("test")
        peer_id, offer = sender.create_offer()
        sig._peer_id = peer_id
        sig._on_answer({"type": "offer", "sdp": "v=0"})
        sig._on_answer("not json")
        sig._on_candidate({"candidate": 5})
        sig._on_candidate({"candidate": "candidate:1 1 udp 1 x.local 9 typ host", "sdpMid": "0"})  # mDNS: dropped
        assert sig.errors == {"unexpected_answer": 1, "bad_field": 2, "not_json": 1}
        assert sender.stats()["mdns_candidates_dropped"] == 1
        cands = sdp_candidate_messages(offer["sdp"])
        assert cands and all(c["candidate"].startswith("candidate:") and c["sdpMLineIndex"] == 0 for c in cands)
        assert {c["candidate"].split()[4] for c in cands} == {"127.0.0.1"}
    finally:
        sender.stop()
