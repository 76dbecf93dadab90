"""A reference receiver: what a headset app does to get the camera (aiortc on both ends in tests).

1. Create a peer connection without ICE servers and one ``recvonly`` video transceiver.
2. Create the offer and wait for ICE gathering to complete (aiortc does this inside
   ``setLocalDescription``), so the offer carries its candidates.
3. ``POST`` ``{"type": "offer", "sdp": ...}`` to the host's ``/offer`` and apply the answer.
4. Read frames from the remote track.

``python -m teleopit_teleop.video.client http://127.0.0.1:63902/offer --seconds 5 --save frame.png``
receives for a while, prints the frame count and rate, and saves the last frame.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import time
import urllib.error
import urllib.request
from collections.abc import Callable

import numpy as np

from teleopit_teleop.errors import TeleopitTeleopError
from teleopit_teleop.video.ice import restrict_host_addresses


class SignallingError(TeleopitTeleopError, RuntimeError):
    """The host refused the offer (the message carries its HTTP status and reason)."""


def post_offer(url: str, offer: dict, timeout_s: float = 15.0) -> dict:
    """POST an offer, return the answer (blocking)."""
    req = urllib.request.Request(url, json.dumps(offer).encode("utf-8"), {"Content-Type": "application/json"}, method="POST")
    try:
        with urllib.request.urlopen(req, timeout=timeout_s) as resp:
            return json.loads(resp.read().decode("utf-8"))
    except urllib.error.HTTPError as exc:
        body = exc.read().decode("utf-8", errors="replace")
        raise SignallingError(f"{url}: HTTP {exc.code}: {body}") from None


class VideoReceiver:
    """One receiving peer connection.

    Args:
        url: The host's ``/offer`` endpoint.
        on_frame: Called with ``(rgb (H, W, 3) uint8, monotonic_ns when decoded)`` per frame.
    """

    def __init__(self, url: str, on_frame: Callable[[np.ndarray, int], None] | None = None) -> None:
        self.url = url
        self.on_frame = on_frame
        self.pc = None
        self.offer_sdp = ""
        self.answer_sdp = ""
        self.frames = 0
        self.last: np.ndarray | None = None
        self._task: asyncio.Task | None = None
        self.error: BaseException | None = None

    async def connect(self) -> None:
        from aiortc import RTCConfiguration, RTCPeerConnection, RTCSessionDescription

        self.pc = pc = RTCPeerConnection(RTCConfiguration(iceServers=[]))
        pc.addTransceiver("video", direction="recvonly")

        @pc.on("track")
        def on_track(track) -> None:
            self._task = asyncio.ensure_future(self._read(track))

        await pc.setLocalDescription(await pc.createOffer())
        self.offer_sdp = pc.localDescription.sdp
        answer = await asyncio.get_running_loop().run_in_executor(None, post_offer, self.url,
                                                                  {"type": "offer", "sdp": self.offer_sdp})  # fmt: skip
        self.answer_sdp = answer["sdp"]
        await pc.setRemoteDescription(RTCSessionDescription(sdp=answer["sdp"], type=answer["type"]))

    async def _read(self, track) -> None:
        from aiortc.mediastreams import MediaStreamError

        try:
            while True:
                frame = await track.recv()
                rgb = frame.to_ndarray(format="rgb24")
                t = time.monotonic_ns()
                self.frames += 1
                self.last = rgb
                if self.on_frame is not None:
                    self.on_frame(rgb, t)
        except MediaStreamError:
            pass
        except Exception as exc:  # noqa: BLE001 - kept for the caller
            self.error = exc

    async def wait_frames(self, n: int, timeout_s: float) -> bool:
        """Wait until ``n`` frames arrived in total; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while self.frames < n:
            if time.monotonic() > deadline:
                return False
            await asyncio.sleep(0.01)
        return True

    async def close(self) -> None:
        if self.pc is not None:
            await self.pc.close()
        if self._task is not None:
            self._task.cancel()


async def _main(url: str, seconds: float, save: str | None) -> int:
    rx = VideoReceiver(url)
    await rx.connect()
    t0 = time.monotonic()
    await asyncio.sleep(seconds)
    n, dt = rx.frames, time.monotonic() - t0
    await rx.close()
    print(
        f"video client: {n} frames in {dt:.1f} s ({n / dt:.1f} fps)"
        + (f", last {rx.last.shape[1]}x{rx.last.shape[0]}" if rx.last is not None else "")
    )
    if save and rx.last is not None:
        from PIL import Image

        Image.fromarray(rx.last).save(save)
        print(f"video client: last frame saved to {save}")
    return 0 if n else 1


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m teleopit_teleop.video.client", description="Receive the host's WebRTC camera.")
    p.add_argument("url", nargs="?", default="http://127.0.0.1:63902/offer", help="the host's /offer endpoint")
    p.add_argument("--seconds", type=float, default=5.0, help="receive for this long")
    p.add_argument("--save", default=None, help="save the last frame (PNG) here")
    args = p.parse_args(argv)
    from urllib.parse import urlparse

    restrict_host_addresses(urlparse(args.url).hostname or "127.0.0.1")
    try:
        return asyncio.run(_main(args.url, args.seconds, args.save))
    except (SignallingError, OSError) as exc:
        print(f"video client: {exc}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
