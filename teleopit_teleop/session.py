"""Recorded XR sessions: a timed sequence of Unity-space ``Tracking`` messages.

File formats read by :func:`load_session`:

* ``.jsonl`` / ``.jsonl.gz`` (written by :func:`save_session`): a header line
  ``{"format": "teleopit-xr-session", "version": 1, "rate_hz": 72.0}`` then one line per
  message ``{"t": seconds, "value": <Tracking object as on the wire>}``.
* ``.mcap``: the ``/xr/raw`` topic of a ``--record`` file (see
  :mod:`teleopit_teleop.recording.topics`).

Unparseable lines or messages are skipped and counted in ``Session.skipped``.
"""

from __future__ import annotations

import gzip
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from mcap.exceptions import McapError
from mcap.reader import make_reader

from teleopit_teleop.bridge.tracking import TrackingError, UnityTracking, encode_tracking, parse_tracking
from teleopit_teleop.errors import TeleopitTeleopError

FORMAT_NAME = "teleopit-xr-session"
FORMAT_VERSION = 1


class SessionError(TeleopitTeleopError, ValueError):
    """A session file that cannot be used at all (missing, empty, wrong format)."""


@dataclass(frozen=True)
class Session:
    """A recording of operator tracking messages.

    Attributes:
        times_s: Message times in seconds from the first message, non-decreasing.
        frames: Messages, Unity space, one per time.
        rate_hz: Nominal rate (72 Hz for the headset).
        skipped: Messages dropped while loading.
        name: Where it came from.
    """

    times_s: tuple[float, ...]
    frames: tuple[UnityTracking, ...]
    rate_hz: float = 72.0
    skipped: int = 0
    name: str = ""

    def __post_init__(self) -> None:
        if len(self.times_s) != len(self.frames):
            raise SessionError("Session.times_s and Session.frames differ in length")
        if not self.frames:
            raise SessionError(f"session {self.name!r} has no usable message")

    @property
    def duration_s(self) -> float:
        """Time of the last message."""
        return self.times_s[-1]

    def timed(self, loop: bool = False, max_loops: int | None = None) -> Iterator[tuple[float, UnityTracking]]:
        """Yield ``(t_s, message)``; with ``loop`` the session repeats seamlessly."""
        period = self.duration_s + 1.0 / self.rate_hz
        k = 0
        while True:
            for t, frame in zip(self.times_s, self.frames):
                yield t + k * period, frame
            k += 1
            if not loop or (max_loops is not None and k >= max_loops):
                return


def _open_text(path: Path, mode: str) -> IO[str]:
    if path.suffix == ".gz":
        return gzip.open(path, mode + "t", encoding="utf-8")  # type: ignore[return-value]
    return open(path, mode, encoding="utf-8")


def save_session(session: Session, path: str | Path) -> None:
    """Write a session as JSON lines (gzip if the name ends in ``.gz``)."""
    path = Path(path)
    with _open_text(path, "w") as fh:
        fh.write(json.dumps({"format": FORMAT_NAME, "version": FORMAT_VERSION, "rate_hz": session.rate_hz}) + "\n")
        for t, frame in zip(session.times_s, session.frames):
            fh.write(json.dumps({"t": t, "value": encode_tracking(frame)}, separators=(",", ":")) + "\n")


MAX_RATE_HZ = 1000.0  # a header rate above this (or not a positive number) is refused
MAX_GAP_S = 3600.0  # consecutive messages further apart than this: a corrupt time, refused
MAX_BACKSTEP_S = 1.0  # a time going back by more than this is refused; smaller steps are held (log-time jitter)


def _load_jsonl(path: Path) -> Session:
    try:
        return _read_jsonl(path)
    except (UnicodeDecodeError, EOFError, OSError) as exc:  # not text, a damaged or truncated gzip stream
        raise SessionError(f"{path}: cannot read ({type(exc).__name__}: {exc})") from None


def _read_jsonl(path: Path) -> Session:
    times: list[float] = []
    frames: list[UnityTracking] = []
    skipped = 0
    rate = 72.0
    with _open_text(path, "r") as fh:
        header_line = fh.readline()
        try:
            header = json.loads(header_line)
        except ValueError:
            raise SessionError(f"{path}: first line is not a JSON header") from None
        if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
            found = header.get("format") if isinstance(header, dict) else header
            raise SessionError(f"{path}: not a {FORMAT_NAME} file (header format {found!r:.60})")
        raw_rate = header.get("rate_hz", rate)
        try:
            rate = float(raw_rate)
        except (TypeError, ValueError):
            rate = float("nan")
        if not 0.0 < rate <= MAX_RATE_HZ:
            raise SessionError(f"{path}: header field rate_hz must be a number in (0, {MAX_RATE_HZ:g}] Hz, got {raw_rate!r:.60}")
        for line in fh:
            try:
                row = json.loads(line)
                frame = parse_tracking(row["value"])
                t = float(row["t"])
            except (ValueError, KeyError, TypeError, TrackingError):
                skipped += 1
                continue
            frames.append(frame)
            times.append(t)
    return _finish(times, frames, rate, skipped, str(path), "t")


def _load_mcap(path: Path) -> Session:
    times: list[float] = []
    frames: list[UnityTracking] = []
    skipped = 0

    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh)
            for _schema, _channel, message in reader.iter_messages(topics=["/xr/raw"]):
                try:
                    row = json.loads(message.data)
                    frame = parse_tracking(row["tracking"])
                except (ValueError, KeyError, TypeError, TrackingError):
                    skipped += 1
                    continue
                frames.append(frame)
                times.append(message.log_time * 1e-9)
    except (McapError, EOFError, ValueError, OSError) as exc:
        raise SessionError(
            f"{path}: not a readable MCAP file ({type(exc).__name__}: {exc}); an unfinished "
            "recording needs `teleopit recording repair`"
        ) from None
    if not frames:
        raise SessionError(f"{path}: no usable tracking message on topic /xr/raw ({skipped} skipped)")
    rate = 72.0
    if len(times) > 1 and times[-1] > times[0]:
        rate = (len(times) - 1) / (times[-1] - times[0])
    return _finish(times, frames, rate, skipped, str(path), "log_time")


def _check_times(times: list[float], name: str, field: str) -> None:
    """Refuse a non-finite time, a gap over :data:`MAX_GAP_S` or a step back over :data:`MAX_BACKSTEP_S`."""
    for k, t in enumerate(times):
        if not math.isfinite(t):
            raise SessionError(f"{name}: message {k}: field {field} = {t!r} is not a finite time")
    hi = times[0] if times else 0.0
    for k in range(1, len(times)):
        step = times[k] - hi
        if step > MAX_GAP_S or step < -MAX_BACKSTEP_S:
            raise SessionError(
                f"{name}: message {k}: field {field} = {times[k]:.6g} s jumps {step:+.3g} s from the "
                f"previous message (limits +{MAX_GAP_S:g} s / -{MAX_BACKSTEP_S:g} s)"
            )
        hi = max(hi, times[k])


def _finish(times: list[float], frames: list[UnityTracking], rate: float, skipped: int, name: str, field: str = "t") -> Session:
    if not frames:
        raise SessionError(f"{name}: no usable tracking message ({skipped} skipped)")
    _check_times(times, name, field)
    t0 = times[0]
    rel = [max(0.0, t - t0) for t in times]
    for i in range(1, len(rel)):  # enforce non-decreasing times
        rel[i] = max(rel[i], rel[i - 1])
    return Session(tuple(rel), tuple(frames), rate, skipped, name)


def load_session(path: str | Path) -> Session:
    """Load a session file (``.jsonl``, ``.jsonl.gz`` or ``.mcap``).

    Raises:
        SessionError: Missing file, unknown format or no usable message.
    """
    path = Path(path)
    if not path.is_file():
        raise SessionError(f"session file not found: {path}")
    if path.suffix == ".mcap":
        return _load_mcap(path)
    return _load_jsonl(path)
