"""Workers (one loop each, at its rate), their statistics, and the supervisor that restarts or stops them.

A :class:`Worker` runs ``tick()`` on its own thread, either at a fixed rate with absolute deadlines
(a late tick is counted and the schedule is not shifted; more than one period late skips ahead) or,
with ``rate_hz=None``, back to back (the tick blocks on its input itself). A tick that raises kills
the worker; :meth:`Worker.kill` injects exactly that (the tests' and the operator's "kill"). The
:class:`Supervisor` restarts dead non-critical workers (hands, viewpoint, camera, recording) after a
back-off and reports it; a dead critical worker (XR capture, body/reference/policy, robot link) calls
the failure hooks at once from the dying thread (the robot link is damped there, within one control
period) and stops the runtime.

Every tick is a worker's heartbeat. A worker whose tick has not started for :data:`STALL_PERIODS`
of its period (its rate's, at least :data:`~.heartbeat.HEARTBEAT_PERIOD_S`: 3 s for every loop here)
is stalled: the supervisor reports ``worker_stalled``, abandons the stuck thread (a thread cannot be
killed: it exits, silently, if its tick ever returns) and then treats the worker as dead - a critical
one damps and stops the runtime, another is restarted on a fresh thread after the back-off. The
child processes behind some workers beat too (:mod:`.heartbeat`).

Threads, not processes: this runtime targets 2-core machines where MuJoCo, NumPy, SciPy's SLSQP core
and torch release the GIL for their heavy parts; the switch interval is lowered
(:data:`SWITCH_INTERVAL_S`) so the 200 Hz loop is not held up to 5 ms by a Python-heavy loop. The
worker/supervisor structure is what a process-per-loop design would have, so kill tests mean the same.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from teleopit_teleop.errors import TeleopitTeleopError
from teleopit_teleop.runtime.heartbeat import HEARTBEAT_PERIOD_S, STALL_PERIODS

SWITCH_INTERVAL_S = 0.0005


class WorkerKilled(TeleopitTeleopError, RuntimeError):
    """Raised inside a worker by :meth:`Worker.kill`."""


class WorkerStalled(TeleopitTeleopError, RuntimeError):
    """A worker's tick did not start for :attr:`Worker.stall_s` (its failure, reported by the supervisor)."""


@dataclass
class EventLog:
    """Runtime events (modes, staleness, restarts, failures), for ``/events`` and the summary."""

    events: list[tuple[int, str, str]] = field(default_factory=list)
    _pending: deque = field(default_factory=deque)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def emit(self, kind: str, detail: str = "") -> None:
        item = (time.time_ns(), kind, detail)
        with self._lock:
            self.events.append(item)
            self._pending.append(item)

    def drain(self) -> list[tuple[int, str, str]]:
        """Events not drained before (for the recorder)."""
        with self._lock:
            out = list(self._pending)
            self._pending.clear()
            return out

    def kinds(self) -> list[str]:
        with self._lock:
            return [k for _, k, _ in self.events]


class LoopStats:
    """Tick times (for rate and jitter) and per-tick latencies, bounded."""

    def __init__(self, keep: int = 20000) -> None:
        self.ticks = 0
        self.late = 0
        self._starts: deque[float] = deque(maxlen=keep)
        self.latency_s: deque[float] = deque(maxlen=keep)
        self.compute_s: deque[float] = deque(maxlen=keep)
        self.t_first = 0.0
        self.t_last = 0.0
        self.outputs = 0  # commands produced (a polling loop ticks more often than it outputs)

    def output(self, compute_s: float, latency_s: float | None = None) -> None:
        """Record one command out: its compute time and, if known, its latency from frame arrival."""
        self.outputs += 1
        self.compute_s.append(compute_s)
        if latency_s is not None:
            self.latency_s.append(latency_s)

    def tick(self, t: float) -> None:
        if not self.ticks:
            self.t_first = t
        self.ticks += 1
        self.t_last = t
        self._starts.append(t)

    def summary(self, rate_hz: float | None = None, t_end: float | None = None) -> dict[str, float]:
        """Counts, rates, jitter and latency percentiles.

        Rates are what was delivered over ``[first tick, t_end]`` (``t_end``: the end of the run; ``None``:
        the last tick): a loop that stopped ticking, or ticked without output, shows it.
        """
        out: dict[str, float] = {"ticks": float(self.ticks), "late": float(self.late), "outputs": float(self.outputs)}
        end = self.t_last if t_end is None else max(t_end, self.t_last)
        if self.ticks > 1 and end > self.t_first:
            out["rate_hz"] = (self.ticks - 1) / (end - self.t_first)
            out["output_hz"] = self.outputs / (end - self.t_first)
            d = np.diff(np.fromiter(self._starts, float))
            if len(d):
                out["jitter_ms_p99"] = float(np.percentile(np.abs(d - (1.0 / rate_hz if rate_hz else d.mean())), 99) * 1e3)
        for name, values in (("latency", self.latency_s), ("compute", self.compute_s)):
            if values:
                arr = np.fromiter(values, float) * 1e3
                out[f"{name}_ms_p50"] = float(np.percentile(arr, 50))
                out[f"{name}_ms_p99"] = float(np.percentile(arr, 99))
        return out


class Worker:
    """One loop on its own thread.

    Args:
        name: Name in reports.
        tick: One iteration.
        rate_hz: Fixed rate, or ``None`` (the tick paces itself, e.g. blocks on its input).
        critical: A failure stops the runtime (else the supervisor restarts it).
        setup: Called on the worker thread before the first tick of every (re)start.
        heartbeat: Its ticks are a heartbeat the supervisor checks (``False``: a tick may block on
            something else than the runtime, e.g. the keyboard worker on a half-typed stdin line).
    """

    def __init__(self, name: str, tick: Callable[[], None], rate_hz: float | None, critical: bool,
                 setup: Callable[[], None] | None = None, heartbeat: bool = True) -> None:  # fmt: skip
        self.name = name
        self.heartbeat = heartbeat
        self._tick = tick
        self.rate_hz = rate_hz
        self.critical = critical
        self._setup = setup
        self.stats = LoopStats()
        self.error: BaseException | None = None
        self.restarts = 0
        self.failed_at = 0.0
        self.finished = False  # the tick asked to stop (e.g. recording done)
        self.beat_t: float | None = None  # monotonic start of the last tick (None: not started, or in setup)
        self.stalls = 0
        self._generation = 0  # bumped by start() and abandon(): a thread of an older one exits silently
        self._kill = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.on_failure: Callable[[Worker, BaseException], None] | None = None

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def stall_s(self) -> float:
        """No tick for this long: stalled (:data:`STALL_PERIODS` periods of its rate, at least of the heartbeat's)."""
        period = 1.0 / self.rate_hz if self.rate_hz else 0.0
        return STALL_PERIODS * max(period, HEARTBEAT_PERIOD_S)

    def silence_s(self, now: float) -> float | None:
        """Seconds since the last tick started (``None``: not running, still in its setup, or no heartbeat)."""
        beat = self.beat_t
        return None if beat is None or not self.heartbeat or not self.alive else now - beat

    def start(self) -> None:
        self.error = None
        self._kill.clear()
        self.beat_t = None
        self._generation += 1
        self._thread = threading.Thread(target=self._run, args=(self._generation,), name=f"teleop-{self.name}", daemon=True)
        self._thread.start()

    def abandon(self) -> None:
        """Forget a stalled thread (it cannot be killed; if its tick returns, it exits without another)."""
        self._generation += 1
        self._thread = None
        self.beat_t = None

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)

    def kill(self) -> None:
        """Make the next tick raise :class:`WorkerKilled` (a crash of this loop)."""
        self._kill.set()

    def finish(self) -> None:
        """Called by a tick: end this worker normally."""
        self.finished = True
        self._stop.set()

    def _run(self, generation: int) -> None:
        try:
            if self._setup is not None:
                self._setup()
            period = 1.0 / self.rate_hz if self.rate_hz else 0.0
            t0 = time.monotonic()
            self.beat_t = t0
            k = 0
            while not self._stop.is_set() and generation == self._generation:
                if period:
                    deadline = t0 + k * period
                    delay = deadline - time.monotonic()
                    if delay > 0:
                        if self._stop.wait(delay):
                            break
                    elif delay < -period:
                        self.stats.late += 1
                        k = int((time.monotonic() - t0) / period)  # skip ahead, do not burst
                    k += 1
                if self._kill.is_set():
                    raise WorkerKilled(f"worker {self.name!r} killed")
                t = time.monotonic()
                self.beat_t = t
                self.stats.tick(t)
                self._tick()
        except BaseException as exc:  # noqa: BLE001 - any failure is reported to the supervisor
            if generation != self._generation:
                return  # abandoned after a stall, which was the failure reported
            self.error = exc
            self.failed_at = time.monotonic()
            if self.on_failure is not None:
                self.on_failure(self, exc)


class Supervisor:
    """Starts workers, restarts non-critical ones, stops everything on a critical failure.

    Args:
        events: Where restarts and failures are reported.
        restart_backoff_s: Wait before restarting a dead non-critical worker.
        max_restarts: Per worker; beyond it the worker stays down (reported).
    """

    def __init__(self, events: EventLog, restart_backoff_s: float = 0.2, max_restarts: int = 10) -> None:
        self.events = events
        self.workers: dict[str, Worker] = {}
        self.restart_backoff_s = restart_backoff_s
        self.max_restarts = max_restarts
        self.critical_failed = threading.Event()
        self.stop_requested = threading.Event()
        self.failure: str | None = None
        self.failure_hooks: list[Callable[[], None]] = []
        self._lock = threading.Lock()

    def add(self, worker: Worker) -> Worker:
        worker.on_failure = self._on_failure
        self.workers[worker.name] = worker
        return worker

    def _on_failure(self, worker: Worker, exc: BaseException) -> None:
        detail = f"{worker.name}: {type(exc).__name__}: {exc}"
        if worker.critical:
            with self._lock:
                first = not self.critical_failed.is_set()
                self.critical_failed.set()
                if first:
                    self.failure = detail
            for hook in self.failure_hooks:
                try:
                    hook()
                except Exception as hook_exc:  # noqa: BLE001 - the damping hook must not mask the failure
                    self.events.emit("failure_hook_error", repr(hook_exc))
            self.events.emit("critical_failure", detail)
            self.stop_requested.set()
        else:
            self.events.emit("worker_failed", detail)

    def start(self) -> None:
        for w in self.workers.values():
            w.start()

    def poll(self) -> None:
        """Fail stalled workers; restart dead non-critical ones whose back-off has passed (call every few ms)."""
        now = time.monotonic()
        for w in self.workers.values():
            silence = w.silence_s(now)
            if silence is not None and silence > w.stall_s and not w.finished and not self.stop_requested.is_set():
                self._stalled(w, silence, now)
        for w in self.workers.values():
            if w.critical or w.finished or w.alive or w.error is None:
                continue
            if w.restarts >= self.max_restarts:
                if w.error is not None and not getattr(w, "_gave_up", False):
                    w._gave_up = True  # type: ignore[attr-defined]
                    self.events.emit("worker_given_up", f"{w.name} after {w.restarts} restarts")
                continue
            if now - w.failed_at >= self.restart_backoff_s:
                w.restarts += 1
                self.events.emit("worker_restarted", f"{w.name} (restart {w.restarts})")
                w.start()

    def _stalled(self, w: Worker, silence: float, now: float) -> None:
        w.stalls += 1
        self.events.emit("worker_stalled", f"{w.name}: no tick for {silence:.1f} s (limit {w.stall_s:.1f} s)")
        w.abandon()
        w.error = WorkerStalled(f"worker {w.name!r} stalled: no tick for {silence:.1f} s")
        w.failed_at = now
        self._on_failure(w, w.error)

    def stop(self) -> None:
        for w in self.workers.values():
            w._stop.set()
        for w in self.workers.values():
            w.stop()
