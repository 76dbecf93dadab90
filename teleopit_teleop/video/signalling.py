"""WebRTC signalling over the bridge, as the PICO headset app expects it: the PC offers.

The app (``BotRunner64/pico-bridge``, ``Assets/Scripts/PicoBridge/Camera/WebRtcCameraReceiver.cs``)
sends ``StartReceivePcCamera`` with ``{"codec": "webrtc", "source": ..., "width", "height", "fps",
"bitrate"}`` and waits for a ``WebRtcOffer`` function from the PC. It reads the offer's ``sdp`` and
``type`` by searching the function JSON for the keys, so the value must be a raw JSON object
(``{"functionName": "WebRtcOffer", "value": {"type": "offer", "sdp": "..."}}``), never a string.
It answers with ``WebRtcAnswer`` ``{"type": "answer", "sdp": ...}`` and trickles its candidates as
``WebRtcIceCandidate`` ``{"candidate": "candidate:...", "sdpMid": "0", "sdpMLineIndex": 0}``;
``PicoBridgeManager.cs`` hands only ``WebRtcOffer`` and ``WebRtcIceCandidate`` from the PC to it.

:class:`BridgeVideoSignalling` does the PC's part: polled by the runtime's ``video`` worker (after
:class:`~teleopit_teleop.video.control.BridgeCameraControl` armed the sender), on each new
``StartReceivePcCamera`` it makes an offer (:meth:`WebRTCVideoSender.create_offer`), sends it, then
sends each of the offer's candidates as a ``WebRtcIceCandidate`` too (aiortc puts them all in the
SDP; trickling them as well costs nothing and is what the app's peer expects from a browser-like
PC). The headset's answer and candidates arrive through the bridge server's function handlers.
Malformed signalling is counted and logged, never raised into the bridge.
"""

from __future__ import annotations

import logging
import re
import threading
from collections.abc import Callable
from typing import Any

from teleopit_teleop.bridge.functions import START_CAMERA
from teleopit_teleop.video.sender import OfferError, WebRTCVideoSender

log = logging.getLogger(__name__)

WEBRTC_OFFER = "WebRtcOffer"
WEBRTC_ANSWER = "WebRtcAnswer"
WEBRTC_ICE = "WebRtcIceCandidate"


def sdp_candidate_messages(sdp: str) -> list[dict[str, Any]]:
    """The ``a=candidate`` lines of an SDP as ``WebRtcIceCandidate`` values, with their section's mid/index."""
    out: list[dict[str, Any]] = []
    index, mid = -1, None
    for line in re.split(r"\r?\n", sdp):
        if line.startswith("m="):
            index, mid = index + 1, None
        elif line.startswith("a=mid:"):
            mid = line[len("a=mid:") :].strip()
        elif line.startswith("a=candidate:") and index >= 0:
            out.append({"candidate": line[len("a=") :].strip(), "sdpMid": mid, "sdpMLineIndex": index})
    return out


class BridgeVideoSignalling:
    """The PC side of the app's signalling over a bridge server.

    Args:
        sender: The video sender (its HTTP endpoint keeps working beside this, for browsers).
        server: Returns the current bridge server, or ``None`` (replays make theirs on start).
    """

    def __init__(self, sender: WebRTCVideoSender, server: Callable[[], Any]) -> None:
        self.sender = sender
        self._server = server
        self._attached: Any = None
        self._starts_seen = 0
        self._peer_id: int | None = None
        self._lock = threading.Lock()
        self.offers_sent = 0
        self.errors: dict[str, int] = {}

    def _error(self, reason: str, detail: str) -> None:
        with self._lock:
            self.errors[reason] = self.errors.get(reason, 0) + 1
        log.warning("video signalling: %s: %s", reason, detail)

    def _attach(self, server: Any) -> None:
        server.on_function(WEBRTC_ANSWER, self._on_answer)
        server.on_function(WEBRTC_ICE, self._on_candidate)
        self._attached, self._starts_seen, self._peer_id = server, 0, None

    def poll(self) -> None:
        """Attach to a new server; make and send an offer after each new ``StartReceivePcCamera``."""
        server = self._server()
        if server is None:
            return
        if server is not self._attached:
            self._attach(server)
        starts = server.stats().functions.get(START_CAMERA, 0)
        if starts <= self._starts_seen:
            return
        self._starts_seen = starts
        if not server.camera_requested or not self.sender.armed:
            return
        self.offer(server)

    def offer(self, server: Any) -> bool:
        """Make an offer and send it (and its candidates) to the operator's headset."""
        try:
            peer_id, offer = self.sender.create_offer()
        except OfferError as exc:
            self._error(exc.reason, str(exc))
            return False
        with self._lock:
            self._peer_id = peer_id
        if not server.send_function(WEBRTC_OFFER, offer, value_as_string=False):
            self._error("send_failed", "the headset went away before the offer was sent")
            return False
        for cand in sdp_candidate_messages(offer["sdp"]):
            server.send_function(WEBRTC_ICE, cand, value_as_string=False)
        self.offers_sent += 1
        return True

    def _on_answer(self, value: Any) -> None:
        with self._lock:
            peer_id = self._peer_id
        if peer_id is None:
            self._error("unexpected_answer", "WebRtcAnswer without an offer")
            return
        try:
            self.sender.accept_answer(peer_id, value)
        except OfferError as exc:
            self._error(exc.reason, str(exc))

    def _on_candidate(self, value: Any) -> None:
        with self._lock:
            peer_id = self._peer_id
        if peer_id is None:
            return
        try:
            self.sender.add_remote_candidate(peer_id, value)
        except OfferError as exc:
            self._error(exc.reason, str(exc))
