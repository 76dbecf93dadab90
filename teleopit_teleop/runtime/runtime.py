"""``TeleopRuntime``: the live teleop runtime (``teleopit teleop``), wiring sources, loops, robot and recorder.

Start-up order: policy (fails first, with a clear message, when the file is missing), robot, body
retargeter, source, workers. :meth:`TeleopRuntime.run` returns when the duration is over, the recorder
finished, a critical worker died (after damping the robot) or :meth:`stop` was called.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from teleopit_teleop.channels import FreshnessConfig, LatestChannel, Stamped
from teleopit_teleop.runtime.heartbeat import check_child
from teleopit_teleop.runtime.loops import ControlLoop, HandLoop, HandProcessLoop, RobotLinkLoop, ViewLoop, XRCapture
from teleopit_teleop.runtime.modes import KEYS, Mode, ModeMachine
from teleopit_teleop.runtime.safety import SafetyConfig
from teleopit_teleop.runtime.workers import SWITCH_INTERVAL_S, EventLog, Supervisor, Worker

DEFAULT_POLICY = Path(__file__).resolve().parents[2] / "assets" / "policies" / "g1track_teleop.pt"
"""Our teleop policy: the shipped tracker fine-tuned on what a standing operator sends (docs/agents.md)."""
DEFAULT_SPEC = "default"
"""``--policy default``: in simulation TWIST2's released tracker when its ONNX is under the data root (it holds far
more held-out motion: assets/results/tracking_anchors, docs/policy_contract.md), else :data:`DEFAULT_POLICY`
(always on the real G1, whose link sends position-PD targets)."""


def resolve_policy(spec: str, robot: str = "sim") -> str:
    """``default`` -> ``twist2`` (simulated robot, its ONNX under the data root) or our teleop policy; others as given."""
    if spec != DEFAULT_SPEC:
        return spec
    if robot == "g1":
        return str(DEFAULT_POLICY)
    try:
        from teleopit_envs.paths import require_data
        from teleopit_envs.tracking.twist2 import ONNX_FILE

        require_data(ONNX_FILE)
        import onnxruntime  # noqa: F401  (the [teleop] extra installs it)

        return "twist2"
    except (FileNotFoundError, ImportError):
        return str(DEFAULT_POLICY)


def limit_threads() -> None:
    """One intra-op thread for torch and BLAS: the loops are the parallelism.

    With torch's default (one OpenMP thread per core) a 29-output MLP took ~100 ms per call here
    instead of 0.5 ms, its spinning threads competing with the other loops for the 2 cores.
    """
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:
        pass


class TeleopError(RuntimeError):
    """The runtime cannot start (missing policy, bad option); the message says what to do."""


@dataclass(frozen=True)
class TeleopConfig:
    """Runtime settings (the CLI's options).

    Attributes:
        input: Source spec (``replay:builtin``, ``replay:FILE[.bvh]``, ``pico``, ``bvh-udp[:PORT]``,
            ``xrobotoolkit``; :mod:`teleopit_teleop.sources`).
        robot: ``sim``, ``g1`` or ``fake``.
        policy: Tracking policy: an export (``.pt``/``.pt2``), ``twist2`` (TWIST2's released tracker, a TWIST2
            ``.onnx``), or ``default`` (:func:`resolve_policy`: ``twist2`` when the shared data has it, else ours).
        hand: Hand config on both wrists.
        record: MCAP output path, or ``None``.
        duration_s: Stop after this long (from the first recorded state with ``record``), ``None``: run until stopped.
        auto_mocap_s: Enter MOCAP this long after the Kp ramp when the reference is fresh (``None``: by button/key).
        control_hz, robot_hz, hands_hz, view_hz, record_hz: Loop rates.
        listen, port, discovery: Bridge settings for ``pico``.
        takeover, bridge_token: ``pico``: a second headset replaces the operator (else refused); shared
            token the headset's ``CONNECT`` must carry (``None``: off; :mod:`teleopit_teleop.bridge.server`).
        transport: Replay transport (``tcp``: over the real protocol on loopback; ``inproc``).
        keyboard: Read mode keys from stdin (when it is a terminal).
        camera: Render the neck camera in its own process (sim only; 320 x 240, 10 Hz).
        hands_process: Retarget the hands in their own process (else on a thread of this one).
        viewer, viewer_hz: Live viewer (``none``, ``meshcat``: browser, ``mujoco``: window) in its own
            process (:mod:`teleopit_teleop.viewer`), fed at ``viewer_hz``; non-critical.
        video, video_port: ``webrtc``: send the neck camera to the headset (:mod:`teleopit_teleop.video`,
            HTTP offer/answer on ``listen:video_port``); ``none``: do not.
        net_iface, dds_domain: ``--robot g1``: network interface wired to the robot and DDS domain
            (:mod:`teleopit_teleop.robot.unitree`).
    """

    input: str = "replay:builtin"
    robot: str = "sim"
    policy: str = DEFAULT_SPEC
    hand: str = "linkerhand_l6_right"
    record: str | None = None
    duration_s: float | None = None
    auto_mocap_s: float | None = 1.0
    control_hz: float = 50.0
    robot_hz: float = 200.0
    hands_hz: float = 60.0
    view_hz: float = 60.0
    record_hz: float = 30.0
    listen: str = "127.0.0.1"
    port: int = 63901
    discovery: bool = False
    takeover: bool = False
    bridge_token: str | None = None
    transport: str = "tcp"
    keyboard: bool = False
    human_height: float | None = None  # None: the source's (a BVH rest pose), else 1.70 m
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    freshness: FreshnessConfig = field(default_factory=FreshnessConfig)
    camera: bool = True
    hands_process: bool = True
    viewer: str = "none"
    viewer_hz: float = 30.0
    video: str = "none"
    video_port: int = 63902
    net_iface: str | None = None
    dds_domain: int = 0

    def __post_init__(self) -> None:
        if self.robot not in ("sim", "g1", "fake"):
            raise ValueError(f"TeleopConfig.robot={self.robot!r}; valid: sim, g1, fake")
        if self.viewer not in ("none", "meshcat", "mujoco"):
            raise ValueError(f"TeleopConfig.viewer={self.viewer!r}; valid: none, meshcat, mujoco")
        for name in ("control_hz", "robot_hz", "hands_hz", "view_hz", "record_hz", "viewer_hz"):
            if not getattr(self, name) > 0:
                raise ValueError(f"TeleopConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.duration_s is not None and not self.duration_s > 0:
            raise ValueError(f"TeleopConfig.duration_s must be > 0, got {self.duration_s}")
        if self.video not in ("none", "webrtc"):
            raise ValueError(f"TeleopConfig.video={self.video!r}; valid: none, webrtc")


def _hand_model_available(hand: str) -> bool:
    """Whether the hand's model files load (else the thread loop reports ``hands_unavailable`` and holds)."""
    try:
        from teleopit_envs.hands.model import load_hand

        load_hand(hand)
        return True
    except Exception:  # noqa: BLE001 - any missing file or bad config
        return False


def load_policy(path: str, robot: str = "sim"):
    """The tracking policy (a ``.pt``/``.pt2`` export, a TWIST2 ONNX, or ``twist2``), or :class:`TeleopError` naming what to do."""
    from teleopit_agents.policy import is_twist2_name
    from teleopit_agents.policy import load_policy as load_any

    path = resolve_policy(path, robot)
    p = Path(path)
    if is_twist2_name(path) or p.suffix == ".onnx":
        if path == "twist2-xml":
            raise TeleopError(
                "--policy twist2-xml is TWIST2 on its own MuJoCo model, a benchmark check only; "
                "the teleop sim is our G1 (g1_mjlab with hands): use --policy twist2"
            )
        try:
            return load_any(path)
        except Exception as exc:
            raise TeleopError(f"cannot load tracking policy {path}: {exc}") from exc
    if not p.exists():
        raise TeleopError(
            f"tracking policy {p} not found. Train one (`teleopit train`) and export it "
            f"(`teleopit export runs/g1track/checkpoint.pt --out assets/policies/g1track`), or pass --policy FILE.pt"
        )
    from teleopit_agents.policy import TrackingPolicy

    try:
        return TrackingPolicy.load(p)
    except Exception as exc:
        raise TeleopError(f"cannot load tracking policy {p}: {exc}") from exc


class TeleopRuntime:
    """Build and run everything for one session (see the module docstring)."""

    def __init__(self, config: TeleopConfig, policy=None, robot=None, hand_driver=None, source=None) -> None:
        self.config = config
        c = config
        self.events = EventLog()
        self.supervisor = Supervisor(self.events)
        self.modes = ModeMachine(self.events)
        self.policy = policy if policy is not None else load_policy(c.policy, c.robot)
        self.robot = robot if robot is not None else self._make_robot()
        self._check_contract()
        self.hand_driver = hand_driver if hand_driver is not None else self._make_hand_driver()
        self.source = source if source is not None else self._make_source()
        if hasattr(self.source, "add_event_listener"):  # bridge events (connected, refused, dropped...) -> /events
            self.source.add_event_listener(lambda ev: self.events.emit(f"bridge_{ev.kind}", ev.detail))
        self._raw: Stamped[dict] | None = None
        self._tap_raw()
        self.xr: LatestChannel = LatestChannel("xr/control")
        self.xr_hands: LatestChannel = LatestChannel("xr/hands")
        self.xr_view: LatestChannel = LatestChannel("xr/view")
        self.recorder = None
        self._recording_done = threading.Event()
        self._build_loops()
        self.exit_code = 0
        self.t_start = 0.0
        self.t_stop: float | None = None

    # ------------------------------------------------------------------ construction
    def _make_robot(self):
        from teleopit_teleop.robot import make_robot

        contract = getattr(self.policy, "contract", None)
        if contract is not None and contract.actuation.kind == "torque_pd":
            if self.config.robot == "g1":
                raise TeleopError(
                    f"--policy {self.config.policy}: its contract's actuation is torque PD at "
                    f"{1 / contract.physics_dt:g} Hz (TWIST2); the real-G1 link sends position PD "
                    "targets: not supported, run it with --robot sim"
                )
            if self.config.robot == "sim":
                from teleopit_teleop.robot.sim import SimRobot

                return SimRobot(
                    self.config.hand,
                    physics_dt=contract.physics_dt,
                    actuation=contract.actuation,
                    period_s=1.0 / self.config.robot_hz,
                )
        try:
            if self.config.robot == "g1":
                return make_robot("g1", self.config.hand, net_iface=self.config.net_iface, domain_id=self.config.dds_domain)
            return make_robot(self.config.robot, self.config.hand)
        except Exception as exc:
            from teleopit_teleop.robot.unitree import RobotBackendError

            if isinstance(exc, RobotBackendError):
                raise TeleopError(str(exc)) from exc
            raise

    def _check_contract(self) -> None:
        """Refuse a policy whose contract this runtime would run differently (rate, history, physics, model, actuation)."""
        contract = getattr(self.policy, "contract", None)
        if contract is None:
            return
        from teleopit_envs.tracking.contract import ContractMismatchError, check_setup, paper_actuation, robot_xml_sha256
        from teleopit_teleop.robot.sim import SimRobot
        from teleopit_teleop.runtime.policy_step import PROCESSOR_QUANTITIES

        where = f"teleop runtime, --robot {self.config.robot}"
        kw: dict = {"control_dt": 1.0 / self.config.control_hz, "reference_quantities": PROCESSOR_QUANTITIES}
        if isinstance(self.robot, SimRobot):
            actuation = self.robot.actuation if self.robot.actuation is not None else paper_actuation()
            kw.update(physics_dt=self.robot.physics_dt, actuation=actuation)
            if contract.robot.name != "g1_mjlab":
                raise TeleopError(
                    str(ContractMismatchError("robot.name", contract.robot.name, "g1_mjlab (the teleop sim G1)", where))
                )
            if contract.robot.xml_sha256 != "unchecked":
                kw["robot_xml_sha256"] = robot_xml_sha256("g1_mjlab")
        try:
            check_setup(contract, where, **kw)
        except ContractMismatchError as exc:
            raise TeleopError(str(exc)) from exc

    def _make_hand_driver(self):
        from teleopit_teleop.hands_driver import MockHandDriver, SimHandDriver
        from teleopit_teleop.robot.sim import SimRobot

        if isinstance(self.robot, SimRobot):
            return SimHandDriver(self.robot)
        return MockHandDriver(self.robot.num_hand_joints)

    def _make_source(self):
        from teleopit_teleop.sources import SourceOptions, make_source

        c = self.config
        opts = SourceOptions(listen=c.listen, port=c.port, discovery=c.discovery, loop=True, transport=c.transport,
                             takeover=c.takeover, token=c.bridge_token)  # fmt: skip
        return make_source(c.input, opts)

    def _tap_raw(self) -> None:
        """Keep the newest raw tracking JSON for ``/xr/raw`` (replays: wrap the publish hook before start)."""
        from teleopit_teleop.bridge.tracking import encode_tracking

        src = self.source
        original = src._publish_unity

        def publish(tracking, recv_ns: int) -> None:
            original(tracking, recv_ns)
            self._raw_tracking = (tracking, recv_ns)

        self._raw_tracking = None
        self._encode_tracking = encode_tracking
        src._publish_unity = publish  # ReplaySource binds it in start()
        server = getattr(src, "server", None)
        if server is not None and hasattr(server, "_on_tracking"):
            server._on_tracking = publish

    def _build_loops(self) -> None:
        from teleopit_teleop.inputs.body import SourceBodyRetargeter

        c, sup = self.config, self.supervisor
        # The source says which skeleton its bodies carry (PICO: SMPL 24 + pico_smpl); rebuilt when that changes.
        self.retargeter = SourceBodyRetargeter(lambda: self.source.body_spec, c.human_height, on_switch=self._on_body_switch)
        self.capture = XRCapture(self.source, [self.xr, self.xr_hands, self.xr_view], None)  # type: ignore[arg-type]
        w_xr = sup.add(Worker("xr_capture", lambda: self.capture.tick(), None, critical=True))
        self.capture.stats = w_xr.stats
        self.control = ControlLoop(
            self.xr,
            LatestChannel("unused"),
            self.policy,
            self.retargeter,
            self.modes,
            self.events,
            None,
            c.freshness,
            c.auto_mocap_s,
            kp_ramp_s=c.safety.kp_ramp_s,
        )  # type: ignore[arg-type]
        self.view = ViewLoop(self.xr_view, None, c.view_hz)  # type: ignore[arg-type]
        if self.retargeter.spec is not None:
            self._on_body_switch(self.retargeter.spec, self.retargeter.mapping)
        self.link = RobotLinkLoop(
            self.robot,
            self.control.out,
            self.view.out,
            self.modes,
            self.events,
            None,  # type: ignore[arg-type]
            c.safety,
            sup.critical_failed,
        )
        self.control.robot_state = self.link.out
        self.link.hold_q = self.control.default_q.copy()  # the policy's default pose until its first command
        self.hand_process = None
        if c.hands_process and self.hand_driver.num_joints and _hand_model_available(c.hand):
            from teleopit_teleop.runtime.hand_process import HandProcess

            self.hand_process = HandProcess(c.hand, self.hand_driver.num_joints, self.hand_driver.open_pose(), c.hands_hz)
            self.hands = HandProcessLoop(self.hand_process, self.hand_driver, None, self.events)  # type: ignore[arg-type]
            self.capture.hooks.append(self.hand_process.submit)
        else:
            self.hands = HandLoop(self.xr_hands, self.hand_driver, c.hand, None, self.events, c.hands_hz)  # type: ignore[arg-type]
        for name, loop, rate, critical, setup in (
            ("robot_link", self.link, c.robot_hz, True, None),
            ("control", self.control, c.control_hz, True, None),
            ("hands", self.hands, None, False, self.hands.setup),
            ("view", self.view, None, False, None),
        ):
            w = sup.add(Worker(name, loop.tick, rate, critical, setup))
            loop.stats = w.stats
        self.camera = None
        self.camera_out: LatestChannel = LatestChannel("camera/neck")
        self.camera_hooks: list = []  # called with (jpeg, stamp_ns) per new frame (the video sender)
        from teleopit_teleop.robot.sim import SimRobot

        if c.camera and isinstance(self.robot, SimRobot):
            self._add_camera()
        self.video = None
        if c.video != "none":
            from teleopit_teleop.video.worker import add_video

            self.video = add_video(self)
        self.viewer = None
        if c.viewer != "none":
            from teleopit_teleop.viewer.worker import add_viewer

            self.viewer = add_viewer(self)
        sup.failure_hooks.append(self.robot.damp)
        sup.failure_hooks.append(lambda: self.modes.force_damping("critical failure"))

    def _on_body_switch(self, spec, mapping) -> None:
        """Point the view at the new skeleton's torso joint and local axes (PICO keeps the defaults)."""
        view = getattr(self, "view", None)
        if view is None or spec.is_pico:
            return
        from teleopit_teleop.inputs.body import view_axes
        from teleopit_teleop.vision import ViewpointConfig, ViewpointController

        f, u = view_axes(mapping, spec.rest, spec.torso_joint)
        view.controller = ViewpointController(ViewpointConfig(forward_axis=tuple(f), up_axis=tuple(u)))
        view.TORSO_JOINT = spec.index(spec.torso_joint)
        self.events.emit("body_skeleton", f"{spec.source}: mapping {spec.mapping}, {len(spec.joint_names)} joints")

    def _add_camera(self) -> None:
        from teleopit_teleop.camera import CameraProcess

        robot = self.robot
        self.camera = CameraProcess(robot.model.nq, self.config.hand)
        cam = self.camera

        def setup() -> None:
            if not cam.alive:
                cam.start()

        def tick() -> None:
            check_child("camera", cam.process, cam.heartbeat, self.events.emit)
            with robot.lock:
                q = robot.data.qpos.copy()
            cam.qpos.publish(q)
            frame = cam.latest_jpeg()
            if frame is not None:
                t0 = time.monotonic()
                self.camera_out.publish(frame[0], frame[1])
                for hook in self.camera_hooks:
                    hook(frame[0], frame[1])
                w_cam.stats.output(time.monotonic() - t0)  # a frame delivered (the worker ticks at twice the rate)

        w_cam = self.supervisor.add(Worker("camera", tick, 2.0 * cam.config.rate_hz, critical=False, setup=setup))

    # ------------------------------------------------------------------ recording
    def _open_recorder(self) -> None:
        from teleopit_teleop.recording.mcap_writer import McapRecorder, RecorderConfig
        from teleopit_teleop.recording.topics import CAMERA_NECK, EVENTS, REFERENCE_ACTION, ROBOT_STATE, XR_RAW

        c = self.config
        try:
            self.recorder = McapRecorder(c.record, RecorderConfig(duration_s=c.duration_s))
        except OSError as exc:
            raise TeleopError(f"--record {c.record}: {exc}") from exc
        taps = {ROBOT_STATE: self._tap_state, REFERENCE_ACTION: self._tap_reference, XR_RAW: self._tap_xr, EVENTS: self._tap_events,
                CAMERA_NECK: self._tap_camera}  # fmt: skip
        from teleopit_teleop.recording.loop import RecordingLoop

        self.recording = RecordingLoop(self.recorder, taps, c.record_hz)

        def tick() -> None:
            if not self.recorder.active:
                if self.recorder.done:
                    self._recording_done.set()
                elif self.recorder.failed:  # e.g. ENOSPC: recording stops, control continues
                    self.events.emit("recording_failed", str(self.recorder.error))
                w_rec.finish()
                return
            self.recording.tick()

        w_rec = self.supervisor.add(Worker("recording", tick, c.record_hz, critical=False))

    def _tap_state(self):
        from teleopit_teleop.recording.topics import robot_state_msg

        m = self.link.out.latest()
        if m is None:
            return None
        meas = m.value
        return robot_state_msg(time.time_ns(), meas.state_vector(), meas.velocity_vector(), meas.root_pos_w, meas.root_quat_w,
                               self.modes.mode.value)  # fmt: skip

    def reference_vector(self) -> np.ndarray | None:
        """The absolute 50-D reference row now: root pos 3, root quat 4, 29 body, hands, 2 neck."""
        cmd = self.control.out.latest()
        if cmd is None or cmd.value.ref_pose is None:
            return None
        pose = cmd.value.ref_pose
        hands = self.hands.out.latest()
        hand_q = hands.value if hands is not None else self.hand_driver.open_pose()
        view = self.view.out.latest()
        neck = np.array([view.value.yaw, view.value.pitch]) if view is not None else np.zeros(2)
        return np.concatenate([pose.root_pos_w, pose.root_quat_w, pose.joint_pos, hand_q, neck])

    def _tap_reference(self):
        from teleopit_teleop.recording.topics import reference_action_msg

        row = self.reference_vector()
        if row is None:
            return None
        return reference_action_msg(time.time_ns(), row, self.control.out.latest().value.fresh)

    def _tap_xr(self):
        from teleopit_teleop.recording.topics import xr_raw_msg

        raw = self._raw_tracking
        if raw is None or raw is getattr(self, "_raw_written", None):
            return None
        self._raw_written = raw
        tracking, _recv_ns = raw
        return xr_raw_msg(time.time_ns(), self._encode_tracking(tracking), int(getattr(tracking, "timestamp_ns", 0) or 0))

    def _tap_camera(self):
        from teleopit_teleop.recording.topics import compressed_image_msg

        msg = self.camera_out.take()
        if msg is None:
            return None
        return compressed_image_msg(time.time_ns(), msg.value)

    def _tap_events(self):
        from teleopit_teleop.recording.topics import event_msg

        return [event_msg(t, kind, detail) for t, kind, detail in self.events.drain()]

    # ------------------------------------------------------------------ keyboard
    def _start_keyboard(self) -> None:
        import select

        def tick() -> None:
            ready, _, _ = select.select([sys.stdin], [], [], 0.1)
            if not ready:
                return
            line = sys.stdin.readline().strip().lower()
            if line == "q":
                self.supervisor.stop_requested.set()
            elif line in KEYS:
                self.modes.request(KEYS[line], "keyboard")

        self.supervisor.add(Worker("keyboard", tick, None, critical=False)).start()

    # ------------------------------------------------------------------ run
    def _warm_up(self, timeout_s: float = 20.0) -> None:
        """Start the helper processes and wait (bounded) until they are ready, before control starts."""
        helpers = []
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
        t0 = time.monotonic()
        while helpers and time.monotonic() - t0 < timeout_s:
            helpers = [(n, h) for n, h in helpers if not h.ready() and h.alive]
            time.sleep(0.02)
        for name, _ in helpers:
            self.events.emit("warm_up_timeout", f"{name} process not ready after {timeout_s:.0f} s; starting anyway")

    def start(self) -> None:
        limit_threads()
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        self._start_robot()
        self._warm_up()
        if self.config.record:
            self._open_recorder()
        try:
            self.source.start()
        except (OSError, ValueError) as exc:  # a UDP port in use, an SDK that cannot start: shut down cleanly
            self.stop()
            raise TeleopError(f"--input {self.config.input}: cannot start: {exc}") from exc
        self.t_start = time.monotonic()
        self.supervisor.start()
        if self.config.keyboard and sys.stdin.isatty():
            self._start_keyboard()
        self.events.emit("started", f"input={self.config.input} robot={self.config.robot}")

    def _start_robot(self) -> None:
        """Connect the robot (hardware: DDS, first state); a robot with ``start_damped`` starts in DAMPING."""
        from teleopit_teleop.robot.unitree import RobotBackendError

        try:
            self.robot.start()
        except RobotBackendError as exc:
            raise TeleopError(str(exc)) from exc
        self.link.publish_first()  # the state after connecting, not the one read at construction
        if getattr(self.robot, "start_damped", False):
            self.modes.force_damping(f"robot {self.config.robot} starts damped: STANDING (key s, button Y) ramps Kp in")

    def run(self, on_tick=None) -> int:
        """Start, supervise until done, stop. Returns the exit code (0 ok, 1 critical failure)."""
        self.start()
        try:
            while True:
                self.supervisor.poll()
                if self.supervisor.stop_requested.is_set():
                    break
                if self._recording_done.is_set():
                    break
                recording_ok = self.recorder is not None and not self.recorder.failed
                over = self.config.duration_s is not None and time.monotonic() - self.t_start >= self.config.duration_s
                if over and not recording_ok:
                    break
                if on_tick is not None:
                    on_tick(self)
                time.sleep(0.01)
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
        if self.recorder is not None:
            if self.recorder.active:
                self.recording.tick()  # the last events
            self.recorder.close()
        if self.video is not None:
            self.video.stop()
        if self.camera is not None:
            self.camera.close()
        if self.hand_process is not None:
            self.hand_process.close()
        if self.viewer is not None:
            self.viewer.close()
        self.robot.stop()

    def summary(self) -> dict:
        """Per-loop rates, latencies, counts; mode changes; failures."""
        out: dict = {"loops": {}, "events": self.events.kinds(), "mode": self.modes.mode.value,
                     "policy_steps": self.control.policy_steps, "failure": self.supervisor.failure}  # fmt: skip
        t_end = self.t_stop if self.t_stop is not None else time.monotonic()
        for name, w in self.supervisor.workers.items():  # rates over the whole run: what was delivered
            out["loops"][name] = {**w.stats.summary(w.rate_hz, t_end), "restarts": w.restarts, "stalls": w.stalls}
        out["reference_stale_ticks"] = self.control.monitor.stale_ticks
        out["xr"] = {"published": self.xr.published, "overwritten": self.xr.overwritten, **self.source.stats()}
        rt = self.retargeter
        out["body"] = {"mapping": rt.spec.mapping if rt.spec else None, "human_height": rt.human_height,
                       "frames_in": rt.stats.frames_in, "frames_out": rt.stats.frames_out,
                       "skeleton_mismatch": rt.skeleton_mismatch, "switches": rt.switches}  # fmt: skip
        if self.recorder is not None:
            out["recorder_error"] = getattr(self.recorder, "error", None)
        if self.camera is not None:
            out["camera"] = {
                "frames": self.camera.frames,
                "achieved_hz": self.camera.frames / (t_end - self.t_start) if t_end > self.t_start > 0 else 0.0,
                "target_hz": self.camera.config.rate_hz,
                "size": [self.camera.config.width, self.camera.config.height],
            }
        if self.video is not None:
            out["video"] = self.video.stats()
        if self.viewer is not None:
            out["viewer"] = self.viewer.stats()
        return out

    def stats_snapshot(self) -> dict:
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

        loops = {}
        for name, w in list(self.supervisor.workers.items()):
            st = w.stats
            loops[name] = {"ticks": st.ticks, "late": st.late, "outputs": st.outputs, "t_last": st.t_last,
                           "restarts": w.restarts, "alive": w.alive, "rate_hz": w.rate_hz,
                           "latency_s": copy(st.latency_s), "compute_s": copy(st.compute_s)}  # fmt: skip
        return {
            "t": time.monotonic(),
            "mode": self.modes.mode.value,
            "failure": self.supervisor.failure,
            "loops": loops,
            "xr": {"published": self.xr.published, "overwritten": self.xr.overwritten, **self.source.stats()},
            "reference_stale_ticks": self.control.monitor.stale_ticks,
            "link": {
                "stale_commands": self.link.stale_commands,
                "stale_ticks": self.link.stale_ticks,
                "damping_ticks": self.link.damping_ticks,
            },
            "policy_steps": self.control.policy_steps,
            "recorder_messages": self.recorder.messages if self.recorder is not None else None,
        }


def mode_names() -> list[str]:
    return [m.value for m in Mode]
