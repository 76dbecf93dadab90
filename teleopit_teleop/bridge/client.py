"""A headset stand-in: plays tracking messages to a bridge server over TCP.

It behaves as the headset app does: ``CONNECT`` (``"SN|..."``), ``SEND_VERSION``,
``Tracking`` functions at the recording's rate (72 Hz for the builtin session) stamped, like the
app, with its own uptime clock (ns since the client was made, not Unix time), and a
``CLIENT_HEARTBEAT`` every second, while counting what the host sends back.
Used by ``teleopit xr-send``, the ``replay:*`` sources and the tests.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace
from typing import Self

from teleopit_teleop.bridge import functions as fn
from teleopit_teleop.bridge.protocol import HEAD_TO_HEADSET, HEAD_TO_HOST, Command, Frame, FrameDecoder, pack
from teleopit_teleop.bridge.tracking import UnityTracking, encode_tracking


@dataclass(frozen=True)
class ClientConfig:
    """Headset stand-in settings.

    Attributes:
        host: Bridge host (loopback by default).
        port: Bridge TCP port.
        serial: Serial number sent in ``CONNECT``.
        version: Version string sent in ``SEND_VERSION``.
        heartbeat_period_s: Seconds between heartbeats.
        connect_timeout_s: TCP connect timeout.
        token: Shared token appended to ``CONNECT`` as ``token=<TOKEN>`` (a bridge with a token needs it).
    """

    host: str = "127.0.0.1"
    port: int = 63901
    serial: str = "TELEOPIT-XR-SEND"
    version: str = "teleopit-xr-send/1"
    heartbeat_period_s: float = 1.0
    connect_timeout_s: float = 5.0
    token: str | None = None

    def __post_init__(self) -> None:
        if self.heartbeat_period_s <= 0:
            raise ValueError("ClientConfig.heartbeat_period_s must be > 0")
        if "|" in self.serial:
            raise ValueError("ClientConfig.serial must not contain '|'")
        if self.token is not None and (not self.token or "|" in self.token):
            raise ValueError("ClientConfig.token must be non-empty and must not contain '|'")


@dataclass
class ClientStats:
    """What the client sent and received."""

    tracking_sent: int = 0
    heartbeats_sent: int = 0
    received: dict[str, int] = field(default_factory=dict)
    functions_received: list[str] = field(default_factory=list)


class HeadsetClient:
    """TCP client speaking the headset side of the bridge protocol.

    Args:
        config: Settings.
    """

    def __init__(self, config: ClientConfig | None = None) -> None:
        self.config = config or ClientConfig()
        self.stats = ClientStats()
        self._sock: socket.socket | None = None
        self._reader: threading.Thread | None = None
        self._send_lock = threading.Lock()
        self._closed = threading.Event()
        self.last_heartbeat_echo_ns: int | None = None
        self._epoch_ns = time.monotonic_ns()

    def uptime_ns(self) -> int:
        """This stand-in's ``timeStampNs`` clock: ns since it was made (the app: its ``realtimeSinceStartup``)."""
        return time.monotonic_ns() - self._epoch_ns + 1

    def connect(self) -> None:
        """Open the connection and send ``CONNECT`` and ``SEND_VERSION``."""
        cfg = self.config
        sock = socket.create_connection((cfg.host, cfg.port), timeout=cfg.connect_timeout_s)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(0.2)
        self._sock = sock
        self._reader = threading.Thread(target=self._read_loop, name="xr-send-reader", daemon=True)
        self._reader.start()
        fields = ("-1",) if cfg.token is None else ("-1", f"token={cfg.token}")
        self.send(Command.CONNECT, fn.encode_connect(cfg.serial, *fields))
        self.send(Command.SEND_VERSION, cfg.version)

    def close(self) -> None:
        """Close the connection."""
        self._closed.set()
        if self._sock is not None:
            try:
                self._sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            self._sock.close()
        if self._reader is not None:
            self._reader.join(timeout=2.0)

    def __enter__(self) -> Self:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send(self, command: Command, payload: bytes | str = b"") -> None:
        """Send one headset -> host frame (raises ``OSError`` if the link is gone)."""
        if self._sock is None:
            raise RuntimeError("HeadsetClient.send: not connected")
        data = pack(HEAD_TO_HOST, command, payload, int(time.time() * 1000))
        with self._send_lock:
            self._sock.sendall(data)

    def send_raw(self, data: bytes) -> None:
        """Send arbitrary bytes (fault-injection tests)."""
        if self._sock is None:
            raise RuntimeError("HeadsetClient.send_raw: not connected")
        with self._send_lock:
            self._sock.sendall(data)

    def send_function(self, name: str, value: object = None) -> None:
        """Send a ``TO_CONTROLLER_FUNCTION`` call."""
        self.send(Command.TO_CONTROLLER_FUNCTION, fn.encode_function(name, value))

    def send_tracking(self, tracking: UnityTracking) -> None:
        """Send one ``Tracking`` message (value as a JSON string, as the app does)."""
        self.send_function(fn.TRACKING, encode_tracking(tracking))
        self.stats.tracking_sent += 1

    def send_heartbeat(self) -> None:
        """Send a ``CLIENT_HEARTBEAT``."""
        self.send(Command.CLIENT_HEARTBEAT, str(time.monotonic_ns()))
        self.stats.heartbeats_sent += 1

    def play(
        self,
        frames: Iterable[tuple[float, UnityTracking]],
        stop: threading.Event | None = None,
        restamp: bool = True,
    ) -> int:
        """Send ``(t_s, tracking)`` pairs at their relative times, with heartbeats.

        Deadlines are absolute (``t0 + t_s``) so the rate does not drift; a late frame is
        sent immediately, never skipped.

        Args:
            frames: Messages with their time in seconds from the start of the recording.
            stop: Set to stop early.
            restamp: Replace ``timestamp_ns`` with :meth:`uptime_ns` (as the app stamps its messages).

        Returns:
            Number of tracking messages sent.
        """
        stop = stop or threading.Event()
        start = time.monotonic()
        next_heartbeat = start
        sent = 0
        offset: float | None = None
        for t_s, tracking in frames:
            if offset is None:
                offset = t_s
            deadline = start + (t_s - offset)
            while True:
                now = time.monotonic()
                if now >= next_heartbeat:
                    self.send_heartbeat()
                    next_heartbeat += self.config.heartbeat_period_s
                if now >= deadline or stop.is_set():
                    break
                stop.wait(min(deadline - now, max(next_heartbeat - now, 0.0)))
            if stop.is_set() or self._closed.is_set():
                break
            if restamp:
                tracking = _restamp(tracking, self.uptime_ns())
            self.send_tracking(tracking)
            sent += 1
        return sent

    def _read_loop(self) -> None:
        decoder = FrameDecoder(heads=(HEAD_TO_HEADSET,))
        assert self._sock is not None
        while not self._closed.is_set():
            try:
                data = self._sock.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                break
            if not data:
                break
            for frame in decoder.feed(data):
                self._on_frame(frame)

    def _on_frame(self, frame: Frame) -> None:
        name = frame.command.name
        self.stats.received[name] = self.stats.received.get(name, 0) + 1
        if frame.command == Command.CLIENT_HEARTBEAT:
            self.last_heartbeat_echo_ns = time.monotonic_ns()
        elif frame.command == Command.FROM_CONTROLLER_COMMON_FUNCTION:
            try:
                self.stats.functions_received.append(fn.decode_function(frame.payload).name)
            except fn.PayloadError:
                pass


def _restamp(tracking: UnityTracking, stamp_ns: int) -> UnityTracking:
    return replace(tracking, timestamp_ns=stamp_ns)


def timed(frames: Iterable[UnityTracking], rate_hz: float) -> Iterator[tuple[float, UnityTracking]]:
    """Pair messages with times ``i / rate_hz`` (for sources without timestamps)."""
    for i, frame in enumerate(frames):
        yield i / rate_hz, frame
