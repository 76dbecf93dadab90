"""The headset's clock related to the host's, from arrival times alone.

The PICO app stamps every ``Tracking`` message with ``timeStampNs`` = its uptime,
``Time.realtimeSinceStartupAsDouble * 1e9`` (``BotRunner64/pico-bridge``,
``Assets/Scripts/PicoBridge/Tracking/PicoTrackingCollector.cs``): not Unix time, and unrelated
to the host's clocks. For each message the host knows its arrival time ``a_i`` (monotonic ns) and
the stamp ``s_i``:

    a_i - s_i = offset + d_i,   d_i >= d_min >= 0

where ``d_i`` is the one-way network + queue delay. The running minimum over a window,
``o = min_i (a_i - s_i)``, estimates ``offset + d_min``; then

    latency_i = (a_i - s_i) - o = d_i - d_min

is each message's delay above the fastest one of the window (Wi-Fi jitter, the app's send
queue, our decoder). The fixed part ``d_min`` cannot be seen from one-way messages (it is
~1 ms on a quiet LAN). The window (30 s of one-second minima) follows clock drift; a stamp that
goes backwards (the app restarted) or a jump of more than ``reset_jump_s`` starts over.
"""

from __future__ import annotations

from collections import deque

import numpy as np


class HeadsetClock:
    """Running-minimum offset estimator and latency statistics.

    Args:
        window_s: Length of the minimum's window.
        bucket_s: One minimum is kept per bucket of this length.
        reset_jump_s: A change of ``a - s`` by more than this (either way) resets the estimate.
        keep: Latency samples kept for the percentiles.
    """

    def __init__(self, window_s: float = 30.0, bucket_s: float = 1.0, reset_jump_s: float = 5.0, keep: int = 4096) -> None:
        if not 0 < bucket_s <= window_s:
            raise ValueError(f"HeadsetClock: need 0 < bucket_s ({bucket_s}) <= window_s ({window_s})")
        self._window_ns = int(window_s * 1e9)
        self._bucket_ns = int(bucket_s * 1e9)
        self._reset_ns = int(reset_jump_s * 1e9)
        self._buckets: deque[tuple[int, int]] = deque()  # (bucket start arrival ns, min a - s)
        self._last_stamp: int | None = None
        self.latency_s: deque[float] = deque(maxlen=keep)
        self.resets = 0
        self.samples = 0

    def reset(self) -> None:
        """Forget the estimate (a new connection)."""
        self._buckets.clear()
        self._last_stamp = None

    @property
    def offset_ns(self) -> int | None:
        """``o``: host monotonic ns = headset stamp + ``o`` for the fastest message (``None`` before one)."""
        return min(d for _, d in self._buckets) if self._buckets else None

    def to_host_ns(self, stamp_ns: int) -> int | None:
        """Host monotonic time at which a message stamped ``stamp_ns`` would arrive with the least delay."""
        off = self.offset_ns
        return None if off is None else stamp_ns + off

    def observe(self, stamp_ns: int, arrival_ns: int) -> float | None:
        """Add one message; returns its latency above the window's fastest (s), ``None`` without a stamp."""
        if stamp_ns <= 0:
            return None
        diff = arrival_ns - stamp_ns
        off = self.offset_ns
        backwards = self._last_stamp is not None and stamp_ns < self._last_stamp
        if off is not None and (backwards or abs(diff - off) > self._reset_ns):
            self.reset()
            self.resets += 1
            off = None
        self._last_stamp = stamp_ns
        if self._buckets and arrival_ns - self._buckets[-1][0] < self._bucket_ns:
            start, best = self._buckets[-1]
            self._buckets[-1] = (start, min(best, diff))
        else:
            self._buckets.append((arrival_ns, diff))
        while self._buckets and arrival_ns - self._buckets[0][0] > self._window_ns:
            self._buckets.popleft()
        off = self.offset_ns
        assert off is not None
        latency = (diff - off) * 1e-9
        self.latency_s.append(latency)
        self.samples += 1
        return latency

    def summary(self) -> dict[str, float]:
        """``latency_ms_p50``, ``latency_ms_p99``, ``latency_ms_max`` over the kept samples (empty before one)."""
        if not self.latency_s:
            return {}
        arr = np.fromiter(self.latency_s, float) * 1e3
        return {
            "latency_ms_p50": float(np.percentile(arr, 50)),
            "latency_ms_p99": float(np.percentile(arr, 99)),
            "latency_ms_max": float(arr.max()),
        }
