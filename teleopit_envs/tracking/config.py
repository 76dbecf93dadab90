"""``G1TrackCfg``: every number of the tracking MDP, as frozen dataclasses (defaults = the paper's tables).

Where the paper is silent the reference implementation's value is used and marked "(reference)".
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

from teleopit_envs.overrides import apply_overrides
from teleopit_envs.tracking.adaptive import AdaptiveCfg

OrientationTermination = Literal["tilt", "geodesic", "gravity_z"]


@dataclass(frozen=True)
class RewardTerm:
    """r = weight * exp(-e / sigma^2) * dt."""

    sigma: float
    weight: float


@dataclass(frozen=True)
class RewardCfg:
    anchor_pos: RewardTerm = RewardTerm(0.3, 0.5)
    anchor_ori: RewardTerm = RewardTerm(0.4, 0.5)
    anchor_lin_vel: RewardTerm = RewardTerm(1.0, 1.0)
    anchor_ang_vel: RewardTerm = RewardTerm(3.0, 1.0)
    body_pos: RewardTerm = RewardTerm(0.3, 1.0)
    body_ori: RewardTerm = RewardTerm(0.4, 1.0)
    body_lin_vel: RewardTerm = RewardTerm(1.0, 1.0)
    body_ang_vel: RewardTerm = RewardTerm(3.14, 1.0)
    joint_pos: RewardTerm = RewardTerm(0.5, 1.0)
    joint_vel: RewardTerm = RewardTerm(3.0, 0.5)
    wrist_palm: RewardTerm = RewardTerm(0.12, 1.0)
    # Regularisation weights (also times dt).
    survival: float = 3.0
    action_rate: float = -0.5
    joint_limit: float = -10.0
    soft_limit_factor: float = 0.9
    self_collision: float = -0.1
    self_collision_force_n: float = 1.0
    ankle_acc: float = -2.5e-6
    #: Clip each step's total reward at >= this value (None = off, the paper). The cpu preset may use 0.
    clip_min: float | None = None

    def tracking_terms(self) -> dict[str, RewardTerm]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if isinstance(getattr(self, f.name), RewardTerm)}


@dataclass(frozen=True)
class NoiseCfg:
    """Uniform observation noise half-widths (training only)."""

    anchor_ori: float = 0.05
    joint_pos: float = 0.01
    joint_vel: float = 0.5
    base_ang_vel: float = 0.2
    projected_gravity: float = 0.05


@dataclass(frozen=True)
class TerminationCfg:
    anchor_height: float = 0.25
    anchor_ori: float = 1.0
    orientation_mode: OrientationTermination = "tilt"
    ee_height: float = 0.25

    def __post_init__(self) -> None:
        if self.orientation_mode not in ("tilt", "geodesic", "gravity_z"):
            raise ValueError(f"TerminationCfg.orientation_mode={self.orientation_mode!r}; valid: tilt, geodesic, gravity_z")


@dataclass(frozen=True)
class ResetCfg:
    """Reference state initialisation perturbations (half-widths, uniform)."""

    root_pos: tuple[float, float, float] = (0.05, 0.05, 0.01)
    root_rpy: tuple[float, float, float] = (0.1, 0.1, 0.2)
    root_lin_vel: tuple[float, float, float] = (0.5, 0.5, 0.2)  # = the push ranges
    root_ang_vel: tuple[float, float, float] = (0.52, 0.52, 0.78)
    joint_pos: float = 0.1


@dataclass(frozen=True)
class RandomizationCfg:
    friction: tuple[float, float] = (0.3, 1.6)
    torso_com_offset: tuple[float, float, float] = (0.025, 0.05, 0.05)
    pseudo_inertia_alpha: tuple[float, float] = (-0.1, 0.45)
    pseudo_inertia_bodies: tuple[str, ...] = ("torso_link", "left_wrist_yaw_link", "right_wrist_yaw_link")  # (reference)
    default_joint_offset: float = 0.01
    push_interval_s: tuple[float, float] = (4.0, 6.0)
    push_lin_vel: tuple[float, float, float] = (0.5, 0.5, 0.2)
    push_ang_vel: tuple[float, float, float] = (0.52, 0.52, 0.78)


MODELS = ("default", "with-hands", "twist2-xml")


@dataclass(frozen=True)
class G1TrackCfg:
    """The tracking task. ``eval=True`` switches off noise, randomisation, pushes and RSI perturbations."""

    rewards: RewardCfg = field(default_factory=RewardCfg)
    noise: NoiseCfg = field(default_factory=NoiseCfg)
    terminations: TerminationCfg = field(default_factory=TerminationCfg)
    reset: ResetCfg = field(default_factory=ResetCfg)
    randomization: RandomizationCfg = field(default_factory=RandomizationCfg)
    control_dt: float = 0.02
    physics_dt: float = 0.005
    episode_length_s: float = 10.0
    action_clip: float = 10.0  # (reference)
    history_length: int = 10
    rewind_keep_prob: float = 0.8
    rewind_s: tuple[float, float] = (0.5, 1.5)
    eval: bool = False
    #: First reset of a vector env starts episodes at random elapsed times (training only).
    randomize_initial_episode_time: bool = True
    nthread: int = 1
    #: The robot model: ``"default"`` (the G1 the policy trains on) or ``"with-hands"`` (the teleop
    #: simulation's G1: two dexterous hands on the wrists and the neck camera mount), for sim-to-sim checks.
    model: str = "default"
    #: A policy contract's actuation (:class:`teleopit_envs.tracking.contract.Actuation`); ``None``: the paper's
    #: position actuators. Set by :func:`teleopit_envs.tracking.contract.cfg_from_contract`.
    actuation: Any = None
    #: Failure-weighted start sampling (vector env only; ``teleopit_envs.tracking.adaptive``); off: the paper's.
    adaptive: AdaptiveCfg = field(default_factory=AdaptiveCfg)
    #: False: compile the G1 without its visual meshes (same dynamics; see ``SceneConfig.visual_meshes``).
    visual_meshes: bool = True

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"G1TrackCfg.model must be one of {MODELS}, got {self.model!r}")
        ratio = self.control_dt / self.physics_dt
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ValueError(f"G1TrackCfg.control_dt ({self.control_dt}) must be a multiple of physics_dt ({self.physics_dt})")
        if not 0.0 <= self.rewind_keep_prob <= 1.0:
            raise ValueError(f"G1TrackCfg.rewind_keep_prob must be in [0, 1], got {self.rewind_keep_prob}")
        if self.history_length < 1:
            raise ValueError(f"G1TrackCfg.history_length must be >= 1, got {self.history_length}")

    @property
    def decimation(self) -> int:
        return int(round(self.control_dt / self.physics_dt))

    @property
    def max_episode_steps(self) -> int:
        return int(round(self.episode_length_s / self.control_dt))

    def replace(self, **overrides: Any) -> G1TrackCfg:
        """A copy with fields replaced; nested fields as ``"rewards.survival"`` or ``rewards__survival``.

        The grammar is :mod:`teleopit_envs.overrides` (an unknown field raises its ``OverrideError``, a TypeError).
        """
        return apply_overrides(self, overrides)
