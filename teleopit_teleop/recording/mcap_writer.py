"""Chunked MCAP recorder that never takes the caller down.

* Chunked, compressed writing; a chunk is closed when it exceeds ``chunk_size_bytes``
  or ``chunk_period_s`` after it was opened, and each closed chunk is written straight
  to the file descriptor, so a killed process loses at most the open chunk
  (``teleopit recording repair`` rebuilds a finished file from the rest).
* An ``OSError`` while writing (a full disk: ``ENOSPC``) stops the recording with an
  error message in :attr:`McapRecorder.error`; every later call is a cheap no-op that
  returns False, so the control loop carries on.
* ``duration_s`` counts from the first ``/robot/state`` message; afterwards
  :attr:`McapRecorder.done` is True and further messages are ignored.
* Foxglove views (:mod:`teleopit_teleop.recording.foxglove`): each ``/events`` message is also written as
  ``foxglove.Log`` on ``/log`` and each ``/robot/state`` as ``foxglove.FrameTransforms`` on ``/tf`` and a
  ``foxglove.SceneUpdate`` stick figure on ``/scene``, with the same log time.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Protocol, Self

from mcap.writer import CompressionType, Writer

from teleopit_teleop.recording.foxglove import FOXGLOVE_TOPICS, TF, FoxgloveViews
from teleopit_teleop.recording.topics import EVENTS, ROBOT_STATE, TOPICS, TopicSpec

log = logging.getLogger(__name__)

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class _Stream(Protocol):
    def write(self, data: bytes) -> int: ...
    def tell(self) -> int: ...
    def flush(self) -> None: ...
    def close(self) -> None: ...


class DirectFile:
    """Unbuffered binary file: every ``write`` goes to the OS at once.

    Args:
        path: File to create (truncated).
        fsync: ``fsync`` on every ``flush`` (survives power loss, costs latency).
    """

    def __init__(self, path: str | Path, fsync: bool = False) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0
        self._fsync = fsync

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
            self._pos += n
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        if self._fsync:
            os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@dataclass(frozen=True)
class RecorderConfig:
    """Recorder settings.

    Attributes:
        chunk_size_bytes: Close a chunk beyond this uncompressed size.
        chunk_period_s: Close a chunk at least this often (bounds what a kill loses).
        compression: ``"zstd"``, ``"lz4"`` or ``"none"``.
        duration_s: Stop after this long from the first ``/robot/state`` (``None``: never).
        fsync: ``fsync`` each closed chunk.
        foxglove: Also write the Foxglove views ``/log``, ``/tf`` and ``/scene`` (where their topics are registered).
    """

    chunk_size_bytes: int = 512 * 1024
    chunk_period_s: float = 1.0
    compression: str = "zstd"
    duration_s: float | None = None
    fsync: bool = False
    foxglove: bool = True

    def __post_init__(self) -> None:
        if self.chunk_size_bytes < 1:
            raise ValueError(f"RecorderConfig.chunk_size_bytes must be >= 1, got {self.chunk_size_bytes}")
        if self.chunk_period_s <= 0:
            raise ValueError(f"RecorderConfig.chunk_period_s must be > 0, got {self.chunk_period_s}")
        if self.compression not in _COMPRESSION:
            raise ValueError(f"RecorderConfig.compression must be one of {sorted(_COMPRESSION)}, got {self.compression!r}")
        if self.duration_s is not None and self.duration_s <= 0:
            raise ValueError(f"RecorderConfig.duration_s must be > 0, got {self.duration_s}")


class McapRecorder:
    """Record JSON messages on the topics of :mod:`teleopit_teleop.recording.topics`.

    Args:
        path: Output file.
        config: Settings.
        topics: Topics to register (all of them, the Foxglove views included, by default).
        opener: Opens the output stream (default :class:`DirectFile`); tests inject
            faulty streams here.

    Raises:
        OSError: Only from the constructor, when the file cannot be created (a bad
            ``--record`` path should stop start-up); never from :meth:`write`.

    Example:
        >>> rec = McapRecorder("out.mcap")                      # doctest: +SKIP
        >>> rec.write("/events", {"timestamp_ns": 0, "kind": "start"})  # doctest: +SKIP
        >>> rec.close()                                          # doctest: +SKIP
    """

    def __init__(
        self,
        path: str | Path,
        config: RecorderConfig | None = None,
        topics: Sequence[TopicSpec] = TOPICS + FOXGLOVE_TOPICS,
        opener: Callable[[str], _Stream | BinaryIO] | None = None,
    ) -> None:
        self.path = str(path)
        self.config = config or RecorderConfig()
        self.error: str | None = None
        self.messages = 0
        self.dropped: dict[str, int] = {}
        self.chunks_closed = 0
        self.durable_messages = 0
        self._closed = False
        self._first_state_ns: int | None = None
        self.done = False
        cfg = self.config
        opener = opener or (lambda p: DirectFile(p, fsync=cfg.fsync))
        self._stream = opener(self.path)
        self._writer = Writer(
            self._stream,  # type: ignore[arg-type]
            chunk_size=1 << 62,  # chunks are closed by _maybe_close_chunk only
            compression=_COMPRESSION[cfg.compression],
        )
        self._channels: dict[str, int] = {}
        self._pending = 0
        self._chunk_opened = time.monotonic()
        if not cfg.foxglove:
            topics = [t for t in topics if t not in FOXGLOVE_TOPICS]
        names = {t.topic for t in topics}
        wants_views = cfg.foxglove and bool(names & {t.topic for t in FOXGLOVE_TOPICS})
        self.views: FoxgloveViews | None = FoxgloveViews(transforms={ROBOT_STATE, TF} <= names) if wants_views else None
        self._guard(self._start, topics)

    @property
    def failed(self) -> bool:
        """True once an I/O error stopped the recording."""
        return self.error is not None

    @property
    def active(self) -> bool:
        """True while messages are being accepted."""
        return not (self.failed or self.done or self._closed)

    def _start(self, topics: Sequence[TopicSpec]) -> None:
        self._writer.start(profile="", library="teleopit")
        for spec in topics:
            schema_id = self._writer.register_schema(spec.schema_name, "jsonschema", spec.schema_bytes)
            self._channels[spec.topic] = self._writer.register_channel(spec.topic, "json", schema_id)

    def _guard(self, fn: Callable[..., Any], *args: Any) -> bool:
        try:
            fn(*args)
            return True
        except OSError as exc:
            self._fail(exc)
            return False

    def _fail(self, exc: OSError) -> None:
        self.error = (
            f"recording to {self.path} stopped: {exc.strerror or exc} (errno {exc.errno}); "
            f"control continues; the file is unfinished, recover it with "
            f"`teleopit recording repair {self.path}`"
        )
        log.error(self.error)
        try:
            self._stream.close()
        except OSError:
            pass

    def _drop(self, reason: str) -> bool:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1
        return False

    def write(self, topic: str, message: dict[str, Any] | bytes, log_time_ns: int | None = None) -> bool:
        """Record one message; False if it was not recorded (inactive, bad, I/O error).

        Args:
            topic: A registered topic.
            message: JSON-serialisable object (or pre-encoded JSON bytes).
            log_time_ns: Log time (default ``time.time_ns()``).
        """
        if not self.active:
            return False
        channel = self._channels.get(topic)
        if channel is None:
            return self._drop("unknown_topic")
        stamp = time.time_ns() if log_time_ns is None else int(log_time_ns)
        if topic == ROBOT_STATE:
            if self._first_state_ns is None:
                self._first_state_ns = stamp
            elif self.config.duration_s is not None and stamp - self._first_state_ns >= self.config.duration_s * 1e9:
                self.done = True
                return False
        if isinstance(message, bytes):
            data = message
        else:
            try:
                data = json.dumps(message, separators=(",", ":"), allow_nan=False).encode("utf-8")
            except (TypeError, ValueError):
                return self._drop("bad_payload")
        if not self._add(channel, stamp, data):
            return False
        if self.views is not None and topic in (EVENTS, ROBOT_STATE) and not self._add_views(topic, message, stamp):
            return False
        return self._maybe_close_chunk()

    def _add(self, channel: int, stamp: int, data: bytes) -> bool:
        if not self._guard(self._writer.add_message, channel, stamp, data, stamp, self.messages):
            return False
        self.messages += 1
        self._pending += len(data)
        return True

    def _add_views(self, topic: str, message: dict[str, Any] | bytes, stamp: int) -> bool:
        """Write the Foxglove views of one message (see :mod:`teleopit_teleop.recording.foxglove`)."""
        assert self.views is not None
        try:
            msg = json.loads(message) if isinstance(message, bytes) else message
        except ValueError:
            return True
        if not isinstance(msg, dict):
            return True
        for view_topic, view in self.views.derive(topic, msg, stamp):
            channel = self._channels.get(view_topic)
            if channel is None:
                continue
            try:
                data = json.dumps(view, separators=(",", ":"), allow_nan=False).encode("utf-8")
            except (TypeError, ValueError):
                self._drop("bad_view")
                continue
            if not self._add(channel, stamp, data):
                return False
        return True

    def _maybe_close_chunk(self, force: bool = False) -> bool:
        now = time.monotonic()
        if not force and self._pending < self.config.chunk_size_bytes and now - self._chunk_opened < self.config.chunk_period_s:
            return True
        if self._pending and not self._guard(self._writer.flush):
            return False
        if self._pending:
            self.chunks_closed += 1
            self.durable_messages = self.messages
        self._pending = 0
        self._chunk_opened = now
        return True

    def flush(self) -> bool:
        """Close the open chunk now."""
        return self.active and self._maybe_close_chunk(force=True)

    def close(self) -> bool:
        """Finish the file (summary, footer); True if the file is complete."""
        if self._closed:
            return not self.failed
        self._closed = True
        if self.failed:
            return False
        ok = self._guard(self._writer.finish)
        if ok:
            self.durable_messages = self.messages
            try:
                self._stream.flush()
                self._stream.close()
            except OSError as exc:
                self._fail(exc)
                return False
        return ok

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
