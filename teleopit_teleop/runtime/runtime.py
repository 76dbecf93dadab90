"""``TeleopRuntime``: the live teleop runtime (``teleopit teleop``), one session from start to stop.

Start-up order: policy (fails first, with a clear message, when the file is missing), robot, body
retargeter, source, workers. :meth:`TeleopRuntime.run` returns when the duration is over, the recorder
finished, a critical worker died or stalled (after damping the robot) or :meth:`stop` was called.

The parts, one module each: :mod:`.config` (settings, policy loading), :mod:`.wiring` (robot, source,
channels, loops and their workers, camera), :mod:`.taps` (what the recording records, from where),
:mod:`.supervision` (warm-up, keyboard, the watching loop), :mod:`.reporting` (summary, snapshot).
This class holds them and orders start and stop.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from teleopit_teleop.robot.sim import SimRobot
from teleopit_teleop.robot.unitree import RobotBackendError
from teleopit_teleop.runtime.config import (
    DEFAULT_POLICY,
    DEFAULT_SPEC,
    TeleopConfig,
    TeleopError,
    limit_threads,
    load_policy,
    mode_names,
    resolve_policy,
)
from teleopit_teleop.runtime.modes import ModeMachine
from teleopit_teleop.runtime.reporting import stats_snapshot, summary
from teleopit_teleop.runtime.supervision import keyboard_worker, supervise, warm_up
from teleopit_teleop.runtime.taps import RawTap, Recording, recording_taps, reference_vector
from teleopit_teleop.runtime.wiring import (
    CameraFeed,
    add_camera,
    build_loops,
    check_contract,
    make_hand_driver,
    make_robot,
    make_source,
)
from teleopit_teleop.runtime.workers import SWITCH_INTERVAL_S, EventLog, Supervisor, Worker
from teleopit_teleop.video.sender import VideoConfig
from teleopit_teleop.video.worker import RATE_HZ, VideoUnavailable, VideoWorker
from teleopit_teleop.viewer.process import ViewerConfig, ViewerProcess
from teleopit_teleop.viewer.worker import ViewerWorker

__all__ = ["DEFAULT_POLICY", "DEFAULT_SPEC", "TeleopConfig", "TeleopError", "TeleopRuntime", "load_policy", "mode_names",
           "resolve_policy"]  # fmt: skip


class TeleopRuntime:
    """Build and run everything for one session (see the module docstring)."""

    def __init__(self, config: TeleopConfig, policy=None, robot=None, hand_driver=None, source=None) -> None:
        self.config = c = config
        self.events = EventLog()
        self.supervisor = Supervisor(self.events)
        self.modes = ModeMachine(self.events)
        self.policy = policy if policy is not None else load_policy(c.policy, c.robot)
        self.robot = robot if robot is not None else make_robot(c, self.policy)
        check_contract(c, self.policy, self.robot)
        self.hand_driver = hand_driver if hand_driver is not None else make_hand_driver(self.robot)
        self.source = source if source is not None else make_source(c)
        # The source's public hooks: its events (connected, refused, dropped...) -> /events, raw messages -> /xr/raw.
        self.raw_tap = RawTap()
        if hasattr(self.source, "add_event_listener"):
            self.source.add_event_listener(lambda ev: self.events.emit(f"bridge_{ev.kind}", ev.detail))
        if hasattr(self.source, "add_raw_listener"):
            self.source.add_raw_listener(self.raw_tap.offer)
        self.loops = build_loops(c, self.policy, self.robot, self.hand_driver, self.source, self.supervisor, self.events,
                                 self.modes)  # fmt: skip
        lp = self.loops
        self.xr, self.xr_hands, self.xr_view, self.retargeter = lp.xr, lp.xr_hands, lp.xr_view, lp.retargeter
        self.capture, self.control, self.view, self.link = lp.capture, lp.control, lp.view, lp.link
        self.hands, self.hand_process = lp.hands, lp.hand_process

        self.camera_feed: CameraFeed | None = None
        if c.camera and isinstance(self.robot, SimRobot):
            self.camera_feed = add_camera(self.robot, c.hand, self.supervisor, self.events)
        self.camera = self.camera_feed.camera if self.camera_feed is not None else None
        self.video = self._add_video() if c.video != "none" else None
        self.viewer = self._add_viewer() if c.viewer != "none" else None
        self.supervisor.failure_hooks.append(self.robot.damp)
        self.supervisor.failure_hooks.append(lambda: self.modes.force_damping("critical failure"))
        self.recording: Recording | None = None
        self.recorder = None
        self.exit_code = 0
        self.t_start = 0.0
        self.t_stop: float | None = None

    def _add_video(self):
        """The WebRTC sender of the neck camera and its non-critical ``video`` worker (:mod:`teleopit_teleop.video.worker`)."""
        c = self.config
        if self.camera_feed is None:
            raise TeleopError(f"--video {c.video} needs the neck camera: --robot sim with --camera on")
        arm_now = None if c.input == "pico" else "replay input: no headset to send StartReceivePcCamera"
        try:
            vw = VideoWorker(VideoConfig(host=c.listen, port=c.video_port), lambda: getattr(self.source, "server", None),
                             self.events.emit, arm_now)  # fmt: skip
        except VideoUnavailable as exc:
            raise TeleopError(f"--video {c.video}: {exc}") from exc
        self.camera_feed.hooks.append(vw.sender.offer_frame)
        self.supervisor.add(Worker("video", vw.tick, RATE_HZ, critical=False, setup=vw.setup))
        return vw.sender

    def _add_viewer(self):
        """The live viewer process and its non-critical ``viewer`` worker (:mod:`teleopit_teleop.viewer.worker`)."""
        c = self.config
        viewer = ViewerProcess(self.robot.num_hand_joints, c.hand, ViewerConfig(rate_hz=c.viewer_hz), kind=c.viewer)
        vw = ViewerWorker(viewer, self.link.out, self.reference_vector, self.events.emit)
        self.supervisor.add(Worker("viewer", vw.tick, c.viewer_hz, critical=False, setup=vw.setup))
        return viewer

    def reference_vector(self) -> np.ndarray | None:
        """The absolute 50-D reference row now: root pos 3, root quat 4, 29 body, hands, 2 neck."""
        return reference_vector(self.control.out, self.hands.out, self.view.out, self.hand_driver.open_pose())

    # ------------------------------------------------------------------ run
    def start(self) -> None:
        limit_threads()
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        self._start_robot()
        self._start_helpers()
        if self.config.record:
            camera_out = self.camera_feed.out if self.camera_feed is not None else None
            taps = recording_taps(self.link.out, self.reference_vector, self.control.out, self.modes, self.events,
                                  self.raw_tap, camera_out)  # fmt: skip
            c = self.config
            self.recording = Recording(c.record, c.duration_s, c.record_hz, taps, self.supervisor, self.events)
            self.recorder = self.recording.recorder
        try:
            self.source.start()
        except (OSError, ValueError) as exc:  # a UDP port in use, an SDK that cannot start: shut down cleanly
            self.stop()
            raise TeleopError(f"--input {self.config.input}: cannot start: {exc}") from exc
        self.t_start = time.monotonic()
        self.supervisor.start()
        if self.config.keyboard and sys.stdin.isatty():
            self.supervisor.add(keyboard_worker(self.modes, self.supervisor.stop_requested)).start()
        self.events.emit("started", f"input={self.config.input} robot={self.config.robot}")

    def _start_robot(self) -> None:
        """Connect the robot (hardware: DDS, first state); a robot with ``start_damped`` starts in DAMPING."""
        try:
            self.robot.start()
        except RobotBackendError as exc:
            raise TeleopError(str(exc)) from exc
        self.link.publish_first()  # the state after connecting, not the one read at construction
        if getattr(self.robot, "start_damped", False):
            self.modes.force_damping(f"robot {self.config.robot} starts damped: STANDING (key s, button Y) ramps Kp in")

    def _start_helpers(self, timeout_s: float = 20.0) -> None:
        """Start the helper processes and wait (bounded) until they are ready, before control starts."""
        helpers: list[tuple[str, object]] = []
        if self.viewer is not None:
            self.viewer.start()  # loads beside the others; never waited for (control does not wait on it)
        if self.hand_process is not None:
            self.hand_process.start()
            helpers.append(("hands", self.hand_process))
        if self.camera is not None:
            with self.robot.lock:
                self.camera.qpos.publish(self.robot.data.qpos.copy())
            self.camera.start()
            helpers.append(("camera", self.camera))
        warm_up(helpers, self.events, timeout_s)

    def _over(self) -> bool:
        """The session is over: the recorder finished, or the duration passed without a working recorder."""
        if self.recording is not None and self.recording.done.is_set():
            return True
        recording_ok = self.recorder is not None and not self.recorder.failed
        over = self.config.duration_s is not None and time.monotonic() - self.t_start >= self.config.duration_s
        return over and not recording_ok

    def run(self, on_tick=None) -> int:
        """Start, supervise until done, stop. Returns the exit code (0 ok, 1 critical failure)."""
        self.start()
        try:
            supervise(self.supervisor, self._over, (lambda: on_tick(self)) if on_tick is not None else None)
        except KeyboardInterrupt:
            self.events.emit("stopped", "keyboard interrupt")
        finally:
            self.stop()
        if self.supervisor.critical_failed.is_set():
            self.exit_code = 1
        return self.exit_code

    def stop(self) -> None:
        self.t_stop = time.monotonic() if self.t_stop is None else self.t_stop
        self.robot.damp()
        self.supervisor.stop()
        try:
            self.source.stop()
        except Exception as exc:  # noqa: BLE001 - stopping must finish
            self.events.emit("source_stop_failed", repr(exc))
        if self.recording is not None:
            self.recording.close()  # the last events first
        if self.video is not None:
            self.video.stop()
        if self.camera is not None:
            self.camera.close()
        if self.hand_process is not None:
            self.hand_process.close()
        if self.viewer is not None:
            self.viewer.close()
        self.robot.stop()

    # ------------------------------------------------------------------ reports
    def summary(self) -> dict:
        """Per-loop rates (delivered, over the whole run), latencies, counts; mode changes; failures."""
        t_end = self.t_stop if self.t_stop is not None else time.monotonic()
        return summary(self.supervisor, self.events, self.modes, self.loops, self.source, self.t_start, t_end,
                       self.recorder, self.camera, self.video, self.viewer)  # fmt: skip

    def stats_snapshot(self) -> dict:
        """The counters now (:func:`.reporting.stats_snapshot`); callable from any thread while the runtime runs."""
        return stats_snapshot(self.supervisor, self.modes, self.loops, self.source, self.recorder)
