"""The runtime's settings and policy: :class:`TeleopConfig` (the CLI's options), :func:`load_policy`, :class:`TeleopError`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import torch

from teleopit_agents.policy import TrackingPolicy, is_twist2_name
from teleopit_agents.policy import load_policy as load_any
from teleopit_envs.paths import require_data
from teleopit_envs.tracking.twist2 import ONNX_FILE
from teleopit_teleop.channels import FreshnessConfig
from teleopit_teleop.errors import TeleopitTeleopError
from teleopit_teleop.runtime.modes import Mode
from teleopit_teleop.runtime.safety import SafetyConfig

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
    torch.set_num_threads(1)
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:
        pass


class TeleopError(TeleopitTeleopError, RuntimeError):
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


def load_policy(path: str, robot: str = "sim"):
    """The tracking policy (a ``.pt``/``.pt2`` export, a TWIST2 ONNX, or ``twist2``), or :class:`TeleopError` naming what to do."""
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

    try:
        return TrackingPolicy.load(p)
    except Exception as exc:
        raise TeleopError(f"cannot load tracking policy {p}: {exc}") from exc


def mode_names() -> list[str]:
    return [m.value for m in Mode]
