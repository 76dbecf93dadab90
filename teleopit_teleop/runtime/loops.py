"""The runtime's loops, one class each; :mod:`.wiring` connects them to workers and channels.

==================  ========  =========  ==============================================================
loop                rate      critical   does
==================  ========  =========  ==============================================================
``XRCapture``       arrival   yes        source channel -> one XR channel per consumer (+ hand process input)
``HandLoop``        <= 60 Hz  no         26 OpenXR joints -> MediaPipe 21 -> SLSQP -> hand driver
``ViewLoop``        <= 60 Hz  no         head vs torso (SMPL spine3) -> yaw/pitch command
``ControlLoop``     50 Hz     yes        body retargeting, ReferenceProcessor, modes, policy -> targets
``RobotLinkLoop``   200 Hz    yes        safety (Kp ramp, clip, velocity, fall) -> RobotLink
==================  ========  =========  ==============================================================

Hands and view wake on each new XR frame (at most at their rate), so their latency from arrival is
their compute time; the control loop is periodic (the policy's fixed 50 Hz), so its arrival-to-command
latency includes up to one period of waiting. Both are reported (``latency`` vs ``compute``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from teleopit_envs.body.pico import xr_frame_to_human
from teleopit_envs.hands import SlsqpRetargeter, SolverSettings
from teleopit_envs.hands.sides import side_hands
from teleopit_envs.robots import g1_constants as g1
from teleopit_teleop.channels import FreshnessConfig, FreshnessMonitor, LatestChannel, Stamped
from teleopit_teleop.reference_processor import ReferenceProcessor, RefPose, standing_pose
from teleopit_teleop.robot.base import JointCommand, RobotLink, RobotMeasurement
from teleopit_teleop.runtime.hand_process import HandRelax, pack_hands, retarget_row
from teleopit_teleop.runtime.heartbeat import check_child
from teleopit_teleop.runtime.modes import ButtonMapper, Entry, Mode, ModeMachine, Signal, Track, entry_actions, track
from teleopit_teleop.runtime.policy_step import make_policy_step
from teleopit_teleop.runtime.safety import KpRamp, SafetyConfig, SafetyMonitor, clip_targets
from teleopit_teleop.runtime.workers import EventLog, LoopStats
from teleopit_teleop.vision import ViewCommand, ViewpointController
from teleopit_teleop.xr_frame import XRFrame


@dataclass(frozen=True)
class BodyCommand:
    """What the control loop hands the robot link.

    Attributes:
        body_q: (29,) PD targets.
        mode: Mode that produced it.
        ref_pose: The (aligned) reference pose tracked, for ``/reference/action``.
        source_stamp_ns: Arrival stamp of the newest XR frame used (0: none).
        fresh: The reference was fresh.
    """

    body_q: np.ndarray
    mode: Mode
    ref_pose: RefPose | None
    source_stamp_ns: int
    fresh: bool


class XRCapture:
    """Forward the source's frames, as they arrive, into one latest-only channel per consumer.

    One channel each (not one shared) because a channel's "taken" mark is per channel: two
    consumers waiting on one channel would take frames from each other.
    """

    def __init__(self, source, outs: list[LatestChannel[XRFrame]], stats: LoopStats, hooks: list | None = None) -> None:
        self.source = source
        self.outs = outs
        self.stats = stats
        self.hooks = hooks or []  # (frame, stamp_ns) callables, e.g. the hand process's input

    def tick(self) -> None:
        msg = self.source.channel.wait(0.05)
        if msg is None:
            return
        t0 = time.monotonic()
        for out in self.outs:
            out.publish(msg.value, msg.stamp_ns)
        for hook in self.hooks:
            hook(msg.value, msg.stamp_ns)
        self.stats.output(time.monotonic() - t0, time.monotonic_ns() * 1e-9 - msg.stamp_ns * 1e-9)  # a frame delivered


class _PacedConsumer:
    """A loop that runs at most at ``1 / min_period`` on the newest unseen message of ``self.xr``.

    Subclasses set ``xr``, ``min_period``, ``_last_t`` (time of the last processed message) and ``_seq``.
    """

    xr: LatestChannel[XRFrame]
    min_period: float
    _last_t: float
    _seq: int

    def _next_message(self) -> Stamped | None:
        """Sleep out the rest of the period, then the newest message not seen yet (or None)."""
        wait = self._last_t + self.min_period - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        msg = self.xr.wait(0.1)
        if msg is None or msg.seq == self._seq:
            return None
        self._seq = msg.seq
        return msg


class HandLoop(_PacedConsumer):
    """Both hands on a thread: OpenXR 26 -> MediaPipe 21 -> wrist frame -> SLSQP on each side's model
    (:func:`teleopit_envs.hands.sides.side_hands`, as :mod:`.hand_process`) -> driver."""

    def __init__(self, xr: LatestChannel[XRFrame], driver, hand: str, stats: LoopStats, events: EventLog,
                 rate_hz: float = 60.0, max_iter: int = 12) -> None:  # fmt: skip
        self.xr, self.driver, self.hand, self.stats, self.events = xr, driver, hand, stats, events
        self.min_period = 1.0 / rate_hz
        self.max_iter = max_iter
        self.out: LatestChannel[np.ndarray] = LatestChannel("hands/cmd")
        self.q = driver.open_pose()
        self.relax = None  # HandRelax, built with the first command (its open pose is the driver's)
        self.retargeters: list | None = None
        self._last_t = 0.0
        self._seq = 0

    def setup(self) -> None:
        """(Re)build the retargeters (on every worker start)."""
        if self.driver.num_joints == 0:
            self.retargeters = []
            return
        try:
            settings = SolverSettings(max_iter=self.max_iter, output_ema=0.92)
            # left model, right model (the configured hand's mirror on the left wrist), as the hand process does
            self.retargeters = [SlsqpRetargeter(h, settings=settings) for h in side_hands(self.hand)]
        except Exception as exc:  # noqa: BLE001 - missing hand model files: hold the open pose
            self.retargeters = []
            self.events.emit("hands_unavailable", f"{self.hand}: {exc}")

    def tick(self) -> None:
        msg = self._next_message()
        if msg is None:
            return
        t0 = time.monotonic()
        self._last_t = t0
        row = pack_hands(msg.value)
        if self.retargeters:
            self.q = retarget_row(row, self.retargeters, self.q)
        if self.relax is None:
            self.relax = HandRelax(self.driver.open_pose())
        self.q = self.relax.step(self.q, row[156:158] > 0, t0)  # an inactive hand holds, then opens
        self.driver.send(self.q)
        self.out.publish(self.q.copy())
        self.stats.output(time.monotonic() - t0, time.monotonic_ns() * 1e-9 - msg.stamp_ns * 1e-9)


class HandProcessLoop:
    """Parent side of :mod:`.hand_process`: forward its commands to the driver; raise if it died or stalled
    (:func:`~.heartbeat.check_child`: a stalled child is killed; the worker's restart starts a new one)."""

    def __init__(self, process, driver, stats: LoopStats, events: EventLog) -> None:
        self.process, self.driver, self.stats, self.events = process, driver, stats, events
        self.out: LatestChannel[np.ndarray] = LatestChannel("hands/cmd")

    def setup(self) -> None:
        if not self.process.alive:
            self.process.start()

    def tick(self) -> None:
        time.sleep(0.002)
        check_child("hands", self.process.process, self.process.heartbeat, self.events.emit)
        msg = self.process.take()
        if msg is None:
            return
        t0 = time.monotonic()
        self.driver.send(msg.value)
        self.out.publish(msg.value.copy(), msg.stamp_ns)
        self.stats.output(time.monotonic() - t0, time.monotonic_ns() * 1e-9 - msg.stamp_ns * 1e-9)


class ViewLoop(_PacedConsumer):
    """Head orientation relative to the operator's torso (SMPL spine3) -> neck yaw/pitch."""

    TORSO_JOINT = 9  # SMPL spine3

    def __init__(self, xr: LatestChannel[XRFrame], stats: LoopStats, rate_hz: float = 60.0) -> None:
        self.xr, self.stats = xr, stats
        self.min_period = 1.0 / rate_hz
        self.controller = ViewpointController()
        self.out: LatestChannel[ViewCommand] = LatestChannel("view/cmd")
        self._last_t = 0.0
        self._seq = 0

    def tick(self) -> None:
        msg = self._next_message()
        if msg is None:
            return
        t0 = time.monotonic()
        dt = t0 - self._last_t if self._last_t else self.min_period
        self._last_t = t0
        f = msg.value
        if f.head_quat_w is None or f.body_quat_w is None:
            return
        cmd = self.controller.step(np.asarray(f.head_quat_w), np.asarray(f.body_quat_w[self.TORSO_JOINT]), dt)
        self.out.publish(cmd, msg.stamp_ns)
        self.stats.output(time.monotonic() - t0, time.monotonic_ns() * 1e-9 - msg.stamp_ns * 1e-9)


class ControlLoop:
    """Body retargeting + ReferenceProcessor + modes + tracking policy at 50 Hz."""

    def __init__(self, xr: LatestChannel[XRFrame], robot_state: LatestChannel[RobotMeasurement], policy, retargeter,
                 modes: ModeMachine, events: EventLog, stats: LoopStats, freshness: FreshnessConfig | None = None,
                 auto_mocap_s: float | None = None, stale_to_standing_s: float = 1.0, kp_ramp_s: float = 1.0) -> None:  # fmt: skip
        self.xr, self.robot_state, self.policy, self.retargeter = xr, robot_state, policy, retargeter
        self.modes, self.events, self.stats = modes, events, stats
        self.monitor = FreshnessMonitor(freshness)
        self.processor = ReferenceProcessor()
        self.buttons = ButtonMapper()
        self.out: LatestChannel[BodyCommand] = LatestChannel("body/cmd")
        # Observation, history and action -> targets come from the policy's contract (ours or TWIST2's).
        self.policy_step = make_policy_step(policy)
        self.default_q = self.policy_step.default_q.copy()
        self.action = np.zeros(g1.NUM_JOINTS)
        self.auto_mocap_s = auto_mocap_s
        self.stale_to_standing_s = stale_to_standing_s
        self.kp_ramp_s = kp_ramp_s
        self._standing: RefPose | None = None
        self._frozen: RefPose | None = None
        self._xr_seq = 0
        self._last_fresh_state = None
        self._stale_since: float | None = None
        self._control_since = time.monotonic()
        self._last_cmd: BodyCommand | None = None
        self.policy_steps = 0

    # ------------------------------------------------------------------ input
    def _ingest(self) -> Stamped[XRFrame] | None:
        msg = self.xr.latest()
        if msg is None or msg.seq == self._xr_seq:
            return msg
        self._xr_seq = msg.seq
        for mode in self.buttons.update(msg.value):
            self.modes.request(mode, "controller")
        human = xr_frame_to_human(msg.value)
        if human is not None:
            ref = self.retargeter.step(human)
            if ref is not None:
                self.processor.push(msg.stamp_ns * 1e-9, ref.root_pos_w, ref.root_quat_w, ref.joint_pos)
        return msg

    def _freshness(self, msg, now_ns: int) -> bool:
        fresh = self.monitor.update(msg, now_ns)
        state = self.monitor.state
        if state != self._last_fresh_state:
            self.events.emit("reference", state.value)
            self._last_fresh_state = state
        return fresh

    # ------------------------------------------------------------------ modes
    def _enter(self, old: Mode, new: Mode, meas: RobotMeasurement) -> None:
        actions = entry_actions(old, new)
        if Entry.REANCHOR in actions:
            self.processor.reanchor()
        if Entry.STAND_HERE in actions:
            self._standing = standing_pose(meas.root_pos_w, meas.root_quat_w)
        if Entry.RESET_POLICY in actions:
            self.policy_step.reset()
            self._control_since = time.monotonic()
        if Entry.FREEZE in actions:
            self._frozen = self.processor.last_pose

    def _auto_mocap(self, fresh: bool) -> None:
        if self.auto_mocap_s is None or self.modes.mode != Mode.STANDING or not fresh:
            return
        if time.monotonic() - self._control_since >= self.kp_ramp_s + self.auto_mocap_s:
            self.modes.request(Mode.MOCAP, "auto")
            self.auto_mocap_s = None  # once

    # ------------------------------------------------------------------ tick
    def tick(self) -> None:
        t0 = time.monotonic()
        now_ns = time.monotonic_ns()
        msg = self._ingest()
        fresh = self._freshness(msg, now_ns)
        state_msg = self.robot_state.latest()
        if state_msg is None:
            return
        meas = state_msg.value
        if self._standing is None:
            self._standing = standing_pose(meas.root_pos_w, meas.root_quat_w)
        self._auto_mocap(fresh)
        for old, new in self.modes.apply(fresh):
            self._enter(old, new, meas)
        mode = self.modes.mode
        now_s = now_ns * 1e-9
        plan = track(mode, fresh)
        if plan == Track.DAMP:
            self._publish(self.default_q.copy(), mode, self.processor.last_pose or self._standing, msg, False, t0)
            return
        if plan == Track.HOLD:
            self._stale_since = self._stale_since or t0
            if t0 - self._stale_since > self.stale_to_standing_s:
                self.modes.signal(Signal.STALE, "reference stale")
            if self._last_cmd is not None:  # hold the last safe command
                self._publish(self._last_cmd.body_q, mode, self._last_cmd.ref_pose, msg, False, t0)
            return
        if plan in (Track.OPERATOR, Track.ARMS):
            self._stale_since = None
        anchor = meas.body_pos_w[7], meas.body_quat_w[7]
        if plan == Track.OPERATOR:
            ref = self.processor.step(now_s, *anchor)
        elif plan == Track.ARMS:
            ref = self.processor.step(now_s, *anchor, legs_from=self._standing)
        elif plan == Track.FROZEN:
            ref = self.processor.step(now_s, override=self._frozen or self._standing)
        else:
            ref = self.processor.step(now_s, override=self._standing)
        if ref is None:
            ref = self.processor.step(now_s, override=self._standing)
        robot = meas.robot_state(self.action, self.default_q)
        action, targets = self.policy_step(robot, ref, self.action)
        if not np.all(np.isfinite(action)):
            raise FloatingPointError("policy returned non-finite actions")
        self.action = action
        self.policy_steps += 1
        self._publish(targets, mode, self.processor.last_pose, msg, fresh, t0)

    def _publish(self, q, mode, pose, msg, fresh, t0) -> None:
        stamp = msg.stamp_ns if msg is not None else 0
        cmd = BodyCommand(np.asarray(q, float), mode, pose, stamp, fresh)
        self._last_cmd = cmd if mode != Mode.DAMPING else self._last_cmd
        self.out.publish(cmd)
        self.stats.output(time.monotonic() - t0, time.monotonic_ns() * 1e-9 - stamp * 1e-9 if stamp and fresh else None)


class RobotLinkLoop:
    """The 200 Hz PD link: safety, then ``send``/``step``/``read`` on the :class:`RobotLink`."""

    def __init__(self, robot: RobotLink, body: LatestChannel[BodyCommand], view: LatestChannel[ViewCommand],
                 modes: ModeMachine, events: EventLog, stats: LoopStats, safety: SafetyConfig,
                 critical_failed) -> None:  # fmt: skip
        self.robot, self.body, self.view, self.modes, self.events, self.stats = robot, body, view, modes, events, stats
        self.safety = safety
        self.monitor = SafetyMonitor(safety)
        self.ramp = KpRamp(safety.kp_ramp_s)
        self.critical_failed = critical_failed
        self.out: LatestChannel[RobotMeasurement] = LatestChannel("robot/state")
        self.hold_q = g1.default_joint_pos()
        self.neck = np.zeros(2)
        self._was_damping = True
        self.damping_ticks = 0
        self.stale_commands = 0
        self.stale_ticks = 0  # measurements the robot reported stale
        self.publish_first()

    def publish_first(self) -> None:
        self.out.publish(self.robot.read())

    def tick(self) -> None:
        t = time.monotonic()
        last = self.out.latest()
        if last is not None and last.value.stale and self.modes.mode != Mode.DAMPING:
            self.modes.force_damping(f"robot state stale: {getattr(self.robot, 'stale_reason', '') or 'no fresh state'}")
        damping = self.critical_failed.is_set() or self.modes.mode == Mode.DAMPING
        if damping:
            self.robot.damp()
            self.ramp.stop()
            self._was_damping = True
            self.damping_ticks += 1
        else:
            if self._was_damping:
                self.ramp.restart(t)
                self.monitor.reset()
                self._was_damping = False
            msg = self.body.latest()
            if (
                msg is not None
                and msg.age_s(time.monotonic_ns()) <= self.safety.command_timeout_s
                and msg.value.mode != Mode.DAMPING
            ):
                self.hold_q = msg.value.body_q
            elif msg is not None:
                self.stale_commands += 1
            v = self.view.latest()
            if v is not None:
                self.neck = np.array([v.value.yaw, v.value.pitch])
            q = clip_targets(self.hold_q, self.robot.joint_lower, self.robot.joint_upper)
            self.robot.send(JointCommand(q, np.zeros(0), self.neck, self.ramp.scale(t)))
        self.robot.step()
        meas = self.robot.read()
        self.out.publish(meas)
        if meas.stale:
            self.stale_ticks += 1
            if not damping:
                self.robot.damp()
                self.modes.force_damping(f"robot state stale: {getattr(self.robot, 'stale_reason', '') or 'no fresh state'}")
        elif not damping:
            reason = self.monitor.check(meas.joint_vel, meas.body_pos_w[7], meas.body_quat_w[7])
            if reason is not None:
                self.robot.damp()
                self.modes.force_damping(reason)
        self.stats.output(time.monotonic() - t)
