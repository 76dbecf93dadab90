"""How a G1 CSV is read: its frame rate and quaternion order, declared per folder.

A G1 CSV row is ``root xyz, root quaternion (4), 29 joints``; the file says neither its frame rate nor
whether the quaternion is ``x,y,z,w`` or ``w,x,y,z``. Both are *declared*, never inferred from the numbers:
``assets/datasets/csv_formats.toml`` maps a folder name to a :class:`CsvFormat`; a file in a folder not
listed there gets :data:`DEFAULT_CSV_FORMAT` (30 fps, ``x,y,z,w``, the LAFAN1 retargets).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from teleopit_envs.motion.errors import MotionFileError
from teleopit_envs.paths import ASSETS_DIR

FORMATS_FILE = ASSETS_DIR / "datasets" / "csv_formats.toml"
QUAT_ORDERS = ("xyzw", "wxyz")


@dataclass(frozen=True)
class CsvFormat:
    """The declaration of one folder of G1 CSV clips."""

    fps: float = 30.0
    quat: str = "xyzw"  # order of columns 4-7
    repair_joint_flips: bool = False  # teleopit_envs.motion.repair.repair_joint_flips on load
    acrobatic: bool = False  # the clips may turn over: no upside-down check (validate.check_plausible)

    def __post_init__(self) -> None:
        if self.quat not in QUAT_ORDERS:
            raise ValueError(f"quat must be one of {QUAT_ORDERS}, got {self.quat!r}")
        if not self.fps > 0:
            raise ValueError(f"fps must be > 0, got {self.fps!r}")


DEFAULT_CSV_FORMAT = CsvFormat()


def parse_formats(raw: dict, source: str) -> dict[str, CsvFormat]:
    """``{folder: CsvFormat}`` from a parsed ``[folders.NAME]`` table; bad entries name the file and field."""
    out = {}
    known = {"fps", "quat", "repair_joint_flips", "acrobatic"}
    for folder, body in raw.get("folders", {}).items():
        extra = set(body) - known
        if extra:
            raise MotionFileError(f"{source}: folders.{folder}: unknown field(s) {sorted(extra)}; fields: {sorted(known)}")
        try:
            out[folder] = CsvFormat(
                fps=float(body.get("fps", DEFAULT_CSV_FORMAT.fps)),
                quat=str(body.get("quat", DEFAULT_CSV_FORMAT.quat)),
                repair_joint_flips=bool(body.get("repair_joint_flips", False)),
                acrobatic=bool(body.get("acrobatic", False)),
            )
        except (TypeError, ValueError) as exc:
            raise MotionFileError(f"{source}: folders.{folder}: {exc}") from exc
    return out


@lru_cache(maxsize=4)
def load_formats(path: Path = FORMATS_FILE) -> dict[str, CsvFormat]:
    """The declarations in ``path`` (the project's ``csv_formats.toml`` by default)."""
    with open(path, "rb") as f:
        return parse_formats(tomllib.load(f), str(path))


def csv_format_for(path: str | Path) -> CsvFormat:
    """The declared format of the CSV at ``path``: its folder's entry, else the default declaration."""
    return load_formats().get(Path(path).parent.name, DEFAULT_CSV_FORMAT)
