"""Per-skeleton mapping configs (``assets/body/*.toml``): which human joint drives which G1 body.

A mapping file names the source skeleton's conventions (up axis, units, root), how the
joint-frame offsets are calibrated, and one ``[[task]]`` per G1 frame task::

    [[task]]
    robot = "left_elbow_link"      # G1 body
    human = "LeftElbow"            # human joint giving the target
    parent = "left_shoulder"       # task whose target this one's scaled segment hangs from
    scale = 0.59                   # robot / human segment length at nominal_height
    position_weight = 5.0
    orientation_weight = 5.0

Target of task j (``s = scale_j * nominal_height / human_height``, root: the ``parent``-less task)::

    P_root = s_root p_root,   P_j = P_parent + s_j (p_j - p_parent),   R_j = q_j * C_j

with ``C_j`` the calibrated offset (:mod:`teleopit_envs.body.calibration`).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from teleopit_envs.body.errors import BodyInputError
from teleopit_envs.paths import ASSETS_DIR

BODY_ASSETS = ASSETS_DIR / "body"
_CALIBRATIONS = ("rest", "explicit")


@dataclass(frozen=True)
class TaskMapping:
    """One frame task: a G1 body (plus an offset point on it) driven by a human joint.

    Attributes:
        name: task name (unique in the mapping).
        robot: G1 body name.
        human: human joint giving the position (and, by default, the orientation).
        human_orientation: joint giving the orientation instead (e.g. the toe for a foot).
        parent: name of the task this segment hangs from; empty for the root task.
        scale: robot / human segment length at the nominal height.
        position_weight: mink position cost (0: orientation only).
        orientation_weight: mink orientation cost.
        robot_offset: (3,) target point in the robot body frame (m).
        rot_offset_wxyz: explicit calibration offset (``calibration = "explicit"``).
    """

    name: str
    robot: str
    human: str
    human_orientation: str = ""
    parent: str = ""
    scale: float = 1.0
    position_weight: float = 1.0
    orientation_weight: float = 1.0
    robot_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rot_offset_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    @property
    def orientation_joint(self) -> str:
        return self.human_orientation or self.human


@dataclass(frozen=True)
class SkeletonMapping:
    """A source skeleton's mapping onto the G1.

    Attributes:
        name: mapping name (file stem).
        up_axis: the source's up axis for BVH files (``"y"`` or ``"z"``).
        unit_scale: metres per source unit.
        nominal_height: human height (m) the task scales were set for.
        calibration: ``"rest"`` (offsets from the source's rest pose) or ``"explicit"``.
        rest_forward: (3,) facing of the rest pose in source coordinates (``"rest"`` only).
        robot_rest_joints: G1 joint angles (rad) matching the human rest pose; others 0.
        tasks: the frame tasks; exactly one has no parent (the root task).
        head: an orientation-only task on the ``head`` site of the torso (or ``None``).
        source: the file it came from.
    """

    name: str
    up_axis: str
    unit_scale: float
    nominal_height: float
    calibration: str
    rest_forward: tuple[float, float, float]
    robot_rest_joints: dict[str, float]
    tasks: tuple[TaskMapping, ...]
    head: TaskMapping | None = None
    source: str = ""
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        where = self.source or self.name
        if self.calibration not in _CALIBRATIONS:
            raise BodyInputError(f"{where}: calibration={self.calibration!r}; valid: {list(_CALIBRATIONS)}")
        if not self.unit_scale > 0:
            raise BodyInputError(f"{where}: unit_scale must be > 0, got {self.unit_scale}")
        if not self.nominal_height > 0:
            raise BodyInputError(f"{where}: nominal_height must be > 0, got {self.nominal_height}")
        names = [t.name for t in self.tasks]
        if len(set(names)) != len(names):
            raise BodyInputError(f"{where}: duplicate task names in {names}")
        roots = [t.name for t in self.tasks if not t.parent]
        if len(roots) != 1:
            raise BodyInputError(f"{where}: exactly one task must have no 'parent' (the root), got {roots}")
        for t in self.tasks:
            if t.parent and t.parent not in names:
                raise BodyInputError(f"{where}: task {t.name!r}: parent={t.parent!r} is not a task; tasks: {names}")
            for fname in ("scale", "position_weight", "orientation_weight"):
                v = getattr(t, fname)
                if not (np.isfinite(v) and v >= 0):
                    raise BodyInputError(f"{where}: task {t.name!r}: {fname} must be >= 0, got {v}")
        self.ordered_tasks()  # raises on cycles

    @property
    def root(self) -> TaskMapping:
        return next(t for t in self.tasks if not t.parent)

    def ordered_tasks(self) -> tuple[TaskMapping, ...]:
        """Tasks with every parent before its children."""
        done: list[TaskMapping] = []
        pending = list(self.tasks)
        while pending:
            ready = [t for t in pending if not t.parent or t.parent in {d.name for d in done}]
            if not ready:
                raise BodyInputError(f"{self.source or self.name}: task parents form a cycle: {[t.name for t in pending]}")
            done += ready
            pending = [t for t in pending if t not in ready]
        return tuple(done)

    def human_joints(self) -> tuple[str, ...]:
        """Every human joint the mapping reads."""
        names = {t.human for t in self.tasks} | {t.orientation_joint for t in self.tasks}
        if self.head is not None:
            names.add(self.head.orientation_joint)
        return tuple(sorted(names))

    def check_joints(self, joint_names: tuple[str, ...], source: str) -> None:
        """Raise when a joint the mapping reads is missing from ``joint_names``."""
        missing = [n for n in self.human_joints() if n not in joint_names]
        if missing:
            raise BodyInputError(
                f"{source}: mapping {self.name!r} ({self.source}) reads joints {missing} that the skeleton lacks; "
                f"skeleton joints: {', '.join(joint_names)}"
            )


def _vec(raw: object, n: int, where: str) -> tuple[float, ...]:
    arr = np.asarray(raw, dtype=float) if isinstance(raw, list) else None
    if arr is None or arr.shape != (n,) or not np.isfinite(arr).all():
        raise BodyInputError(f"{where} must be a list of {n} finite numbers, got {raw!r}")
    return tuple(float(v) for v in arr)


_TASK_KEYS = {
    "name",
    "robot",
    "human",
    "human_orientation",
    "parent",
    "scale",
    "position_weight",
    "orientation_weight",
    "robot_offset",
    "rot_offset_wxyz",
}


def _task(raw: dict, where: str, default_name: str) -> TaskMapping:
    unknown = sorted(set(raw) - _TASK_KEYS)
    if unknown:
        raise BodyInputError(f"{where}: unknown keys {unknown}; valid: {sorted(_TASK_KEYS)}")
    for key in ("robot", "human"):
        if not isinstance(raw.get(key), str) or not raw[key]:
            raise BodyInputError(f"{where}: '{key}' must be a non-empty string, got {raw.get(key)!r}")
    kwargs: dict = {k: raw[k] for k in ("robot", "human", "human_orientation", "parent") if k in raw}
    for key in ("scale", "position_weight", "orientation_weight"):
        if key in raw:
            if not isinstance(raw[key], (int, float)):
                raise BodyInputError(f"{where}: '{key}' must be a number, got {raw[key]!r}")
            kwargs[key] = float(raw[key])
    if "robot_offset" in raw:
        kwargs["robot_offset"] = _vec(raw["robot_offset"], 3, f"{where}: 'robot_offset'")
    if "rot_offset_wxyz" in raw:
        q = np.array(_vec(raw["rot_offset_wxyz"], 4, f"{where}: 'rot_offset_wxyz'"))
        if abs(np.linalg.norm(q) - 1.0) > 1e-3:
            raise BodyInputError(f"{where}: 'rot_offset_wxyz' must be a unit quaternion, got norm {np.linalg.norm(q):.4f}")
        kwargs["rot_offset_wxyz"] = tuple(q / np.linalg.norm(q))
    return TaskMapping(name=str(raw.get("name", default_name)), **kwargs)


def parse_mapping(data: dict, source: str, name: str) -> SkeletonMapping:
    """Build a mapping from parsed TOML.

    Raises:
        BodyInputError: a missing, unknown or bad field (named in the message).
    """
    top = {
        "name",
        "description",
        "up_axis",
        "unit_scale",
        "nominal_height",
        "calibration",
        "rest_forward",
        "robot_rest_joints",
        "task",
        "head",
    }
    unknown = sorted(set(data) - top)
    if unknown:
        raise BodyInputError(f"{source}: unknown keys {unknown}; valid: {sorted(top)}")
    raw_tasks = data.get("task")
    if not isinstance(raw_tasks, list) or not raw_tasks:
        raise BodyInputError(f"{source}: needs at least one [[task]] table")
    tasks = tuple(
        _task(t, f"{source}: task {i} ({t.get('robot', '?')})", t.get("robot", f"task{i}")) for i, t in enumerate(raw_tasks)
    )
    head = _task(data["head"], f"{source}: [head]", "head") if "head" in data else None
    rest_joints = data.get("robot_rest_joints", {})
    if not isinstance(rest_joints, dict) or not all(isinstance(v, (int, float)) for v in rest_joints.values()):
        raise BodyInputError(f"{source}: [robot_rest_joints] must map G1 joint names to numbers, got {rest_joints!r}")
    up_axis = data.get("up_axis", "y")
    return SkeletonMapping(
        name=str(data.get("name", name)),
        up_axis=str(up_axis),
        unit_scale=float(data.get("unit_scale", 1.0)),
        nominal_height=float(data.get("nominal_height", 1.75)),
        calibration=str(data.get("calibration", "rest")),
        rest_forward=_vec(data.get("rest_forward", [1.0, 0.0, 0.0]), 3, f"{source}: 'rest_forward'"),  # type: ignore[arg-type]
        robot_rest_joints={str(k): float(v) for k, v in rest_joints.items()},
        tasks=tasks,
        head=head,
        source=source,
    )


def mapping_path(name_or_path: str | Path) -> Path:
    """A shipped mapping by name (``"xsens"``) or a path to a ``.toml`` file."""
    p = Path(name_or_path)
    if p.suffix == ".toml":
        return p
    return BODY_ASSETS / f"{name_or_path}.toml"


def available_mappings() -> tuple[str, ...]:
    """Names of the shipped mappings."""
    return tuple(sorted(p.stem for p in BODY_ASSETS.glob("*.toml")))


def load_mapping(name_or_path: str | Path) -> SkeletonMapping:
    """Load a mapping config.

    Raises:
        BodyInputError: unknown name, unreadable file or bad content.
    """
    path = mapping_path(name_or_path)
    if not path.is_file():
        raise BodyInputError(f"no body mapping {str(name_or_path)!r} ({path}); shipped: {', '.join(available_mappings())}")
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise BodyInputError(f"{path}: cannot read TOML ({exc})") from exc
    return parse_mapping(data, str(path), path.stem)
