"""Wiring: the runtime's parts built and connected (robot, hand driver, source, channels, loops, their workers, camera).

:func:`build_loops` makes the XR channels (one per consumer), the loops of :mod:`.loops` and one
:class:`~.workers.Worker` each, connected explicitly: the XR capture feeds control, hands and view
(and the hand process's input); control feeds the robot link; the link's measurements feed control.
:class:`CameraFeed` is the neck camera's process and worker (sim only). Everything is returned, not
stored on a runtime: :class:`~.runtime.TeleopRuntime` holds what these give it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from teleopit_envs.hands.model import load_hand
from teleopit_envs.tracking.contract import ContractMismatchError, check_setup, paper_actuation, robot_xml_sha256
from teleopit_teleop.camera import CameraProcess
from teleopit_teleop.channels import LatestChannel
from teleopit_teleop.hands_driver import MockHandDriver, SimHandDriver
from teleopit_teleop.inputs.body import SourceBodyRetargeter, view_axes
from teleopit_teleop.robot import make_robot as make_robot_backend
from teleopit_teleop.robot.sim import SimRobot
from teleopit_teleop.robot.unitree import RobotBackendError
from teleopit_teleop.runtime.config import TeleopConfig, TeleopError
from teleopit_teleop.runtime.hand_process import HandProcess
from teleopit_teleop.runtime.heartbeat import check_child
from teleopit_teleop.runtime.loops import ControlLoop, HandLoop, HandProcessLoop, RobotLinkLoop, ViewLoop, XRCapture
from teleopit_teleop.runtime.modes import ModeMachine
from teleopit_teleop.runtime.policy_step import PROCESSOR_QUANTITIES
from teleopit_teleop.runtime.workers import EventLog, Supervisor, Worker
from teleopit_teleop.sources import SourceOptions
from teleopit_teleop.sources import make_source as make_source_from_spec
from teleopit_teleop.vision import ViewpointConfig, ViewpointController


def make_robot(config: TeleopConfig, policy):
    """The robot ``config.robot`` names (a torque-PD contract: the sim at its physics rate; refused on the G1)."""
    contract = getattr(policy, "contract", None)
    if contract is not None and contract.actuation.kind == "torque_pd":
        if config.robot == "g1":
            raise TeleopError(
                f"--policy {config.policy}: its contract's actuation is torque PD at "
                f"{1 / contract.physics_dt:g} Hz (TWIST2); the real-G1 link sends position PD "
                "targets: not supported, run it with --robot sim"
            )
        if config.robot == "sim":
            return SimRobot(
                config.hand,
                physics_dt=contract.physics_dt,
                actuation=contract.actuation,
                period_s=1.0 / config.robot_hz,
            )
    try:
        if config.robot == "g1":
            return make_robot_backend("g1", config.hand, net_iface=config.net_iface, domain_id=config.dds_domain)
        return make_robot_backend(config.robot, config.hand)
    except Exception as exc:
        if isinstance(exc, RobotBackendError):
            raise TeleopError(str(exc)) from exc
        raise


def check_contract(config: TeleopConfig, policy, robot) -> None:
    """Refuse a policy whose contract this runtime would run differently (rate, history, physics, model, actuation)."""
    contract = getattr(policy, "contract", None)
    if contract is None:
        return

    where = f"teleop runtime, --robot {config.robot}"
    kw: dict = {"control_dt": 1.0 / config.control_hz, "reference_quantities": PROCESSOR_QUANTITIES}
    if isinstance(robot, SimRobot):
        actuation = robot.actuation if robot.actuation is not None else paper_actuation()
        kw.update(physics_dt=robot.physics_dt, actuation=actuation)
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


def make_hand_driver(robot):
    """The sim's hand driver on the sim robot, else a mock one with the robot's hand joints."""
    if isinstance(robot, SimRobot):
        return SimHandDriver(robot)
    return MockHandDriver(robot.num_hand_joints)


def make_source(config: TeleopConfig):
    """The source ``config.input`` names (:func:`teleopit_teleop.sources.make_source`)."""
    c = config
    opts = SourceOptions(listen=c.listen, port=c.port, discovery=c.discovery, loop=True, transport=c.transport,
                         takeover=c.takeover, token=c.bridge_token)  # fmt: skip
    return make_source_from_spec(c.input, opts)


def hand_model_available(hand: str) -> bool:
    """Whether the hand's model files load (else the thread loop reports ``hands_unavailable`` and holds)."""
    try:
        load_hand(hand)
        return True
    except Exception:  # noqa: BLE001 - any missing file or bad config
        return False


@dataclass
class Loops:
    """The loops and the channels between them (:func:`build_loops`)."""

    xr: LatestChannel
    xr_hands: LatestChannel
    xr_view: LatestChannel
    retargeter: object
    capture: XRCapture
    control: ControlLoop
    view: ViewLoop
    link: RobotLinkLoop
    hands: HandLoop | HandProcessLoop
    hand_process: object | None = None


def build_loops(config: TeleopConfig, policy, robot, hand_driver, source, supervisor: Supervisor, events: EventLog,
                modes: ModeMachine) -> Loops:  # fmt: skip
    """The loops for one session, each on a worker added to ``supervisor`` (table in :mod:`.loops`)."""
    c = config
    xr, xr_hands, xr_view = LatestChannel("xr/control"), LatestChannel("xr/hands"), LatestChannel("xr/view")
    view = ViewLoop(xr_view, None, c.view_hz)  # type: ignore[arg-type]
    # The source says which skeleton its bodies carry (PICO: SMPL 24 + pico_smpl); rebuilt when that changes.
    retargeter = SourceBodyRetargeter(lambda: source.body_spec, c.human_height,
                                      on_switch=lambda spec, mapping: point_view(view, events, spec, mapping))  # fmt: skip
    capture = XRCapture(source, [xr, xr_hands, xr_view], None)  # type: ignore[arg-type]
    capture.stats = supervisor.add(Worker("xr_capture", capture.tick, None, critical=True)).stats
    control = ControlLoop(xr, LatestChannel("unused"), policy, retargeter, modes, events, None, c.freshness,  # type: ignore[arg-type]
                          c.auto_mocap_s, kp_ramp_s=c.safety.kp_ramp_s)  # fmt: skip
    if retargeter.spec is not None:
        point_view(view, events, retargeter.spec, retargeter.mapping)
    link = RobotLinkLoop(robot, control.out, view.out, modes, events, None, c.safety, supervisor.critical_failed)  # type: ignore[arg-type]
    control.robot_state = link.out
    link.hold_q = control.default_q.copy()  # the policy's default pose until its first command
    hand_process = None
    if c.hands_process and hand_driver.num_joints and hand_model_available(c.hand):
        hand_process = HandProcess(c.hand, hand_driver.num_joints, hand_driver.open_pose(), c.hands_hz)
        hands: HandLoop | HandProcessLoop = HandProcessLoop(hand_process, hand_driver, None, events)  # type: ignore[arg-type]
        capture.hooks.append(hand_process.submit)
    else:
        hands = HandLoop(xr_hands, hand_driver, c.hand, None, events, c.hands_hz)  # type: ignore[arg-type]
    for name, loop, rate, critical, setup in (
        ("robot_link", link, c.robot_hz, True, None),
        ("control", control, c.control_hz, True, None),
        ("hands", hands, None, False, hands.setup),
        ("view", view, None, False, None),
    ):
        loop.stats = supervisor.add(Worker(name, loop.tick, rate, critical, setup)).stats
    return Loops(xr, xr_hands, xr_view, retargeter, capture, control, view, link, hands, hand_process)


def point_view(view: ViewLoop, events: EventLog, spec, mapping) -> None:
    """Point the view at a new skeleton's torso joint and local axes (PICO keeps the defaults)."""
    if spec.is_pico:
        return

    f, u = view_axes(mapping, spec.rest, spec.torso_joint)
    view.controller = ViewpointController(ViewpointConfig(forward_axis=tuple(f), up_axis=tuple(u)))
    view.TORSO_JOINT = spec.index(spec.torso_joint)
    events.emit("body_skeleton", f"{spec.source}: mapping {spec.mapping}, {len(spec.joint_names)} joints")


@dataclass
class CameraFeed:
    """The neck camera (sim only): its process, and the frames its worker forwards.

    Each new JPEG goes to ``out`` (the recorder's ``/camera/neck``) and to every ``hooks`` callable
    ``(jpeg, stamp_ns)`` (the video sender).
    """

    camera: object
    out: LatestChannel = field(default_factory=lambda: LatestChannel("camera/neck"))
    hooks: list = field(default_factory=list)


def add_camera(robot, hand: str, supervisor: Supervisor, events: EventLog) -> CameraFeed:
    """The camera process on ``robot`` (a sim) and its non-critical ``camera`` worker at twice its rate."""
    cam = CameraProcess(robot.model.nq, hand)
    feed = CameraFeed(cam)

    def setup() -> None:
        if not cam.alive:
            cam.start()

    def tick() -> None:
        check_child("camera", cam.process, cam.heartbeat, events.emit)
        with robot.lock:
            q = robot.data.qpos.copy()
        cam.qpos.publish(q)
        frame = cam.latest_jpeg()
        if frame is not None:
            t0 = time.monotonic()
            feed.out.publish(frame[0], frame[1])
            for hook in feed.hooks:
                hook(frame[0], frame[1])
            worker.stats.output(time.monotonic() - t0)  # a frame delivered (the worker ticks at twice the rate)

    worker = supervisor.add(Worker("camera", tick, 2.0 * cam.config.rate_hz, critical=False, setup=setup))
    return feed
