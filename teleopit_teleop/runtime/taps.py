"""The recording's taps (what each MCAP topic records, from where) and its worker.

Every tap is explicit: it reads a loop's latest-only output channel (``/robot/state``,
``/reference/action``, ``/camera/neck``), drains the event log (``/events``), or - for ``/xr/raw`` -
takes from a :class:`RawTap` subscribed to the source's public raw hook
(:meth:`~teleopit_teleop.inputs.source.XRSource.add_raw_listener`): any source that publishes
Unity-space messages through :meth:`~teleopit_teleop.inputs.source.XRSource.publish_unity` is recorded.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from teleopit_teleop.bridge.tracking import UnityTracking, encode_tracking
from teleopit_teleop.channels import LatestChannel
from teleopit_teleop.recording.loop import RecordingLoop
from teleopit_teleop.recording.mcap_writer import McapRecorder, RecorderConfig
from teleopit_teleop.recording.topics import (
    CAMERA_NECK,
    EVENTS,
    REFERENCE_ACTION,
    ROBOT_STATE,
    XR_RAW,
    compressed_image_msg,
    event_msg,
    reference_action_msg,
    robot_state_msg,
    xr_raw_msg,
)
from teleopit_teleop.runtime.config import TeleopError
from teleopit_teleop.runtime.modes import ModeMachine
from teleopit_teleop.runtime.workers import EventLog, Supervisor, Worker


class RawTap:
    """The newest raw tracking message of a source, taken at most once (latest only: the recorder runs at 30 Hz)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.latest: tuple[UnityTracking, int] | None = None
        self.offered = 0
        self._taken = 0

    def offer(self, tracking: UnityTracking, recv_ns: int) -> None:
        """The raw listener (called on the source's thread)."""
        with self._lock:
            self.latest = (tracking, recv_ns)
            self.offered += 1

    def take_msg(self) -> dict | None:
        """The ``/xr/raw`` message of the newest message not taken yet, or ``None``."""
        with self._lock:
            if self.latest is None or self._taken == self.offered:
                return None
            self._taken = self.offered
            tracking, _recv_ns = self.latest
        stamp = int(getattr(tracking, "timestamp_ns", 0) or 0)
        return xr_raw_msg(time.time_ns(), encode_tracking(tracking), stamp)


def reference_vector(body: LatestChannel, hands: LatestChannel, view: LatestChannel, open_hands: np.ndarray) -> np.ndarray | None:
    """The absolute 50-D reference row now: root pos 3, root quat 4, 29 body, hands, 2 neck.

    Args:
        body, hands, view: The control, hand and view loops' output channels.
        open_hands: The hands' open pose (before their first command).
    """
    cmd = body.latest()
    if cmd is None or cmd.value.ref_pose is None:
        return None
    pose = cmd.value.ref_pose
    hand = hands.latest()
    hand_q = hand.value if hand is not None else open_hands
    v = view.latest()
    neck = np.array([v.value.yaw, v.value.pitch]) if v is not None else np.zeros(2)
    return np.concatenate([pose.root_pos_w, pose.root_quat_w, pose.joint_pos, hand_q, neck])


def recording_taps(robot_state: LatestChannel, reference: Callable[[], np.ndarray | None], body: LatestChannel,
                   modes: ModeMachine, events: EventLog, raw: RawTap, camera: LatestChannel | None) -> dict:  # fmt: skip
    """Topic -> tap (a callable giving the message(s) to write now, or ``None``)."""

    def state():
        m = robot_state.latest()
        if m is None:
            return None
        meas = m.value
        return robot_state_msg(time.time_ns(), meas.state_vector(), meas.velocity_vector(), meas.root_pos_w,
                               meas.root_quat_w, modes.mode.value)  # fmt: skip

    def action():
        row = reference()
        return None if row is None else reference_action_msg(time.time_ns(), row, body.latest().value.fresh)

    def image():
        msg = camera.take() if camera is not None else None
        return None if msg is None else compressed_image_msg(time.time_ns(), msg.value)

    def logged():
        return [event_msg(t, kind, detail) for t, kind, detail in events.drain()]

    return {ROBOT_STATE: state, REFERENCE_ACTION: action, XR_RAW: raw.take_msg, EVENTS: logged, CAMERA_NECK: image}


class Recording:
    """The MCAP recorder and its non-critical ``recording`` worker at ``rate_hz``.

    The worker ends when the recorder is done (``done`` is set: the session is over) or failed (e.g.
    ENOSPC: ``recording_failed``; control goes on).
    """

    def __init__(self, path: str, duration_s: float | None, rate_hz: float, taps: dict, supervisor: Supervisor,
                 events: EventLog) -> None:  # fmt: skip
        try:
            self.recorder = McapRecorder(path, RecorderConfig(duration_s=duration_s))
        except OSError as exc:
            raise TeleopError(f"--record {path}: {exc}") from exc
        self.loop = RecordingLoop(self.recorder, taps, rate_hz)
        self.done = threading.Event()
        self.events = events
        self.worker = supervisor.add(Worker("recording", self._tick, rate_hz, critical=False))

    def _tick(self) -> None:
        rec = self.recorder
        if not rec.active:
            if rec.done:
                self.done.set()
            elif rec.failed:
                self.events.emit("recording_failed", str(rec.error))
            self.worker.finish()
            return
        t0, written = time.monotonic(), rec.messages
        self.loop.tick()
        if rec.messages > written:  # delivered: something was recorded
            self.worker.stats.output(time.monotonic() - t0)

    def close(self) -> None:
        """Write the last events, then finish the file."""
        if self.recorder.active:
            self.loop.tick()
        self.recorder.close()
