"""WebRTC video sender: the neck camera to the headset, signalled over the bridge or over HTTP.

**Bridge signalling, the PC offers** (what the PICO headset app does, ``BotRunner64/pico-bridge``
``Assets/Scripts/PicoBridge/Camera/WebRtcCameraReceiver.cs``; driven by
:class:`~teleopit_teleop.video.signalling.BridgeVideoSignalling`)::

    headset app                                 host
    StartReceivePcCamera {codec: "webrtc", ...} ->  arm(), create_offer()
                      <- WebRtcOffer {"type": "offer", "sdp": ...}   (our candidates in the SDP,
                      <- WebRtcIceCandidate {candidate, sdpMid, sdpMLineIndex} * n    and trickled)
    WebRtcAnswer {"type": "answer", "sdp": ...}   ->  accept_answer()
    WebRtcIceCandidate {...} (trickled)           ->  add_remote_candidate()
    StopReceivePcCamera ""                        ->  disarm(): peers closed

**HTTP signalling, the receiver offers** (kept for browsers; as in aiortc's server examples)::

    headset                                   host (this module)
    StartReceivePcCamera (bridge)   ->        arm()
    POST http://HOST:PORT/offer               answer with our host candidates
      {"type": "offer", "sdp": ...}   <-      {"type": "answer", "sdp": ...}
    ICE / DTLS / SRTP (UDP)         <->       VP8 or H.264 (the offer's preference), newest frame
    StopReceivePcCamera (bridge)    ->        disarm(): peers closed, offers refused (409)

An HTTP offer must carry its ICE candidates (non-trickle; aiortc and browsers after
``icegatheringstate == complete`` do). Both paths share the peers (``max_peers``: a new one replaces
the oldest).

Everything runs on two daemon threads of this process: an asyncio loop (aiortc; encoding happens on
its executor) and a stdlib HTTP server. A failure of a peer (ICE failure, the peer gone: no RTCP for
``peer_timeout_s``, a codec error that ends aiortc's send loop) closes that peer and is counted; an
exception anywhere in the loop is logged and counted; none of it reaches the caller. The runtime
wraps the sender in a non-critical worker that restarts it if its threads die.

Network: no STUN/TURN (``iceServers=[]``), host candidates on ``host`` only (``127.0.0.1`` by
default), remote mDNS candidates dropped (see :mod:`teleopit_teleop.video.ice`).
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import numpy as np

from teleopit_teleop.errors import TeleopitTeleopError
from teleopit_teleop.video.hub import FrameHub
from teleopit_teleop.video.ice import drop_mdns_candidates, restrict_host_addresses

log = logging.getLogger(__name__)

VIDEO_PORT = 63902
"""Default TCP port of the offer/answer endpoint (the bridge's is 63901)."""


@dataclass(frozen=True)
class VideoConfig:
    """Sender settings.

    Attributes:
        host: Address of the HTTP endpoint and of the ICE host candidates (``0.0.0.0``: all interfaces).
        port: HTTP port (0 picks a free one).
        max_fps: At most this many frames a second per peer.
        repeat_after_s: Resend the last frame after this long without a new one.
        max_peers: Peers at once; a new offer beyond it replaces the oldest peer (counted).
        peer_timeout_s: Close a connected peer that sent no RTCP for this long (the peer is gone).
        answer_timeout_s: Longest an offer may take to answer (ICE gathering included).
        max_offer_bytes: Largest accepted request body.
    """

    host: str = "127.0.0.1"
    port: int = VIDEO_PORT
    max_fps: float = 30.0
    repeat_after_s: float = 0.25
    max_peers: int = 1
    peer_timeout_s: float = 5.0
    answer_timeout_s: float = 10.0
    max_offer_bytes: int = 65536

    def __post_init__(self) -> None:
        if not 0 <= self.port < 65536:
            raise ValueError(f"VideoConfig.port: {self.port} is not a TCP port")
        for name in ("max_fps", "repeat_after_s", "peer_timeout_s", "answer_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"VideoConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.max_peers < 1:
            raise ValueError(f"VideoConfig.max_peers must be >= 1, got {self.max_peers}")


class OfferError(TeleopitTeleopError, ValueError):
    """A rejected offer request; ``status`` is the HTTP status returned."""

    def __init__(self, status: int, reason: str, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.reason = reason


def parse_description(value: Any, kind: str) -> str:
    """The SDP of a session description ``{"type": kind, "sdp": "v=0..."}`` (a JSON object or its text).

    Raises:
        OfferError: (400) naming the bad field.
    """
    if isinstance(value, (str, bytes)):
        try:
            value = json.loads(value)
        except ValueError as exc:
            raise OfferError(400, "not_json", f"{kind} is not JSON: {exc}") from None
    if not isinstance(value, dict):
        raise OfferError(400, "bad_field", f"{kind} must be a JSON object, got {type(value).__name__}")
    if value.get("type") != kind:
        raise OfferError(400, "bad_field", f"{kind} field 'type' must be {kind!r}, got {value.get('type')!r}")
    sdp = value.get("sdp")
    if not isinstance(sdp, str) or not sdp.startswith("v=0"):
        shown = sdp[:40] if isinstance(sdp, str) else sdp
        raise OfferError(400, "bad_field", f"{kind} field 'sdp' must be an SDP string starting with 'v=0', got {shown!r}")
    return sdp


def parse_offer(body: bytes) -> str:
    """The SDP of an offer request body ``{"type": "offer", "sdp": "..."}``; :class:`OfferError` naming the bad field."""
    try:
        data = json.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise OfferError(400, "not_json", f"offer body is not UTF-8 JSON: {exc}") from None
    if not isinstance(data, dict):
        raise OfferError(400, "bad_field", f"offer body must be a JSON object, got {type(data).__name__}")
    if data.get("type") != "offer":
        raise OfferError(400, "bad_field", f"offer field 'type' must be 'offer', got {data.get('type')!r}")
    sdp = data.get("sdp")
    if not isinstance(sdp, str) or not sdp.startswith("v=0"):
        shown = sdp[:40] if isinstance(sdp, str) else sdp
        raise OfferError(400, "bad_field", f"offer field 'sdp' must be an SDP string starting with 'v=0', got {shown!r}")
    if "m=video" not in sdp:
        raise OfferError(400, "no_video", "offer field 'sdp' has no 'm=video' section: nothing to send the camera on")
    return sdp


@dataclass
class _Peer:
    id: int
    pc: Any
    track: Any
    sender: Any = None
    connected_at: float | None = None
    last_rtcp_at: float | None = None
    last_rtcp_stamp: Any = None
    closing: bool = False


@dataclass
class VideoStats:
    """Counters (a copy comes from :meth:`WebRTCVideoSender.stats`)."""

    offers: int = 0
    answers: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    mdns_candidates_dropped: int = 0
    peers_connected: int = 0
    peers_closed: dict[str, int] = field(default_factory=dict)
    sender_errors: int = 0
    loop_errors: int = 0
    frames_new: int = 0
    frames_repeated: int = 0
    offers_made: int = 0
    answers_received: int = 0
    remote_candidates: int = 0


class WebRTCVideoSender:
    """Sends the newest offered frame to WebRTC peers (see the module docstring).

    Args:
        config: Settings.
        on_event: Called with ``(kind, detail)`` for peer and arming changes (the runtime's ``/events``).
    """

    def __init__(self, config: VideoConfig | None = None, on_event: Callable[[str, str], None] | None = None) -> None:
        import aiortc  # noqa: F401 - fail here, clearly, when the optional dependency is missing

        self.config = config or VideoConfig()
        self.hub = FrameHub()
        self._on_event = on_event
        self._stats = VideoStats()
        self._lock = threading.Lock()
        self._armed = False
        self._peers: dict[int, _Peer] = {}
        self._next_id = 1
        self._loop: asyncio.AbstractEventLoop | None = None
        self._loop_thread: threading.Thread | None = None
        self._http: ThreadingHTTPServer | None = None
        self._http_thread: threading.Thread | None = None
        self._address: tuple[str, int] | None = None
        self._tasks: set[asyncio.Future] = set()

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> tuple[str, int]:
        """Start the loop and bind the endpoint; returns its ``(host, port)``. ``OSError`` if the port is taken."""
        if self.running:
            return self.address
        restrict_host_addresses(self.config.host)
        self._peers.clear()  # left over only if the previous loop died
        loop = asyncio.new_event_loop()
        loop.set_exception_handler(self._loop_exception)
        ready = threading.Event()

        def run_loop() -> None:
            asyncio.set_event_loop(loop)
            loop.call_soon(ready.set)
            watchdog = loop.create_task(self._watchdog())
            try:
                loop.run_forever()
                watchdog.cancel()
                pending = [t for t in asyncio.all_tasks(loop) if not t.done()]
                for task in pending:
                    task.cancel()
                loop.run_until_complete(asyncio.gather(*pending, return_exceptions=True))
            finally:
                loop.close()

        self._loop = loop
        self._loop_thread = threading.Thread(target=run_loop, name="video-webrtc-loop", daemon=True)
        self._loop_thread.start()
        ready.wait(5.0)
        try:
            self._http = ThreadingHTTPServer((self.config.host, self.config.port), _handler(self))
        except OSError:
            loop.call_soon_threadsafe(loop.stop)
            self._loop_thread.join(2.0)
            raise
        self._http.daemon_threads = True
        host, port = self._http.server_address[:2]
        self._address = (str(host), int(port))
        self._http_thread = threading.Thread(target=self._http.serve_forever, kwargs={"poll_interval": 0.2},
                                             name="video-webrtc-http", daemon=True)  # fmt: skip
        self._http_thread.start()
        return self._address

    def stop(self, timeout_s: float = 3.0) -> None:
        """Close every peer, the endpoint and the loop (idempotent; ``armed`` is kept for a restart)."""
        if self._http is not None:
            self._http.shutdown()
            self._http.server_close()
            self._http = None
        loop = self._loop
        if loop is not None and self._loop_thread is not None and self._loop_thread.is_alive():
            try:
                asyncio.run_coroutine_threadsafe(self._close_all("stopped"), loop).result(timeout_s)
            except Exception as exc:  # noqa: BLE001 - stopping must finish
                log.warning("video: closing peers on stop failed: %r", exc)
            loop.call_soon_threadsafe(loop.stop)
            self._loop_thread.join(timeout_s)
        self._loop = None

    @property
    def running(self) -> bool:
        """Both threads are up."""
        return (self._loop_thread is not None and self._loop_thread.is_alive()
                and self._http_thread is not None and self._http_thread.is_alive())  # fmt: skip

    @property
    def address(self) -> tuple[str, int]:
        if self._address is None:
            raise RuntimeError("WebRTCVideoSender.address: not started")
        return self._address

    @property
    def url(self) -> str:
        host, port = self.address
        return f"http://{host}:{port}/offer"

    # ------------------------------------------------------------------ control (any thread)
    @property
    def armed(self) -> bool:
        return self._armed

    def arm(self, why: str = "") -> None:
        """Accept offers (the headset sent ``StartReceivePcCamera``)."""
        with self._lock:
            was, self._armed = self._armed, True
        if not was:
            self._event("video_armed", why)

    def disarm(self, why: str = "") -> None:
        """Close all peers and refuse offers (``StopReceivePcCamera``)."""
        with self._lock:
            was, self._armed = self._armed, False
        loop = self._loop
        if loop is not None and self.running:
            asyncio.run_coroutine_threadsafe(self._close_all("disarmed"), loop)
        if was:
            self._event("video_disarmed", why)

    def offer_frame(self, frame: bytes | np.ndarray, stamp_ns: int | None = None) -> None:
        """Hand the newest camera frame over (JPEG bytes or RGB uint8); never blocks, never raises for bad data."""
        self.hub.offer(frame, stamp_ns)

    def num_peers(self) -> int:
        return len(self._peers)

    def peer_tracks(self) -> list:
        return [p.track for p in list(self._peers.values())]

    def stats(self) -> dict:
        """Counters, frame counts and the hub's offered / overwritten / bad frames."""
        with self._lock:
            s = self._stats
            out = {"offers": s.offers, "answers": s.answers, "rejected": dict(s.rejected),
                   "mdns_candidates_dropped": s.mdns_candidates_dropped, "peers_connected": s.peers_connected,
                   "peers_closed": dict(s.peers_closed), "sender_errors": s.sender_errors, "loop_errors": s.loop_errors,
                   "offers_made": s.offers_made, "answers_received": s.answers_received,
                   "remote_candidates": s.remote_candidates}  # fmt: skip
            new, rep = s.frames_new, s.frames_repeated
        for p in list(self._peers.values()):
            new += p.track.frames_new
            rep += p.track.frames_repeated
        out.update(url=self.url if self._address else None, frames_new=new, frames_repeated=rep, peers=len(self._peers), armed=self._armed,
                   frames_offered=self.hub.offered, frames_overwritten=self.hub.overwritten, bad_frames=self.hub.bad_frames)  # fmt: skip
        return out

    # ------------------------------------------------------------------ internals
    def _event(self, kind: str, detail: str = "") -> None:
        log.info("video: %s %s", kind, detail)
        if self._on_event is not None:
            try:
                self._on_event(kind, detail)
            except Exception:
                log.exception("video event callback failed")

    def _spawn(self, coro) -> None:
        """Run ``coro`` on the loop as a task that is kept referenced until it is done."""
        task = asyncio.ensure_future(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def _count(self, table: str, key: str) -> None:
        with self._lock:
            d = getattr(self._stats, table)
            d[key] = d.get(key, 0) + 1

    def _loop_exception(self, loop: asyncio.AbstractEventLoop, context: dict) -> None:
        with self._lock:
            self._stats.loop_errors += 1
        log.warning("video: asyncio error: %s %r", context.get("message"), context.get("exception"))

    def handle_offer(self, body: bytes) -> dict:
        """Answer one offer request body (called on an HTTP thread); :class:`OfferError` when refused."""
        with self._lock:
            self._stats.offers += 1
        try:
            sdp = parse_offer(body)
            if not self._armed:
                raise OfferError(409, "not_armed", "video is not started: the headset sends StartReceivePcCamera first "
                                 "(or run with --video webrtc on a replay)")  # fmt: skip
            loop = self._loop
            if loop is None or not self.running:
                raise OfferError(503, "stopped", "video sender is not running")
            fut = asyncio.run_coroutine_threadsafe(self._answer(sdp), loop)
            try:
                answer = fut.result(self.config.answer_timeout_s)
            except TimeoutError:
                fut.cancel()
                raise OfferError(504, "timeout", f"no answer within {self.config.answer_timeout_s} s") from None
            except OfferError:
                raise
            except Exception as exc:  # noqa: BLE001 - aiortc rejects bad SDP with several types
                raise OfferError(400, "negotiation_failed", f"offer rejected by WebRTC: {type(exc).__name__}: {exc}") from None
        except OfferError as exc:
            self._count("rejected", exc.reason)
            self._event("video_offer_rejected", f"{exc.reason}: {exc}")
            raise
        with self._lock:
            self._stats.answers += 1
        return answer

    # ------------------------------------------------------------------ the PC offers (bridge signalling)
    def create_offer(self) -> tuple[int, dict]:
        """A new peer offering the camera (video ``sendonly``), for the headset app to answer.

        Returns:
            ``(peer_id, {"type": "offer", "sdp": ...})``; the SDP carries our host candidates.

        Raises:
            OfferError: Not armed, not running, or no offer within ``answer_timeout_s``.
        """
        with self._lock:
            self._stats.offers_made += 1
        if not self._armed:
            raise OfferError(409, "not_armed", "video is not started: the headset sends StartReceivePcCamera first")
        loop = self._loop
        if loop is None or not self.running:
            raise OfferError(503, "stopped", "video sender is not running")
        fut = asyncio.run_coroutine_threadsafe(self._offer(), loop)
        try:
            return fut.result(self.config.answer_timeout_s)
        except TimeoutError:
            fut.cancel()
            raise OfferError(504, "timeout", f"no offer within {self.config.answer_timeout_s} s") from None

    def accept_answer(self, peer_id: int, value: Any) -> None:
        """Apply the headset's ``WebRtcAnswer`` value ``{"type": "answer", "sdp": ...}`` (does not block).

        Raises:
            OfferError: A malformed value (naming the field), or no such peer.
        """
        sdp = parse_description(value, "answer")
        peer = self._peers.get(peer_id)
        loop = self._loop
        if peer is None or loop is None:
            raise OfferError(409, "no_peer", f"WebRtcAnswer for peer {peer_id}, which is not open")
        self._submit(self._accept(peer, sdp))

    def add_remote_candidate(self, peer_id: int, value: Any) -> bool:
        """Add a trickled ``WebRtcIceCandidate`` ``{"candidate", "sdpMid", "sdpMLineIndex"}`` (does not block).

        Returns:
            False when it was dropped (end of candidates, an mDNS ``.local`` address, no such peer).

        Raises:
            OfferError: A malformed value, naming the field.
        """
        from aiortc.sdp import candidate_from_sdp

        if not isinstance(value, dict):
            raise OfferError(400, "bad_field", f"ICE candidate must be a JSON object, got {type(value).__name__}")
        text = value.get("candidate")
        if not isinstance(text, str):
            raise OfferError(400, "bad_field", f"ICE candidate field 'candidate' must be a string, got {text!r}")
        mid, index = value.get("sdpMid"), value.get("sdpMLineIndex")
        if mid is not None and not isinstance(mid, str):
            raise OfferError(400, "bad_field", f"ICE candidate field 'sdpMid' must be a string, got {mid!r}")
        if index is not None and (isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < 64):
            raise OfferError(400, "bad_field", f"ICE candidate field 'sdpMLineIndex' must be a small integer, got {index!r}")
        if not text.strip():
            return False  # end of candidates
        try:
            cand = candidate_from_sdp(text.strip().removeprefix("a=").removeprefix("candidate:"))
        except (ValueError, IndexError) as exc:
            raise OfferError(400, "bad_field", f"ICE candidate field 'candidate' does not parse: {text[:80]!r} ({exc})") from None
        if cand.ip.lower().endswith(".local"):
            with self._lock:
                self._stats.mdns_candidates_dropped += 1
            return False
        cand.sdpMid, cand.sdpMLineIndex = mid, index if index is not None else (0 if mid is None else None)
        peer = self._peers.get(peer_id)
        if peer is None or self._loop is None:
            return False
        self._submit(peer.pc.addIceCandidate(cand))
        with self._lock:
            self._stats.remote_candidates += 1
        return True

    def _submit(self, coro) -> None:
        """Run ``coro`` on the loop; an exception is logged and counted, never raised here."""
        assert self._loop is not None
        fut = asyncio.run_coroutine_threadsafe(coro, self._loop)

        def done(f) -> None:
            if not f.cancelled() and f.exception() is not None:
                with self._lock:
                    self._stats.loop_errors += 1
                log.warning("video: signalling step failed: %r", f.exception())

        fut.add_done_callback(done)

    async def _offer(self) -> tuple[int, dict]:
        peer = await self._new_peer()
        try:
            peer.sender = peer.pc.addTransceiver(peer.track, direction="sendonly").sender
            await peer.pc.setLocalDescription(await peer.pc.createOffer())
        except BaseException:
            await self._close(peer, "negotiation_failed")
            raise
        desc = peer.pc.localDescription
        return peer.id, {"type": desc.type, "sdp": desc.sdp}

    async def _accept(self, peer: _Peer, answer_sdp: str) -> None:
        from aiortc import RTCSessionDescription

        answer_sdp, dropped = drop_mdns_candidates(answer_sdp)
        if dropped:
            with self._lock:
                self._stats.mdns_candidates_dropped += dropped
        try:
            await peer.pc.setRemoteDescription(RTCSessionDescription(sdp=answer_sdp, type="answer"))
        except Exception:
            await self._close(peer, "negotiation_failed")
            raise
        with self._lock:
            self._stats.answers_received += 1

    async def _answer(self, offer_sdp: str) -> dict:
        from aiortc import RTCSessionDescription

        offer_sdp, dropped = drop_mdns_candidates(offer_sdp)
        if dropped:
            with self._lock:
                self._stats.mdns_candidates_dropped += dropped
        peer = await self._new_peer()
        pc = peer.pc
        try:
            await pc.setRemoteDescription(RTCSessionDescription(sdp=offer_sdp, type="offer"))
            if not any(t.kind == "video" and t.direction in ("recvonly", "sendrecv") for t in pc.getTransceivers()):
                raise OfferError(400, "no_video", "offer field 'sdp': its video section does not receive (direction "
                                 "must be recvonly or sendrecv)")  # fmt: skip
            peer.sender = pc.addTrack(peer.track)
            await pc.setLocalDescription(await pc.createAnswer())
        except BaseException:
            await self._close(peer, "negotiation_failed")
            raise
        desc = pc.localDescription
        return {"type": desc.type, "sdp": desc.sdp}

    async def _new_peer(self) -> _Peer:
        """A peer connection with the camera track and its state handlers (the oldest peer closed if full)."""
        from aiortc import RTCConfiguration, RTCPeerConnection

        from teleopit_teleop.video.track import LatestFrameTrack

        while len(self._peers) >= self.config.max_peers:
            oldest = min(self._peers.values(), key=lambda p: p.id)
            await self._close(oldest, "replaced")
        pc = RTCPeerConnection(RTCConfiguration(iceServers=[]))
        track = LatestFrameTrack(self.hub, self.config.max_fps, self.config.repeat_after_s)
        peer = _Peer(self._next_id, pc, track)
        self._next_id += 1
        self._peers[peer.id] = peer

        @pc.on("connectionstatechange")
        async def on_state() -> None:
            state = pc.connectionState
            if state == "connected" and peer.connected_at is None:
                peer.connected_at = time.monotonic()
                with self._lock:
                    self._stats.peers_connected += 1
                self._event("video_peer_connected", f"peer {peer.id}")
            elif state in ("failed", "closed") and not peer.closing:
                await self._close(peer, "ice_failed" if state == "failed" else "closed_by_peer")

        @track.on("ended")
        def on_ended() -> None:
            if peer.closing:
                return
            # aiortc's send loop ended the track. With the transport still up that was an exception in
            # the encoder or packetiser (aiortc logs its traceback); else the peer closed the transport.
            transport = getattr(peer.sender, "transport", None)
            if getattr(transport, "state", None) == "connected":
                with self._lock:
                    self._stats.sender_errors += 1
                self._spawn(self._close(peer, "sender_error"))
            else:
                self._spawn(self._close(peer, "closed_by_peer"))

        return peer

    async def _close(self, peer: _Peer, reason: str) -> None:
        if peer.closing:
            return
        peer.closing = True
        self._peers.pop(peer.id, None)
        with self._lock:
            self._stats.frames_new += peer.track.frames_new
            self._stats.frames_repeated += peer.track.frames_repeated
        self._count("peers_closed", reason)
        if reason != "negotiation_failed":
            self._event("video_peer_closed", f"peer {peer.id}: {reason}")
        try:
            peer.track.stop()
            await asyncio.wait_for(peer.pc.close(), 3.0)
        except Exception as exc:  # noqa: BLE001 - a peer that will not close is dropped anyway
            log.warning("video: closing peer %d: %r", peer.id, exc)

    async def _close_all(self, reason: str) -> None:
        for peer in list(self._peers.values()):
            await self._close(peer, reason)

    async def _watchdog(self) -> None:
        """Close connected peers that stopped sending RTCP (gone without a goodbye)."""
        while True:
            await asyncio.sleep(0.5)
            now = time.monotonic()
            for peer in list(self._peers.values()):
                if peer.connected_at is None or peer.closing or peer.sender is None:
                    continue
                try:
                    report = await peer.sender.getStats()
                except Exception as exc:  # noqa: BLE001 - a closing sender
                    log.debug("video: stats of peer %d: %r", peer.id, exc)
                    continue
                for st in report.values():
                    if getattr(st, "type", "") == "remote-inbound-rtp" and st.timestamp != peer.last_rtcp_stamp:
                        peer.last_rtcp_stamp = st.timestamp
                        peer.last_rtcp_at = now
                last = peer.last_rtcp_at or peer.connected_at
                if now - last > self.config.peer_timeout_s:
                    await self._close(peer, "peer_timeout")


def _handler(sender: WebRTCVideoSender) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "teleopit-video"

        def _reply(self, status: int, body: dict) -> None:
            data = json.dumps(body).encode("utf-8")
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.send_header("Access-Control-Allow-Origin", "*")
            self.end_headers()
            self.wfile.write(data)

        def do_OPTIONS(self) -> None:
            self.send_response(204)
            self.send_header("Access-Control-Allow-Origin", "*")
            self.send_header("Access-Control-Allow-Methods", "POST, GET, OPTIONS")
            self.send_header("Access-Control-Allow-Headers", "Content-Type")
            self.send_header("Content-Length", "0")
            self.end_headers()

        def do_GET(self) -> None:
            if self.path == "/stats":
                self._reply(200, sender.stats())
            else:
                self._reply(404, {"error": f"no such path {self.path!r}; POST /offer or GET /stats"})

        def do_POST(self) -> None:
            if self.path != "/offer":
                self._reply(404, {"error": f"no such path {self.path!r}; POST /offer"})
                return
            try:
                length = int(self.headers.get("Content-Length", ""))
            except ValueError:
                self._reply(411, {"error": "offer request needs a Content-Length header"})
                return
            if not 0 < length <= sender.config.max_offer_bytes:
                sender._count("rejected", "too_large")
                self._reply(413, {"error": f"offer body of {length} bytes; at most {sender.config.max_offer_bytes}"})
                return
            body = self.rfile.read(length)
            try:
                self._reply(200, sender.handle_offer(body))
            except OfferError as exc:
                self._reply(exc.status, {"error": str(exc), "reason": exc.reason})

        def log_message(self, format: str, *args: Any) -> None:
            log.debug("video http: " + format, *args)

    return Handler
