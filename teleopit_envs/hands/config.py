"""Hand configuration files: a robot hand is data (``assets/hands/<name>.toml``).

A file names the model file, the wrist body, one body (plus an optional offset in that
body's frame) per semantic keypoint, the thumb-frame keypoints and the coupling source::

    name = "inspire_dfq_right"
    model = "inspire_dfq_right/DFQ_right_hand.urdf"   # in the hand-model folder
    side = "right"
    coupling = "model"          # "model" | "none" | {urdf = "..."} | {table = "couplings"}
    [points]
    wrist = "R_hand_base_link"
    index_tip = {body = "R_index_intermediate", offset = [0.0, 0.04, 0.0]}
    ...

``model = "menagerie:leap_hand/right_hand.xml"`` resolves inside ``MENAGERIE_ROOT``.
Thumb, index and middle are required; a present finger needs its base and tip keypoints;
intermediate keypoints may be omitted (the segment then spans the gap), and a hand with
four fingers simply has no ``little_*`` points.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from teleopit_envs import paths
from teleopit_envs.errors import TeleopitEnvsError
from teleopit_envs.hands.keypoints import FINGER_JOINTS, FINGERS, KEYPOINT_NAMES

HAND_CONFIG_DIR = paths.ASSETS_DIR / "hands"


class HandConfigError(TeleopitEnvsError, ValueError):
    """A hand config file is malformed; the message names the file, field and value."""


@dataclass(frozen=True)
class PointSpec:
    """Where a semantic keypoint sits on the robot: a body and an offset in its frame."""

    body: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class CouplingSpec:
    """A passive joint as a polynomial of one active joint: ``q_j = Σ_n c_n q_src^n`` (n ≤ 4)."""

    joint: str
    source: str
    poly: tuple[float, ...]


@dataclass(frozen=True)
class HandConfig:
    """One robot hand, as read from its config file.

    Attributes:
        name: hand name (``<model folder>_<side>``).
        model: model file path as written in the config.
        side: ``"right"`` or ``"left"``.
        points: semantic keypoint name -> where it sits on the robot.
        coupling: ``"model"`` (use the model's equalities, e.g. URDF mimic tags), ``"none"``,
            ``"urdf"`` (mimic tags of ``coupling_file``) or ``"table"`` (``couplings``).
        coupling_file: URDF providing mimic tags when ``coupling == "urdf"``.
        couplings: explicit couplings when ``coupling == "table"``.
        base_rotation: optional (w,x,y,z) rotation from the robot's canonical wrist frame to
            the frame used for retargeting (identity when absent).
        thumb_frame: the keypoints (origin, primary, secondary) building the thumb frame.
        root_body: load only this body's subtree (e.g. one hand of a humanoid): every other
            branch, the joints of this body and its ancestors, and all actuators, tendons,
            sensors and keyframes are removed (``None``: the whole model).
        notes: free text shown in docs.
        source_file: the file this config was read from.
    """

    name: str
    model: str
    side: str
    points: dict[str, PointSpec]
    coupling: str = "model"
    coupling_file: str | None = None
    couplings: tuple[CouplingSpec, ...] = ()
    base_rotation: tuple[float, float, float, float] | None = None
    thumb_frame: tuple[str, str, str] = ("thumb_cmc", "thumb_mcp", "index_mcp")
    root_body: str | None = None
    notes: str = ""
    source_file: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = self.source_file or self.name
        if self.side not in ("right", "left"):
            raise HandConfigError(f"{where}: field 'side' must be 'right' or 'left', got {self.side!r}")
        named = self.name.rsplit("_", 1)[-1]
        if named in ("right", "left") and named != self.side:
            raise HandConfigError(f"{where}: field 'side' is {self.side!r} but the name {self.name!r} says {named!r}")
        unknown = sorted(set(self.points) - set(KEYPOINT_NAMES))
        if unknown:
            raise HandConfigError(f"{where}: [points] has unknown keypoint(s) {unknown}; valid: {list(KEYPOINT_NAMES)}")
        required = ["wrist", "thumb_cmc", "thumb_tip", "index_mcp", "index_tip", "middle_mcp",
                    "middle_tip"]  # fmt: skip
        for finger in FINGERS:
            if any(k.startswith(f"{finger}_") for k in self.points):
                required += [f"{finger}_{FINGER_JOINTS[finger][0]}", f"{finger}_tip"]
        missing = sorted({k for k in required if k not in self.points})
        if missing:
            raise HandConfigError(f"{where}: [points] lacks required keypoint(s) {missing}")
        for k in self.thumb_frame:
            if k not in self.points:
                raise HandConfigError(f"{where}: field 'thumb_frame' names {k!r}, not in [points]")
        if self.coupling not in ("model", "none", "urdf", "table"):
            raise HandConfigError(
                f"{where}: field 'coupling' must be 'model', 'none', {{urdf=...}} or {{table=...}}, got {self.coupling!r}"
            )
        if self.coupling == "urdf" and not self.coupling_file:
            raise HandConfigError(f"{where}: coupling = {{urdf = ...}} needs a file name")
        if self.coupling == "table" and not self.couplings:
            raise HandConfigError(f"{where}: coupling = 'table' but no [[couplings]] entries")
        if self.base_rotation is not None:
            norm = math.sqrt(sum(c * c for c in self.base_rotation))
            if len(self.base_rotation) != 4 or abs(norm - 1.0) > 1e-3:
                raise HandConfigError(
                    f"{where}: field 'base_rotation' must be a unit (w,x,y,z) quaternion, got {self.base_rotation}"
                )
            # stored exactly unit: the canonical frame built from it must be orthonormal
            object.__setattr__(self, "base_rotation", tuple(c / norm for c in self.base_rotation))


def _point(where: str, key: str, value: Any) -> PointSpec:
    if isinstance(value, str):
        return PointSpec(body=value)
    if isinstance(value, dict) and isinstance(value.get("body"), str):
        offset = value.get("offset", (0.0, 0.0, 0.0))
        if len(offset) != 3 or not all(isinstance(c, (int, float)) for c in offset):
            raise HandConfigError(f"{where}: points.{key}.offset must be 3 numbers, got {offset!r}")
        extra = set(value) - {"body", "offset"}
        if extra:
            raise HandConfigError(f"{where}: points.{key} has unknown field(s) {sorted(extra)}")
        return PointSpec(body=value["body"], offset=tuple(float(c) for c in offset))  # type: ignore[arg-type]
    raise HandConfigError(f"{where}: points.{key} must be a body name or {{body=..., offset=[x,y,z]}}, got {value!r}")


def parse_hand_config(data: dict[str, Any], source_file: str = "<dict>") -> HandConfig:
    """Build a :class:`HandConfig` from parsed TOML, naming the file and field on error."""
    known = {"name", "model", "side", "points", "coupling", "couplings", "base_rotation",
             "thumb_frame", "notes", "root_body"}  # fmt: skip
    unknown = sorted(set(data) - known)
    if unknown:
        raise HandConfigError(f"{source_file}: unknown field(s) {unknown}; valid: {sorted(known)}")
    for key in ("name", "model", "points"):
        if key not in data:
            raise HandConfigError(f"{source_file}: missing field {key!r}")
    points = {k: _point(source_file, k, v) for k, v in data["points"].items()}
    coupling = data.get("coupling", "model")
    coupling_file = None
    if isinstance(coupling, dict):
        if "urdf" in coupling:
            coupling, coupling_file = "urdf", str(coupling["urdf"])
        elif "table" in coupling:
            coupling = "table"
        else:
            raise HandConfigError(f"{source_file}: field 'coupling' {coupling!r} not understood")
    couplings = []
    for i, entry in enumerate(data.get("couplings", [])):
        try:
            couplings.append(CouplingSpec(str(entry["joint"]), str(entry["source"]), tuple(float(c) for c in entry["poly"])))
        except (KeyError, TypeError, ValueError) as err:
            raise HandConfigError(f"{source_file}: couplings[{i}] needs joint, source and poly ({err})") from err
        if not 1 <= len(couplings[-1].poly) <= 5:
            raise HandConfigError(f"{source_file}: couplings[{i}].poly needs 1..5 coefficients")
    rot = data.get("base_rotation")
    return HandConfig(
        name=str(data["name"]),
        model=str(data["model"]),
        side=str(data.get("side", "right")),
        points=points,
        coupling=str(coupling),
        coupling_file=coupling_file,
        couplings=tuple(couplings),
        base_rotation=tuple(float(c) for c in rot) if rot is not None else None,  # type: ignore[arg-type]
        thumb_frame=tuple(data.get("thumb_frame", ("thumb_cmc", "thumb_mcp", "index_mcp"))),  # type: ignore[arg-type]
        root_body=str(data["root_body"]) if "root_body" in data else None,
        notes=str(data.get("notes", "")),
        source_file=source_file,
    )


def load_hand_config(name_or_path: str | Path) -> HandConfig:
    """Load a hand config by name (``assets/hands/<name>.toml``) or by file path.

    Raises:
        HandConfigError: unknown hand (the message lists the configured ones) or bad file.
    """
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = HAND_CONFIG_DIR / f"{name_or_path}.toml"
        if not path.is_file():
            raise HandConfigError(f"unknown hand {str(name_or_path)!r}; configured: {list_hands(side=None)}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise HandConfigError(f"{path}: not valid TOML ({err})") from err
    return parse_hand_config(data, source_file=str(path))


def list_hands(side: str | None = "right") -> list[str]:
    """Names of the configured hands (``assets/hands/*.toml``) of one side, or of both.

    Args:
        side: ``"right"`` (default: the benchmark's ``all`` and the shipped recording's side),
            ``"left"``, or ``None`` for every hand. A file's side is its ``side`` field
            (default ``"right"``).

    Raises:
        ValueError: ``side`` is none of those.
        HandConfigError: a config file is not valid TOML.
    """
    if side not in ("right", "left", None):
        raise ValueError(f"list_hands: side must be 'right', 'left' or None, got {side!r}")
    names = []
    for path in sorted(HAND_CONFIG_DIR.glob("*.toml")):
        if side is not None:
            try:
                file_side = tomllib.loads(path.read_text()).get("side", "right")
            except tomllib.TOMLDecodeError as err:
                raise HandConfigError(f"{path}: not valid TOML ({err})") from err
            if file_side != side:
                continue
        names.append(path.stem)
    return names


def hand_model_dir() -> Path | None:
    """Folder of the non-menagerie hand models: ``$TELEOPIT_HAND_MODELS`` else ``<data>/hands``."""
    import os

    env = os.environ.get("TELEOPIT_HAND_MODELS")
    if env:
        return Path(env).expanduser()
    root = paths.data_root()
    return root / "hands" if root is not None else None


def resolve_model_path(model: str, model_dir: Path | None = None) -> Path:
    """Resolve a config's ``model`` entry to a file (``menagerie:`` prefix -> MENAGERIE_ROOT)."""
    if model.startswith("menagerie:"):
        root = paths.menagerie_root()
        if root is None:
            raise paths.DataNotFoundError(f"model {model!r} needs MENAGERIE_ROOT (or the shared data folder)")
        path = root / model.removeprefix("menagerie:")
    else:
        base = model_dir if model_dir is not None else hand_model_dir()
        if base is None:
            raise paths.DataNotFoundError(
                f"model {model!r} needs the hand-model folder: set TELEOPIT_HAND_MODELS or TELEOPIT_DATA"
            )
        path = base / model
    if not path.is_file():
        raise paths.DataNotFoundError(f"hand model file {path} does not exist")
    return path
