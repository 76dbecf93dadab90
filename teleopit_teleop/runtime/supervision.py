"""Supervision: the helper processes' warm-up, the keyboard worker, and the loop that watches a running session.

The :class:`~.workers.Supervisor` restarts and fails workers (stalls included); :func:`supervise` polls
it every 10 ms on the calling thread until a stop is requested or the session says it is over.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from teleopit_teleop.runtime.modes import KEYS, ModeMachine
from teleopit_teleop.runtime.workers import EventLog, Supervisor, Worker


def warm_up(helpers: list[tuple[str, object]], events: EventLog, timeout_s: float = 20.0) -> None:
    """Wait (bounded) until each started helper process ``(name, helper)`` is ready or dead; report the late ones."""
    t0 = time.monotonic()
    while helpers and time.monotonic() - t0 < timeout_s:
        helpers = [(n, h) for n, h in helpers if not h.ready() and h.alive]
        time.sleep(0.02)
    for name, _ in helpers:
        events.emit("warm_up_timeout", f"{name} process not ready after {timeout_s:.0f} s; starting anyway")


def keyboard_worker(modes: ModeMachine, stop_requested) -> Worker:
    """A worker reading mode keys (``m a p s d``) and ``q`` (stop) from stdin, one per line."""
    import select

    def tick() -> None:
        ready, _, _ = select.select([sys.stdin], [], [], 0.1)
        if not ready:
            return
        line = sys.stdin.readline().strip().lower()
        if line == "q":
            stop_requested.set()
        elif line in KEYS:
            modes.request(KEYS[line], "keyboard")

    return Worker("keyboard", tick, None, critical=False, heartbeat=False)  # readline() waits for the Enter key


def supervise(supervisor: Supervisor, over: Callable[[], bool], on_tick: Callable[[], None] | None = None,
              period_s: float = 0.01) -> None:  # fmt: skip
    """Poll ``supervisor`` every ``period_s`` until a stop is requested or ``over()``; ``on_tick`` after each poll."""
    while True:
        supervisor.poll()
        if supervisor.stop_requested.is_set() or over():
            return
        if on_tick is not None:
            on_tick()
        time.sleep(period_s)
