"""One log line per drop reason per period, never a traceback per frame.

A live stream's bad frame is dropped and counted by the caller; :class:`DropLog` decides what to
say about it: the first drop of a reason is logged at once with its detail, later ones of that
reason within ``period_s`` are only counted and summed into the next line.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable


class DropLog:
    """Rate-limited reporting of drops.

    Args:
        logger: Where the lines go (``WARNING``).
        period_s: At most one line per reason per this many seconds.
        on_report: Also called with ``(reason, line)`` for each line (e.g. an ``/events`` entry).
        clock: Seconds, monotonic (tests pass their own).
        verb, noun: Wording of the lines (``"dropped 3 frame(s) (reason): detail"``).
    """

    def __init__(self, logger: logging.Logger, period_s: float = 1.0,
                 on_report: Callable[[str, str], None] | None = None,
                 clock: Callable[[], float] = time.monotonic, verb: str = "dropped", noun: str = "frame(s)") -> None:  # fmt: skip
        self._verb, self._noun = verb, noun
        self._log = logger
        self._period_s = period_s
        self._on_report = on_report
        self._clock = clock
        self._last: dict[str, float] = {}
        self._pending: dict[str, int] = {}
        self.lines = 0

    def drop(self, reason: str, detail: str = "", n: int = 1) -> None:
        """Note ``n`` dropped frames; logs if this reason has not been logged for ``period_s``."""
        now = self._clock()
        n = self._pending.get(reason, 0) + n
        last = self._last.get(reason)
        if last is not None and now - last < self._period_s:
            self._pending[reason] = n
            return
        self._pending[reason] = 0
        self._last[reason] = now
        since = "" if last is None else f" in the last {now - last:.1f} s"
        line = f"{self._verb} {n} {self._noun} ({reason}){since}: {detail[:200]}"
        self._log.warning("bridge: %s", line)
        self.lines += 1
        if self._on_report is not None:
            self._on_report(reason, line)
