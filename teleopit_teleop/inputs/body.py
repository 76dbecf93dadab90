"""Which body skeleton a source's frames carry, and the runtime's body retargeter that follows it.

A source declares a :class:`BodySpec` (``XRSource.body_spec``): the body mapping
(``assets/body/*.toml``) that drives the G1 from its joints, the joint names of its
``XRFrame.body_joint_pos_w`` rows, the skeleton's rest pose (calibration) and, when the source knows it,
the actor's height. The PICO headset (and its replays) carry the SMPL 24 with ``pico_smpl``; a BVH
source carries its file's hierarchy with the mapping whose joints it has (``xsens``, ``lafan1``).

:class:`SourceBodyRetargeter` is what the runtime's control loop steps: it builds a
:class:`~teleopit_envs.body.BodyRetargeter` for the source's current spec, and rebuilds it when the
spec changes (a ``bvh-udp`` sender's header arrives or changes); frames whose joints do not match
the current spec are dropped and counted (``skeleton_mismatch``).

The view (neck yaw/pitch, :mod:`teleopit_teleop.vision`) compares the head's orientation with the
torso's in the joints' local frames; :func:`view_axes` gives those frames' forward and up axes for
a skeleton (``+Y``/``+Z`` for SMPL, the BVH axes turned to the rest facing for a BVH file).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from teleopit_envs.body.errors import BodyInputError
from teleopit_envs.body.frame import HumanFrame
from teleopit_envs.body.mapping import SkeletonMapping, available_mappings, load_mapping
from teleopit_envs.body.pico import smpl_rest_frame
from teleopit_envs.body.reference import G1Reference
from teleopit_envs.body.retargeter import BodyRetargeter, RetargetConfig, RetargetStats
from teleopit_envs.math import quat as qm

DEFAULT_HUMAN_HEIGHT_M = 1.70
"""Height used when neither the config nor the source gives one (the PICO default)."""

#: Shipped mappings never picked by :func:`detect_mapping` (they are chosen by their sources).
_NOT_DETECTED = ("pico_smpl", "g1_keypoints")


@dataclass(frozen=True, eq=False)
class BodySpec:
    """The skeleton of a source's body arrays.

    Attributes:
        mapping: body mapping, a name in ``assets/body`` or a ``.toml`` path.
        joint_names: the ``J`` joints of ``XRFrame.body_joint_pos_w`` / ``body_quat_w``, in order.
        rest: the skeleton's rest pose (all local rotations zero for BVH), for calibration.
        human_height: the actor's height (m) when the source knows it (a BVH rest pose), else ``None``.
        torso_joint: joint whose orientation the view compares the head with.
        head_joint: joint giving ``XRFrame.head_*`` for sources without a headset (empty: none).
        source: where the skeleton came from (messages).
    """

    mapping: str
    joint_names: tuple[str, ...]
    rest: HumanFrame
    human_height: float | None = None
    torso_joint: str = ""
    head_joint: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        if self.rest.joint_names != self.joint_names:
            raise BodyInputError(f"BodySpec({self.source}): rest pose joints differ from joint_names")
        for field in ("torso_joint", "head_joint"):
            name = getattr(self, field)
            if name and name not in self.joint_names:
                raise BodyInputError(
                    f"BodySpec({self.source}): {field}={name!r} is not a joint; joints: {', '.join(self.joint_names)}"
                )
        if self.human_height is not None and not (np.isfinite(self.human_height) and self.human_height > 0.3):
            raise BodyInputError(f"BodySpec({self.source}): human_height must be > 0.3 m, got {self.human_height}")

    @property
    def is_pico(self) -> bool:
        """The PICO SMPL body (frames without ``body_joint_names``)."""
        return self.mapping == "pico_smpl" and self.joint_names == pico_body_spec().joint_names

    def index(self, name: str) -> int:
        return self.joint_names.index(name)


@functools.cache
def pico_body_spec() -> BodySpec:
    """The PICO / XRoboToolkit body: SMPL 24, ``pico_smpl``, T-pose rest, torso ``spine3``."""
    rest = smpl_rest_frame()
    return BodySpec("pico_smpl", rest.joint_names, rest, None, "spine3", "", "PICO body")


def detect_mapping(joint_names: tuple[str, ...], where: str) -> str:
    """The shipped mapping whose joints ``joint_names`` has (``pico_smpl``/``g1_keypoints`` excluded).

    Raises:
        BodyInputError: no mapping fits, or several do (name one with ``mapping=NAME``).
    """
    fits = []
    for name in available_mappings():
        if name in _NOT_DETECTED:
            continue
        if all(j in joint_names for j in load_mapping(name).human_joints()):
            fits.append(name)
    if len(fits) == 1:
        return fits[0]
    shipped = ", ".join(n for n in available_mappings() if n not in _NOT_DETECTED)
    if not fits:
        raise BodyInputError(f"{where}: no shipped body mapping ({shipped}) fits the skeleton's joints "
                             f"({', '.join(joint_names)}); pass one with '?mapping=NAME_OR_TOML'")  # fmt: skip
    raise BodyInputError(f"{where}: several body mappings fit ({', '.join(fits)}); pick one with '?mapping=NAME'")


def torso_joint_of(mapping: SkeletonMapping) -> str:
    """The joint driving the mapping's ``torso`` task (else the root task's)."""
    for task in mapping.tasks:
        if task.name == "torso":
            return task.orientation_joint
    return mapping.root.orientation_joint


def head_joint_of(mapping: SkeletonMapping, joint_names: tuple[str, ...]) -> str:
    """The mapping's head joint, else a joint called ``Head`` (any case), else ``""``."""
    if mapping.head is not None and mapping.head.orientation_joint in joint_names:
        return mapping.head.orientation_joint
    return next((n for n in joint_names if n.lower() == "head"), "")


def view_axes(mapping: SkeletonMapping, rest: HumanFrame, torso_joint: str) -> tuple[np.ndarray, np.ndarray]:
    """Forward and up axes of the torso joint's local frame (what :class:`~teleopit_teleop.vision.ViewpointConfig` takes).

    ``calibration = "rest"``: the rest pose faces ``rest_forward`` (project frame) standing up, so
    ``f = R_rest^T fwd``, ``u = R_rest^T z``. ``"explicit"``: the torso task's ``rot_offset_wxyz`` ``A``
    takes the joint frame to a frame facing +X, Z up, so ``f = A x``, ``u = A z``.
    The head joint is assumed to share the torso's rest frame (true for BVH: every global rotation
    of the zero pose is the same) so that ``R_torso^T R_head`` is identity at rest.
    """
    if mapping.calibration == "rest":
        fwd = np.array(mapping.rest_forward, dtype=float)
        fwd[2] = 0.0
        if np.linalg.norm(fwd) < 1e-6:
            raise BodyInputError(f"{mapping.source}: rest_forward={mapping.rest_forward} has no horizontal part")
        q = rest.joint_quat_w[rest.index(torso_joint)]
        f = qm.apply_inverse(q, fwd / np.linalg.norm(fwd))
        u = qm.apply_inverse(q, np.array([0.0, 0.0, 1.0]))
    else:
        task = next((t for t in mapping.tasks if t.orientation_joint == torso_joint), mapping.root)
        a = np.asarray(task.rot_offset_wxyz, dtype=float)
        f, u = qm.apply(a, np.array([1.0, 0.0, 0.0])), qm.apply(a, np.array([0.0, 0.0, 1.0]))
    f = f / np.linalg.norm(f)
    u = u - (u @ f) * f
    return f, u / np.linalg.norm(u)


def resolve_height(config_height: float | None, spec: BodySpec) -> float:
    """``--human-height`` when given, else the source's measured height, else 1.70 m."""
    if config_height is not None:
        return float(config_height)
    return float(spec.human_height) if spec.human_height is not None else DEFAULT_HUMAN_HEIGHT_M


class SourceBodyRetargeter:
    """A :class:`~teleopit_envs.body.BodyRetargeter` for the skeleton the source carries now.

    Args:
        spec_of: returns the source's current :class:`BodySpec` (``None``: not known yet).
        human_height: the configured height (``None``: the source's, else 1.70 m).
        config: solver settings.
        on_switch: called with the new spec and mapping whenever a retargeter is (re)built.
    """

    def __init__(self, spec_of: Callable[[], BodySpec | None], human_height: float | None = None,
                 config: RetargetConfig | None = None,
                 on_switch: Callable[[BodySpec, SkeletonMapping], None] | None = None) -> None:  # fmt: skip
        self._spec_of = spec_of
        self.human_height_config = human_height
        self.config = config or RetargetConfig()
        self.on_switch = on_switch
        self.spec: BodySpec | None = None
        self.retargeter: BodyRetargeter | None = None
        self.human_height: float | None = None
        self.switches = 0
        self.skeleton_mismatch = 0
        self._last: G1Reference | None = None
        spec = spec_of()
        if spec is not None:
            self._build(spec)

    def _build(self, spec: BodySpec) -> None:
        mapping = load_mapping(spec.mapping)
        mapping.check_joints(spec.joint_names, spec.source or "body source")
        self.human_height = resolve_height(self.human_height_config, spec)
        self.retargeter = BodyRetargeter(mapping, self.human_height, spec.rest, self.config)
        self.spec = spec
        self.switches += 1
        if self.on_switch is not None:
            self.on_switch(spec, mapping)

    @property
    def mapping(self) -> SkeletonMapping | None:
        return None if self.retargeter is None else self.retargeter.mapping

    @property
    def stats(self) -> RetargetStats:
        """The current retargeter's counters (empty before the first skeleton)."""
        return self.retargeter.stats if self.retargeter is not None else RetargetStats()

    def step(self, frame: HumanFrame) -> G1Reference | None:
        """Retarget ``frame`` (the previous reference when it does not fit the current skeleton)."""
        spec = self._spec_of()
        if spec is not None and spec is not self.spec and spec.joint_names == frame.joint_names:
            self._build(spec)
            self._last = None
        if self.retargeter is None or self.spec is None or frame.joint_names != self.spec.joint_names:
            self.skeleton_mismatch += 1
            return self._last
        self._last = self.retargeter.step(frame)
        return self._last
