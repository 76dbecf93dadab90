"""Heartbeats of the runtime's child processes, and what a stalled child gets: killed, then restarted like a dead one.

A child (the hand retargeter, the neck-camera renderer, the viewer) calls :meth:`HeartbeatWriter.beat` on every
pass of its loop, whether or not it had input; the beat is the child's monotonic clock written into a
shared-memory channel (``CLOCK_MONOTONIC`` is one clock for all processes of the machine). The
parent's worker calls :func:`check_child` on every tick: a child that exited raises
:class:`ChildDied`; a child alive but silent for :data:`STALL_PERIODS` heartbeat periods
(:data:`HEARTBEAT_PERIOD_S`, so 3 s) - stopped by ``SIGSTOP``, deadlocked, swapped out - is
reported (``child_stalled`` event), killed (``SIGKILL``, which also ends a stopped process) and
raises :class:`ChildStalled`. Either exception fails the (non-critical) worker, and the supervisor
restarts it after its back-off; the worker's setup starts a new child.

Before a start's first beat the child is importing and building its models (seconds on a loaded
2-core machine): it counts as stalled only :data:`STARTUP_GRACE_S` after the start.
"""

from __future__ import annotations

import time

import numpy as np

from teleopit_teleop.errors import TeleopitTeleopError
from teleopit_teleop.shm_channel import ShmLatestArray

HEARTBEAT_PERIOD_S = 0.1
"""A child beats at least this often (its loop passes are shorter)."""
STALL_PERIODS = 30
"""No beat for this many periods: stalled."""
STARTUP_GRACE_S = 60.0
"""From a start to its first beat the child has this long (imports, models) before it counts as stalled."""


class ChildDied(TeleopitTeleopError, RuntimeError):
    """The child process exited."""


class ChildStalled(TeleopitTeleopError, RuntimeError):
    """The child process stopped beating; it has been killed."""


class HeartbeatWriter:
    """Child side: :meth:`beat` on every loop pass (writes at most every ``period_s / 4``)."""

    def __init__(self, name: str, period_s: float = HEARTBEAT_PERIOD_S) -> None:
        self.channel = ShmLatestArray((1,), name=name)
        self.min_gap_ns = int(period_s / 4 * 1e9)
        self._last_ns = 0
        self.beats = 0

    def beat(self) -> None:
        now = time.monotonic_ns()
        if now - self._last_ns >= self.min_gap_ns:
            self._last_ns = now
            self.beats += 1
            self.channel.publish(np.array([float(self.beats)]), now)


class Heartbeat:
    """Parent side: owns the channel; :meth:`silence` says how long the child has been silent, and the limit.

    Args:
        period_s: The child's heartbeat period.
        stall_periods: Beats missed before the child counts as stalled.
        startup_s: Grace from :meth:`started` to the first beat.
    """

    def __init__(self, period_s: float = HEARTBEAT_PERIOD_S, stall_periods: int = STALL_PERIODS,
                 startup_s: float = STARTUP_GRACE_S) -> None:  # fmt: skip
        self.channel = ShmLatestArray((1,))
        self.stall_s = period_s * stall_periods
        self.startup_s = startup_s
        self._start_ns = time.monotonic_ns()
        self._start_seq = 0
        self._last_beat_ns: int | None = None

    @property
    def name(self) -> str:
        return self.channel.name

    def started(self) -> None:
        """A new child was started now: its beats count from here."""
        try:
            msg = self.channel.read()
        except TimeoutError:  # the last child was killed mid-beat
            msg = None
        self._start_seq = msg.seq if msg is not None else -1
        self._start_ns = time.monotonic_ns()
        self._last_beat_ns = None

    def silence(self, now_ns: int | None = None) -> tuple[float, float]:
        """``(seconds since the last beat of this start, or since the start before the first; the limit that applies)``."""
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        try:
            msg = self.channel.read()
        except TimeoutError:  # the child stopped mid-beat: its last beat is the one seen before
            msg = None
        if msg is not None and msg.seq != self._start_seq:
            self._last_beat_ns = msg.stamp_ns
        if self._last_beat_ns is None:
            return (now_ns - self._start_ns) * 1e-9, self.startup_s
        return (now_ns - self._last_beat_ns) * 1e-9, self.stall_s

    def stalled(self, now_ns: int | None = None) -> bool:
        silence, limit = self.silence(now_ns)
        return silence > limit

    def close(self) -> None:
        self.channel.close()
        self.channel.unlink()


def kill_process(process, timeout_s: float = 5.0) -> None:
    """``SIGKILL`` (ends a stopped process too) and reap."""
    if process is None or not process.is_alive():
        return
    process.kill()
    process.join(timeout_s)


def check_child(name: str, process, heartbeat: Heartbeat, emit) -> None:
    """Raise :class:`ChildDied` for an exited child; report, kill and raise :class:`ChildStalled` for a silent one.

    Args:
        name: The child's name in events (``hands``, ``camera``, ``viewer``).
        process: Its ``multiprocessing.Process`` (``None``: not started, nothing to check).
        heartbeat: Its heartbeat.
        emit: ``emit(kind, detail)`` of the runtime's event log.
    """
    if process is None:
        return
    if process.exitcode is not None:
        raise ChildDied(f"{name} process exited with code {process.exitcode}")
    silence, limit = heartbeat.silence()
    if silence > limit:
        emit("child_stalled", f"{name}: pid {process.pid} silent {silence:.1f} s (limit {limit:.1f} s); killed")
        kill_process(process)
        raise ChildStalled(f"{name} process stalled (no heartbeat for {silence:.1f} s), killed")
