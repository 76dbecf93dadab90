"""Latest-only hand-off of camera frames to the video sender (no aiortc needed here).

:class:`FrameHub` is the hand-off point between the camera path (any thread) and the sender's
asyncio loop: it keeps only the newest frame (JPEG bytes as the camera process makes them, or an
RGB ``uint8`` array), so a new frame replaces an unread one (counted as ``overwritten``); JPEG is
decoded lazily, once per frame, only when a track wants it.
"""

from __future__ import annotations

import io
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from teleopit_teleop.errors import TeleopitTeleopError


class FrameError(TeleopitTeleopError, ValueError):
    """A frame that cannot be sent (not JPEG, wrong shape or dtype)."""


def decode_frame(item: bytes | np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` uint8 RGB from JPEG bytes or an RGB array; :class:`FrameError` otherwise."""
    if isinstance(item, np.ndarray):
        if item.ndim != 3 or item.shape[2] != 3 or item.dtype != np.uint8:
            raise FrameError(f"frame array must be (H, W, 3) uint8, got {item.shape} {item.dtype}")
        rgb = item
    else:
        from PIL import Image

        try:
            with Image.open(io.BytesIO(item)) as img:
                rgb = np.asarray(img.convert("RGB"))
        except Exception as exc:  # noqa: BLE001 - Pillow raises several types for bad data
            raise FrameError(f"frame is not a decodable image ({len(item)} bytes): {exc}") from None
    h, w = rgb.shape[:2]
    if h < 16 or w < 16 or h % 2 or w % 2:
        raise FrameError(f"frame size {w}x{h}: width and height must be even and >= 16 (yuv420p)")
    return np.ascontiguousarray(rgb)


@dataclass(frozen=True)
class HubFrame:
    """One offered frame.

    Attributes:
        item: JPEG bytes or an RGB array, as offered.
        seq: 1 for the first frame offered to the hub.
        handed_ns: ``time.monotonic_ns()`` when it was offered.
        stamp_ns: The source stamp given with it (the camera's), else ``handed_ns``.
    """

    item: bytes | np.ndarray
    seq: int
    handed_ns: int
    stamp_ns: int


class FrameHub:
    """Thread-safe latest-only frame slot shared by the tracks of all peers."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._frame: HubFrame | None = None
        self._taken_seq = 0
        self._decoded: tuple[int, np.ndarray] | None = None
        self._listeners: list[Callable[[], None]] = []
        self.offered = 0
        self.overwritten = 0
        self.bad_frames = 0

    def offer(self, item: bytes | np.ndarray, stamp_ns: int | None = None) -> None:
        """Make ``item`` the newest frame (never blocks on the sender; safe from any thread)."""
        if not isinstance(item, (bytes, bytearray, memoryview, np.ndarray)):
            raise TypeError(f"FrameHub.offer: frame must be JPEG bytes or an RGB array, got {type(item).__name__}")
        now = time.monotonic_ns()
        with self._lock:
            if self._frame is not None and self._frame.seq > self._taken_seq and self._listeners:
                self.overwritten += 1
            self.offered += 1
            data = bytes(item) if isinstance(item, (bytearray, memoryview)) else item
            self._frame = HubFrame(data, self.offered, now, now if stamp_ns is None else int(stamp_ns))
            listeners = list(self._listeners)
        for wake in listeners:
            try:
                wake()
            except RuntimeError:  # the listener's loop is closed; it unsubscribes itself
                pass

    def latest(self) -> HubFrame | None:
        return self._frame

    def mark_taken(self, seq: int) -> None:
        with self._lock:
            self._taken_seq = max(self._taken_seq, seq)

    def rgb(self, frame: HubFrame) -> np.ndarray:
        """The frame decoded (cached per frame); :class:`FrameError` for a bad one (counted)."""
        cached = self._decoded
        if cached is not None and cached[0] == frame.seq:
            return cached[1]
        try:
            rgb = decode_frame(frame.item)
        except FrameError:
            with self._lock:
                self.bad_frames += 1
            raise
        self._decoded = (frame.seq, rgb)
        return rgb

    def subscribe(self, wake: Callable[[], None]) -> None:
        with self._lock:
            self._listeners.append(wake)

    def unsubscribe(self, wake: Callable[[], None]) -> None:
        with self._lock:
            if wake in self._listeners:
                self._listeners.remove(wake)
