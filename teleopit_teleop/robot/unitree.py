"""``--robot g1``: the Unitree G1 (29-DoF) over the Unitree SDK (``unitree_sdk2py``, DDS), behind :class:`RobotLink`.

Low-level control as the SDK's G1 example does it: ``ChannelFactoryInitialize(domain, iface)``, the
motion switcher released (``MotionSwitcherClient.ReleaseMode`` until ``CheckMode`` names no mode) so
the high-level controller lets go of the motors, ``rt/lowstate`` subscribed (``LowState_``, ~500 Hz),
``rt/lowcmd`` published (``LowCmd_``: ``mode_pr``, ``mode_machine`` echoed from the state, per motor
``mode``/``q``/``dq``/``kp``/``kd``/``tau``, then ``crc = CRC().Crc(cmd)``). Joints are mapped by name
(:mod:`teleopit_teleop.robot.unitree_map`).

One period of the runtime's 200 Hz link: :meth:`send` stores the targets (clipped to the joint
limits) and the Kp scale, :meth:`step` writes one ``LowCmd_``, :meth:`read` returns the newest
``LowState_`` as a :class:`RobotMeasurement`; a state older than ``stale_after_s`` (or one whose
``tick`` did not advance) is reported ``stale=True``, which the robot-link loop turns into DAMPING.
The damping command is ``kp = 0`` with the configured ``kd``; :meth:`damp` writes it at once (it is
also the critical-failure hook), :meth:`close` writes it for ``close_damping_s`` before closing.

The body poses the tracking observation needs come from forward kinematics of the bare G1 with the
pelvis orientation from the IMU quaternion and the pelvis height from the legs (the lower foot on the
ground); the pelvis linear velocity is not measured (zeros; the policy does not read it). Hands and
neck are not driven (the G1 has no neck; Dex3/Inspire hands use other topics).

The SDK is imported in :meth:`UnitreeG1Link.connect` only: importing this module never imports it
(its DDS participant joins multicast). Nothing here was run against a robot.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots.g1_kinematics import G1Kinematics, tracked_body_state_w
from teleopit_teleop.errors import TeleopitTeleopError
from teleopit_teleop.robot.base import JointCommand, RobotLink, RobotMeasurement
from teleopit_teleop.robot.unitree_map import NUM_MOTOR_SLOTS, motor_of_joint

SDK_PACKAGE = "unitree_sdk2py"
INSTALL_HINT = (
    "--robot g1 needs the Unitree SDK (Python package unitree_sdk2py): pip install cyclonedds==0.10.2 (needs a CycloneDDS 0.10.x build, "
    "CYCLONEDDS_HOME), then pip install -e unitree_sdk2_python from https://github.com/unitreerobotics/"
    "unitree_sdk2_python (not on PyPI; docs/teleop.md 'Real G1'). Use --robot sim for the simulated G1."
)
#: (attribute, module) of everything the adapter uses from the SDK.
SDK_API: tuple[tuple[str, str], ...] = (
    ("ChannelFactoryInitialize", "unitree_sdk2py.core.channel"),
    ("ChannelPublisher", "unitree_sdk2py.core.channel"),
    ("ChannelSubscriber", "unitree_sdk2py.core.channel"),
    ("unitree_hg_msg_dds__LowCmd_", "unitree_sdk2py.idl.default"),
    ("LowCmd_", "unitree_sdk2py.idl.unitree_hg.msg.dds_"),
    ("LowState_", "unitree_sdk2py.idl.unitree_hg.msg.dds_"),
    ("CRC", "unitree_sdk2py.utils.crc"),
    ("MotionSwitcherClient", "unitree_sdk2py.comm.motion_switcher.motion_switcher_client"),
)
LOWCMD_TOPIC = "rt/lowcmd"
LOWSTATE_TOPIC = "rt/lowstate"
MODE_PR = 0  # ankles/waist commanded as pitch/roll joints (the SDK's "PR"); 1 = "AB" (motor A/B)
MOTOR_ENABLE = 1


class RobotBackendError(TeleopitTeleopError, RuntimeError):
    """A robot backend cannot be used (missing SDK, no robot on the network, bad state)."""


def sdk_available() -> bool:
    """Whether ``unitree_sdk2py`` can be imported (found, not imported)."""
    if SDK_PACKAGE in sys.modules:
        return True
    try:
        return importlib.util.find_spec(SDK_PACKAGE) is not None
    except (ImportError, ValueError):
        return False


def import_sdk() -> SimpleNamespace:
    """The SDK objects of :data:`SDK_API` (this imports the SDK; DDS starts only at ``ChannelFactoryInitialize``).

    Raises:
        RobotBackendError: the SDK (or cyclonedds under it) is missing or lacks one of them.
    """
    out = {}
    for attr, module in SDK_API:
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            raise RobotBackendError(f"cannot import {module} ({exc}). {INSTALL_HINT}") from exc
        if not hasattr(mod, attr):
            raise RobotBackendError(f"{module} has no {attr}: unsupported unitree_sdk2py version. {INSTALL_HINT}")
        out[attr] = getattr(mod, attr)
    return SimpleNamespace(**out)


def _gains(name: str, value: tuple[float, ...] | None, default: np.ndarray, allow_zero: bool) -> np.ndarray:
    if value is None:
        return default.copy()
    arr = np.asarray(value, dtype=float)
    if arr.shape != (g1.NUM_JOINTS,):
        raise ValueError(f"UnitreeG1Config.{name}: need {g1.NUM_JOINTS} values (G1 model order), got shape {arr.shape}")
    bad = ~np.isfinite(arr) | (arr < 0 if allow_zero else arr <= 0)
    if bad.any():
        j = int(np.argmax(bad))
        raise ValueError(f"UnitreeG1Config.{name}[{j}] ({g1.JOINT_NAMES[j]}) = {arr[j]}: must be finite and "
                         f"{'>= 0' if allow_zero else '> 0'}")  # fmt: skip
    return arr


@dataclass(frozen=True)
class UnitreeG1Config:
    """Settings of the real G1 link.

    Attributes:
        net_iface: Network interface wired to the robot (e.g. ``enp3s0``; ``None``: the SDK's default).
        domain_id: DDS domain (0 on the robot).
        mode_pr: ``LowCmd_.mode_pr`` (0: PR, the joints of our model).
        kp, kd: (29,) gains in model order; ``None``: ``g1_constants`` (Kp = armature w^2, Kd = 2 zeta armature w).
        damping_kd: (29,) Kd of the damping command (kp 0); ``None``: ``kd``.
        stale_after_s: A LowState older than this (or with a repeated ``tick``) is stale -> DAMPING.
        connect_timeout_s: Wait this long for the first LowState in :meth:`UnitreeG1Link.connect`.
        release_motion_mode: Release the motion switcher's mode (the high-level controller) on connect.
        release_timeout_s, release_poll_s: Give up releasing after this long; poll period.
        close_damping_s: :meth:`UnitreeG1Link.close` writes the damping command for this long first.
        start_damped: The runtime starts in DAMPING (the operator enters STANDING: the Kp ramp).
    """

    net_iface: str | None = None
    domain_id: int = 0
    mode_pr: int = MODE_PR
    kp: tuple[float, ...] | None = None
    kd: tuple[float, ...] | None = None
    damping_kd: tuple[float, ...] | None = None
    stale_after_s: float = 0.05
    connect_timeout_s: float = 3.0
    release_motion_mode: bool = True
    release_timeout_s: float = 10.0
    release_poll_s: float = 1.0
    close_damping_s: float = 0.1
    start_damped: bool = True

    def __post_init__(self) -> None:
        if self.mode_pr not in (0, 1):
            raise ValueError(f"UnitreeG1Config.mode_pr={self.mode_pr}; valid: 0 (PR), 1 (AB)")
        if self.mode_pr != MODE_PR:
            raise ValueError("UnitreeG1Config.mode_pr=1 (AB): motor-space ankles are not supported; use 0 (PR)")
        if not 0 <= self.domain_id <= 232:
            raise ValueError(f"UnitreeG1Config.domain_id={self.domain_id}; valid: 0..232")
        if self.net_iface is not None and not self.net_iface.strip():
            raise ValueError("UnitreeG1Config.net_iface is empty; give the interface wired to the robot or None")
        for name in ("stale_after_s", "connect_timeout_s", "release_timeout_s", "release_poll_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"UnitreeG1Config.{name} must be > 0, got {getattr(self, name)}")
        if self.close_damping_s < 0:
            raise ValueError(f"UnitreeG1Config.close_damping_s must be >= 0, got {self.close_damping_s}")
        self.gains()  # validates kp, kd, damping_kd

    def gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(kp, kd, damping_kd), each (29,) in model order."""
        kd = _gains("kd", self.kd, g1.kd_array(), allow_zero=True)
        return _gains("kp", self.kp, g1.kp_array(), allow_zero=False), kd, _gains("damping_kd", self.damping_kd, kd, True)


@dataclass(frozen=True)
class LowStateSample:
    """One ``LowState_`` in model order, stamped on arrival (``recv_s``: the link's clock)."""

    recv_s: float
    tick: int
    mode_machine: int
    q: np.ndarray  # (29,)
    dq: np.ndarray
    tau: np.ndarray  # tau_est
    quat: np.ndarray  # (4,) w x y z, pelvis IMU
    gyro: np.ndarray  # (3,) rad/s, pelvis frame
    acc: np.ndarray  # (3,) m/s^2


class _Kinematics:
    """Tracked body poses and velocities of the bare G1 from joints + IMU, the pelvis height from the feet.

    The pelvis is put at the world's x = y = 0 with the IMU orientation; its height puts the lower foot at
    the height it has standing at the default pose (:data:`g1_constants.DEFAULT_ROOT_HEIGHT`); its linear
    velocity is not measured (0). Poses and velocities: :class:`~teleopit_envs.robots.g1_kinematics.G1Kinematics`.
    """

    def __init__(self) -> None:
        self.kin = G1Kinematics()
        self.feet = np.array([self.kin.model.body(n).id for n in g1.FEET_BODIES])
        self.joint_range = self.kin.idx.joint_range.copy()
        # foot height when standing at the default pose with the pelvis at DEFAULT_ROOT_HEIGHT
        self._foot_rel_z0 = g1.DEFAULT_ROOT_HEIGHT + self._lowest_foot_z(g1.default_joint_pos(), _IDENTITY)

    def _lowest_foot_z(self, q: np.ndarray, quat: np.ndarray) -> float:
        """World height of the lower foot body's origin with the pelvis at the origin."""
        return float(self.kin.set_pose(np.zeros(3), quat, q).xpos[self.feet, 2].min())

    def __call__(self, q, dq, quat, gyro, root_z: float | None = None):
        """``(body_pos_w (14, 3), body_quat_w (14, 4), body_lin_vel_w (14, 3), body_ang_vel_w (14, 3), root_pos_w (3,))``.

        ``gyro`` is the pelvis angular velocity in the pelvis frame (the free joint's ``qvel[3:6]``).
        """
        if root_z is None:  # the lower foot on the ground, standing height of the feet as at the default pose
            root_z = self._foot_rel_z0 - self._lowest_foot_z(q, quat)
        root = np.array([0.0, 0.0, root_z])
        d = self.kin.set_state(root, quat, q, np.zeros(3), gyro, dq)
        pos, bquat, lin, ang = tracked_body_state_w(d, self.kin.idx)
        return pos, bquat, lin, ang, root


_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


class UnitreeG1Link(RobotLink):
    """The real G1 (see the module docstring).

    Args:
        config: Link settings.
        clock: Monotonic clock (s) for the freshness check (tests pass their own).
    """

    hand_joint_names: tuple[str, ...] = ()

    def __init__(self, config: UnitreeG1Config | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config or UnitreeG1Config()
        self.start_damped = self.config.start_damped
        self._clock = clock
        self.kp, self.kd, self.damping_kd = self.config.gains()
        self.motor_of_joint = motor_of_joint()
        self.fk = _Kinematics()
        self.joint_lower, self.joint_upper = self.fk.joint_range[:, 0].copy(), self.fk.joint_range[:, 1].copy()
        self.hand_lower = self.hand_upper = np.zeros(0)
        self._lock = threading.Lock()  # the newest state (written on the DDS thread)
        self._cmd_lock = threading.Lock()  # the command (the loop and the failure hook); never held with _lock
        self._state: LowStateSample | None = None
        self.states_received = 0
        self.states_repeated = 0
        self.commands_written = 0
        self.target_q = g1.default_joint_pos()
        self.kp_scale = 0.0
        self.damping = True
        self._written_since_step = False
        self._sdk: SimpleNamespace | None = None
        self._pub = self._sub = self._cmd = self._crc = None
        self.connected = False
        self.stale_reason = "no LowState received yet"
        self.close_errors: list[str] = []

    # ------------------------------------------------------------------ connection
    def start(self) -> None:
        self.connect()

    def stop(self) -> None:
        self.close()

    def connect(self) -> None:
        """Initialise DDS on ``net_iface``, release the motion mode, open the channels, wait for a LowState, damp.

        Raises:
            RobotBackendError: no SDK, the mode not released, or no LowState within ``connect_timeout_s``.
        """
        if self.connected:
            return
        c = self.config
        sdk = self._sdk = import_sdk()
        sdk.ChannelFactoryInitialize(c.domain_id, c.net_iface)
        if c.release_motion_mode:
            self._release_motion_mode(sdk)
        self._cmd = sdk.unitree_hg_msg_dds__LowCmd_()
        self._crc = sdk.CRC()
        self._pub = sdk.ChannelPublisher(LOWCMD_TOPIC, sdk.LowCmd_)
        self._pub.Init()
        self._sub = sdk.ChannelSubscriber(LOWSTATE_TOPIC, sdk.LowState_)
        self._sub.Init(self.on_low_state, 10)
        t0 = time.monotonic()
        while self._state is None and time.monotonic() - t0 < c.connect_timeout_s:
            time.sleep(0.005)
        if self._state is None:
            self._close_channels()
            raise RobotBackendError(
                f"--robot g1: no {LOWSTATE_TOPIC} message within {c.connect_timeout_s:.1f} s on interface "
                f"{c.net_iface or '(SDK default)'} domain {c.domain_id}: is the robot on, wired to this interface "
                "(192.168.123.x), and is --net-iface right?"
            )
        self.connected = True
        self.damp()  # damping first

    def _release_motion_mode(self, sdk: SimpleNamespace) -> None:
        c = self.config
        msc = sdk.MotionSwitcherClient()
        msc.SetTimeout(5.0)
        msc.Init()
        t0 = time.monotonic()
        while True:
            _code, result = msc.CheckMode()
            name = (result or {}).get("name", "") if isinstance(result, dict) else ""
            if not name:
                return
            if time.monotonic() - t0 > c.release_timeout_s:
                raise RobotBackendError(
                    f"--robot g1: the motion switcher still runs mode {name!r} after {c.release_timeout_s:.0f} s of "
                    "ReleaseMode; put the robot in debug mode (damping, then L2+R2 on the remote) and retry"
                )
            msc.ReleaseMode()
            time.sleep(c.release_poll_s)

    def close(self) -> None:
        """Write the damping command for ``close_damping_s``, then close the channels (the robot stays damped)."""
        if not self.connected:
            return
        n = max(1, round(self.config.close_damping_s / self.period_s))
        for i in range(n):
            self.damp()
            if i + 1 < n:
                time.sleep(self.period_s)
        self._close_channels()
        self.connected = False

    def _close_channels(self) -> None:
        for ch in (self._sub, self._pub):
            close = getattr(ch, "Close", None)
            if close is not None:
                try:
                    close()
                except Exception as exc:  # noqa: BLE001 - closing must finish
                    self.close_errors.append(repr(exc))
        self._pub = self._sub = None

    # ------------------------------------------------------------------ state
    def on_low_state(self, msg) -> None:
        """``rt/lowstate`` handler (DDS thread): keep the newest state in model order."""
        now = self._clock()
        ms = msg.motor_state
        idx = self.motor_of_joint
        q = np.array([ms[i].q for i in idx], dtype=float)
        dq = np.array([ms[i].dq for i in idx], dtype=float)
        tau = np.array([ms[i].tau_est for i in idx], dtype=float)
        imu = msg.imu_state
        tick = int(msg.tick)
        with self._lock:
            prev = self._state
            self.states_received += 1
            if prev is not None and tick == prev.tick:
                self.states_repeated += 1  # a frozen publisher: keep the old arrival time
                return
            self._state = LowStateSample(
                recv_s=now, tick=tick, mode_machine=int(msg.mode_machine), q=q, dq=dq, tau=tau,
                quat=np.asarray(imu.quaternion, dtype=float), gyro=np.asarray(imu.gyroscope, dtype=float),
                acc=np.asarray(imu.accelerometer, dtype=float),
            )  # fmt: skip

    def latest_state(self) -> LowStateSample | None:
        with self._lock:
            return self._state

    def is_stale(self) -> bool:
        """Whether the newest LowState is missing or older than ``stale_after_s`` (sets :attr:`stale_reason`)."""
        s = self.latest_state()
        if s is None:
            self.stale_reason = "no LowState received yet"
            return True
        age = self._clock() - s.recv_s
        if age > self.config.stale_after_s:
            self.stale_reason = f"LowState {age * 1e3:.0f} ms old (tick {s.tick}) > {self.config.stale_after_s * 1e3:.0f} ms"
            return True
        self.stale_reason = ""
        return False

    def read(self) -> RobotMeasurement:
        s = self.latest_state()
        stale = self.is_stale()
        if s is None:
            q, dq, quat, gyro = g1.default_joint_pos(), np.zeros(29), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
            t = self._clock()
        else:
            q, dq, gyro, t = s.q, s.dq, s.gyro, s.recv_s
            n = float(np.linalg.norm(s.quat))
            quat = s.quat / n if n > 0.5 else np.array([1.0, 0.0, 0.0, 0.0])
            stale = stale or n <= 0.5
            if n <= 0.5:
                self.stale_reason = f"LowState IMU quaternion has norm {n:.2f}"
        pos, bquat, lin, ang, root = self.fk(q, dq, quat, gyro)
        return RobotMeasurement(
            time_s=float(t), joint_pos=q.copy(), joint_vel=dq.copy(), hand_pos=np.zeros(0), neck_pos=np.zeros(2),
            root_pos_w=root, root_quat_w=quat.copy(), body_pos_w=pos, body_quat_w=bquat, body_lin_vel_w=lin,
            body_ang_vel_w=ang, base_ang_vel_b=gyro.copy(), base_lin_vel_b=np.zeros(3), stale=stale,
        )  # fmt: skip

    # ------------------------------------------------------------------ commands
    def send(self, command: JointCommand) -> None:
        q = np.asarray(command.body_q, dtype=float)
        if q.shape != (g1.NUM_JOINTS,) or not np.all(np.isfinite(q)):
            raise ValueError(f"UnitreeG1Link.send: body_q must be 29 finite values, got shape {q.shape}")
        with self._cmd_lock:
            self.target_q = np.clip(q, self.joint_lower, self.joint_upper)
            self.kp_scale = float(np.clip(command.kp_scale, 0.0, 1.0))
            self.damping = False
            self._written_since_step = False  # a new command: the next step writes it

    def damp(self) -> None:
        """Kp 0 with ``damping_kd`` at once (written now when connected)."""
        with self._cmd_lock:
            self.damping = True
            self.kp_scale = 0.0
        if self.connected:
            self._write(damping=True)
            self._written_since_step = True

    def step(self) -> None:
        """Write this period's LowCmd (none if :meth:`damp` already wrote one since the last step)."""
        if not self.connected:
            raise RobotBackendError("UnitreeG1Link.step before connect(): the runtime calls start() first")
        if self._written_since_step:
            self._written_since_step = False
            return
        self._write(damping=self.damping)

    def _write(self, damping: bool) -> None:
        s = self.latest_state()
        with self._cmd_lock:
            cmd, pub = self._cmd, self._pub
            if cmd is None or pub is None:
                return
            if damping:
                q = s.q if s is not None else self.target_q
                kp, kd = np.zeros(g1.NUM_JOINTS), self.damping_kd
            else:
                q, kp, kd = self.target_q, self.kp * self.kp_scale, self.kd
            cmd.mode_pr = self.config.mode_pr
            cmd.mode_machine = s.mode_machine if s is not None else 0
            for j, i in enumerate(self.motor_of_joint):
                mc = cmd.motor_cmd[i]
                mc.mode = MOTOR_ENABLE
                mc.q = float(q[j])
                mc.dq = 0.0
                mc.tau = 0.0
                mc.kp = float(kp[j])
                mc.kd = float(kd[j])
            cmd.crc = self._crc.Crc(cmd)
            pub.Write(cmd)
            self.commands_written += 1


def make_unitree_g1(hand: str | None = None, net_iface: str | None = None, domain_id: int = 0,
                    **options: object) -> UnitreeG1Link:  # fmt: skip
    """The real G1 link (not connected: the runtime's ``start`` connects). ``hand`` is ignored (no hand driver).

    Raises:
        RobotBackendError: ``unitree_sdk2py`` cannot be found.
    """
    del hand
    if not sdk_available():
        raise RobotBackendError(INSTALL_HINT)
    return UnitreeG1Link(UnitreeG1Config(net_iface=net_iface, domain_id=domain_id, **options))  # type: ignore[arg-type]


__all__ = ["NUM_MOTOR_SLOTS", "LowStateSample", "RobotBackendError", "UnitreeG1Config", "UnitreeG1Link", "make_unitree_g1"]
