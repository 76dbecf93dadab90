"""Reporting: what a session did, from what was delivered (:func:`summary`) and counters now (:func:`stats_snapshot`).

Rates are over the whole run, from the first tick to the stop (a loop or helper that stalled shows
it): ``rate_hz`` counts ticks, ``output_hz`` what was delivered (commands, frames); the camera's
``achieved_hz`` is its frames delivered over the run.
"""

from __future__ import annotations

import time

from teleopit_teleop.runtime.modes import ModeMachine
from teleopit_teleop.runtime.wiring import Loops
from teleopit_teleop.runtime.workers import EventLog, Supervisor


def summary(supervisor: Supervisor, events: EventLog, modes: ModeMachine, loops: Loops, source, t_start: float,
            t_end: float, recorder=None, camera=None, video=None, viewer=None) -> dict:  # fmt: skip
    """Per-loop rates, latencies, counts; mode changes; failures; the helpers' (camera, video, viewer) counters."""
    out: dict = {"loops": {}, "events": events.kinds(), "mode": modes.mode.value,
                 "policy_steps": loops.control.policy_steps, "failure": supervisor.failure}  # fmt: skip
    for name, w in supervisor.workers.items():
        out["loops"][name] = {**w.stats.summary(w.rate_hz, t_end), "restarts": w.restarts, "stalls": w.stalls}
    out["reference_stale_ticks"] = loops.control.monitor.stale_ticks
    out["xr"] = {"published": loops.xr.published, "overwritten": loops.xr.overwritten, **source.stats()}
    rt = loops.retargeter
    out["body"] = {"mapping": rt.spec.mapping if rt.spec else None, "human_height": rt.human_height,
                   "frames_in": rt.stats.frames_in, "frames_out": rt.stats.frames_out,
                   "skeleton_mismatch": rt.skeleton_mismatch, "switches": rt.switches}  # fmt: skip
    if recorder is not None:
        out["recorder_error"] = getattr(recorder, "error", None)
    if camera is not None:
        out["camera"] = {
            "frames": camera.frames,
            "achieved_hz": camera.frames / (t_end - t_start) if t_end > t_start > 0 else 0.0,
            "target_hz": camera.config.rate_hz,
            "size": [camera.config.width, camera.config.height],
        }
    if video is not None:
        out["video"] = video.stats()
    if viewer is not None:
        out["viewer"] = viewer.stats()
    return out


def stats_snapshot(supervisor: Supervisor, modes: ModeMachine, loops: Loops, source, recorder=None) -> dict:
    """The counters now, copied, changing nothing (periodic reports: ``teleopit bench teleop --soak``).

    Per worker: ticks, late ticks, outputs, restarts, alive, the time of its last tick (``t_last``,
    monotonic s) and copies of its bounded latency / compute sample buffers (seconds, oldest first,
    at most :class:`LoopStats`' ``keep``). Plus the mode, the critical failure (or ``None``), XR
    channel counters, reference stale ticks, the robot link's stale/damping counts, policy steps and
    the recorder's message count. Callable from any thread while the runtime runs.
    """

    def copy(values) -> list[float]:
        for _ in range(10):  # a deque appended to by its loop during the copy raises; try again
            try:
                return list(values)
            except RuntimeError:
                continue
        return list(values)

    per_loop = {}
    for name, w in list(supervisor.workers.items()):
        st = w.stats
        per_loop[name] = {"ticks": st.ticks, "late": st.late, "outputs": st.outputs, "t_last": st.t_last,
                       "restarts": w.restarts, "alive": w.alive, "rate_hz": w.rate_hz,
                       "latency_s": copy(st.latency_s), "compute_s": copy(st.compute_s)}  # fmt: skip
    return {
        "t": time.monotonic(),
        "mode": modes.mode.value,
        "failure": supervisor.failure,
        "loops": per_loop,
        "xr": {"published": loops.xr.published, "overwritten": loops.xr.overwritten, **source.stats()},
        "reference_stale_ticks": loops.control.monitor.stale_ticks,
        "link": {
            "stale_commands": loops.link.stale_commands,
            "stale_ticks": loops.link.stale_ticks,
            "damping_ticks": loops.link.damping_ticks,
        },
        "policy_steps": loops.control.policy_steps,
        "recorder_messages": recorder.messages if recorder is not None else None,
    }
