"""PICO bridge wire protocol: frame packing, one-shot parsing and a stream decoder.

A frame is::

    [HEAD 1][CMD 1][LEN 4, little-endian int32][DATA LEN bytes]
    [TIMESTAMP 8, little-endian int64, ms][END 1 = 0xA5]

``HEAD`` is ``0x3F`` headset -> host and ``0xCF`` host -> headset. A frame is at least
15 bytes (empty payload) and the payload at most 4 MiB (the app's ``NetCMD.MAX_PAYLOAD_SIZE``).
The stream decoder never raises on bad input: it drops the offending bytes, counts the reason
in :class:`DecoderStats` and resynchronises on the next plausible head byte. Its
``max_payload`` can be lower than 4 MiB (the bridge server uses :data:`HOST_MAX_PAYLOAD`): a
length field above it is refused from the 6-byte header, before any payload is read, so a
header claiming 4 MiB cannot hold up the frames behind it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from enum import IntEnum

from teleopit_teleop.errors import TeleopitTeleopError

HEAD_TO_HOST = 0x3F
"""Head byte of headset -> host frames."""
HEAD_TO_HEADSET = 0xCF
"""Head byte of host -> headset frames."""
END_BYTE = 0xA5
MAX_PAYLOAD = 4 * 1024 * 1024
HOST_MAX_PAYLOAD = 64 * 1024
"""Payload limit of the host's decoder: a ``Tracking`` message with body and both hands is ~9 KiB,
a WebRTC offer or answer a few KiB."""
HEADER_SIZE = 6  # head + cmd + len
TRAILER_SIZE = 9  # timestamp + end
MIN_FRAME = HEADER_SIZE + TRAILER_SIZE  # 15

DATA_PORT = 63901
"""TCP data port of the bridge."""
DISCOVERY_PORT = 29888
"""UDP port of the host's discovery broadcast."""


class Command(IntEnum):
    """Bridge commands (the ``CMD`` byte)."""

    CONNECT = 0x19
    CLIENT_HEARTBEAT = 0x23
    FROM_CONTROLLER_COMMON_FUNCTION = 0x5F
    SEND_VERSION = 0x6C
    TO_CONTROLLER_FUNCTION = 0x6D
    CUSTOM_TO_VR = 0x71
    CUSTOM_TO_PC = 0x72
    TCPIP = 0x7E
    MEDIAIP = 0x7F


_KNOWN_COMMANDS = frozenset(int(c) for c in Command)


class ProtocolError(TeleopitTeleopError, ValueError):
    """A byte string that is not one valid frame.

    Attributes:
        reason: Drop counter key (``bad_head``, ``bad_length``, ``oversize``,
            ``truncated``, ``bad_end``, ``unknown_command``, ``trailing_bytes``).
    """

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(f"bridge frame rejected ({reason}): {message}")
        self.reason = reason


@dataclass(frozen=True)
class Frame:
    """One bridge frame.

    Attributes:
        head: ``HEAD_TO_HOST`` or ``HEAD_TO_HEADSET``.
        command: The command.
        payload: Raw payload bytes.
        timestamp_ms: Sender timestamp in milliseconds.
    """

    head: int
    command: Command
    payload: bytes = b""
    timestamp_ms: int = 0


def pack_frame(frame: Frame) -> bytes:
    """Serialise a frame.

    Raises:
        ProtocolError: Bad head byte or payload over 4 MiB.
    """
    if frame.head not in (HEAD_TO_HOST, HEAD_TO_HEADSET):
        raise ProtocolError("bad_head", f"head byte 0x{frame.head:02X}")
    if len(frame.payload) > MAX_PAYLOAD:
        raise ProtocolError("oversize", f"payload of {len(frame.payload)} bytes > {MAX_PAYLOAD}")
    return (
        struct.pack("<BBi", frame.head, int(frame.command), len(frame.payload))
        + frame.payload
        + struct.pack("<qB", int(frame.timestamp_ms), END_BYTE)
    )


def pack(head: int, command: Command, payload: bytes | str = b"", timestamp_ms: int = 0) -> bytes:
    """Convenience: :func:`pack_frame` from fields (a ``str`` payload is UTF-8 encoded)."""
    data = payload.encode("utf-8") if isinstance(payload, str) else bytes(payload)
    return pack_frame(Frame(head=head, command=command, payload=data, timestamp_ms=timestamp_ms))


def _check_at(buf: bytes | bytearray, start: int, heads: frozenset[int], max_payload: int = MAX_PAYLOAD) -> tuple[str, int]:
    """Validate a frame beginning at ``start``.

    Returns:
        ``("ok", total_len)``, ``("need", 0)`` when more bytes are needed, or
        ``(reason, 0)`` when the bytes at ``start`` cannot start a valid frame.
    """
    avail = len(buf) - start
    if buf[start] not in heads:
        return "bad_head", 0
    if avail < HEADER_SIZE:
        return "need", 0
    (length,) = struct.unpack_from("<i", buf, start + 2)
    if length < 0:
        return "bad_length", 0
    if length > max_payload:
        return "oversize", 0
    total = MIN_FRAME + length
    if avail < total:
        return "need", 0
    if buf[start + total - 1] != END_BYTE:
        return "bad_end", 0
    if buf[start + 1] not in _KNOWN_COMMANDS:
        return "unknown_command", total
    return "ok", total


def _frame_at(buf: bytes | bytearray, start: int, total: int) -> Frame:
    length = total - MIN_FRAME
    (timestamp_ms,) = struct.unpack_from("<q", buf, start + HEADER_SIZE + length)
    return Frame(
        head=buf[start],
        command=Command(buf[start + 1]),
        payload=bytes(buf[start + HEADER_SIZE : start + HEADER_SIZE + length]),
        timestamp_ms=timestamp_ms,
    )


def parse_frame(data: bytes, heads: tuple[int, ...] = (HEAD_TO_HOST, HEAD_TO_HEADSET)) -> Frame:
    """Parse exactly one frame (e.g. a UDP datagram).

    Raises:
        ProtocolError: The bytes are not exactly one valid frame.
    """
    if len(data) < MIN_FRAME and (len(data) == 0 or data[0] in heads):
        raise ProtocolError("truncated", f"{len(data)} bytes < minimum frame of {MIN_FRAME}")
    status, total = _check_at(data, 0, frozenset(heads))
    if status == "need":
        raise ProtocolError("truncated", "length field runs beyond the data")
    if status == "unknown_command":
        raise ProtocolError(status, f"command 0x{data[1]:02X}")
    if status != "ok":
        raise ProtocolError(status, f"first bytes {data[:6].hex()}")
    if total != len(data):
        raise ProtocolError("trailing_bytes", f"{len(data) - total} bytes after the frame")
    return _frame_at(data, 0, total)


@dataclass
class DecoderStats:
    """Counters of a :class:`FrameDecoder`.

    Attributes:
        frames: Valid frames decoded.
        dropped: Count of drop events per reason.
        dropped_bytes: Total bytes discarded.
    """

    frames: int = 0
    dropped: dict[str, int] = field(default_factory=dict)
    dropped_bytes: int = 0

    def count(self, reason: str, nbytes: int) -> None:
        """Record one drop event of ``nbytes`` bytes."""
        self.dropped[reason] = self.dropped.get(reason, 0) + 1
        self.dropped_bytes += nbytes

    @property
    def total_dropped(self) -> int:
        """Sum of all drop events."""
        return sum(self.dropped.values())


class FrameDecoder:
    """Incremental decoder for a TCP byte stream; never raises on malformed input.

    Example:
        >>> dec = FrameDecoder(heads=(HEAD_TO_HOST,))
        >>> dec.feed(pack(HEAD_TO_HOST, Command.CLIENT_HEARTBEAT))[0].command.name
        'CLIENT_HEARTBEAT'
    """

    def __init__(self, heads: tuple[int, ...] = (HEAD_TO_HOST,), max_payload: int = MAX_PAYLOAD) -> None:
        if not 0 <= max_payload <= MAX_PAYLOAD:
            raise ValueError(f"FrameDecoder.max_payload must be in [0, {MAX_PAYLOAD}], got {max_payload}")
        self._heads = frozenset(heads)
        self._max_payload = max_payload
        self._buf = bytearray()
        self._in_garbage = False
        self.stats = DecoderStats()

    @property
    def buffered(self) -> int:
        """Bytes waiting for the rest of a frame."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[Frame]:
        """Add bytes and return every complete valid frame now available."""
        self._buf += data
        frames: list[Frame] = []
        pos = 0
        buf = self._buf
        while pos < len(buf):
            status, total = _check_at(buf, pos, self._heads, self._max_payload)
            if status == "need":
                break
            if status == "ok":
                frames.append(_frame_at(buf, pos, total))
                self.stats.frames += 1
                self._in_garbage = False
                pos += total
            elif status == "unknown_command":
                self.stats.count(status, total)
                self._in_garbage = False
                pos += total
            elif status == "bad_head":
                nxt = pos + 1
                while nxt < len(buf) and buf[nxt] not in self._heads:
                    nxt += 1
                if not self._in_garbage:
                    self.stats.count(status, 0)
                self.stats.dropped_bytes += nxt - pos
                self._in_garbage = True
                pos = nxt
            else:  # bad_length / oversize / bad_end: skip this head byte and resync
                self.stats.count(status, 1)
                self._in_garbage = True
                pos += 1
        del buf[:pos]
        return frames

    def close(self) -> None:
        """End of stream: count any incomplete frame left as ``truncated``."""
        if self._buf:
            self.stats.count("truncated", len(self._buf))
            self._buf.clear()
        self._in_garbage = False
