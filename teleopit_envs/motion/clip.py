"""The project's one motion-clip type and its NPZ file format.

File format (``.npz``): ``format="teleopit_clip"``, ``version=1``, ``fps``, ``root_pos (T,3)`` (m, world,
Z up), ``root_quat_wxyz (T,4)``, ``joint_pos (T,29)`` (rad, model order), ``joint_names (29,)``,
``name``, ``source``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from teleopit_envs.motion.errors import MotionFileError
from teleopit_envs.robots.g1_constants import JOINT_NAMES

CLIP_FORMAT = "teleopit_clip"
CLIP_VERSION = 1


@dataclass(frozen=True, eq=False)
class MotionClip:
    """A G1 reference motion sampled at ``fps``.

    Attributes:
        name: clip name (file stem by default).
        fps: frames per second.
        root_pos: (T, 3) pelvis position in the world (m).
        root_quat_wxyz: (T, 4) pelvis orientation, unit quaternions (w, x, y, z).
        joint_pos: (T, 29) joint positions in ``joint_names`` order (rad).
        joint_names: the 29 joint names (the G1 model order).
        source: where it came from (file path, "synthetic", ...).
        notes: warnings raised while loading (trims, normalisations), for reports.
    """

    name: str
    fps: float
    root_pos: np.ndarray
    root_quat_wxyz: np.ndarray
    joint_pos: np.ndarray
    joint_names: tuple[str, ...] = JOINT_NAMES
    source: str = ""
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        t = self.root_pos.shape[0]
        where = f"clip {self.name!r} ({self.source or 'in memory'})"
        if self.fps <= 0 or not np.isfinite(self.fps):
            raise MotionFileError(f"{where}: fps must be a positive number, got {self.fps}")
        if self.root_pos.shape != (t, 3):
            raise MotionFileError(f"{where}: root_pos has shape {self.root_pos.shape}, expected (T, 3)")
        if self.root_quat_wxyz.shape != (t, 4):
            raise MotionFileError(f"{where}: root_quat_wxyz has shape {self.root_quat_wxyz.shape}, expected ({t}, 4)")
        if self.joint_pos.shape != (t, len(self.joint_names)):
            raise MotionFileError(f"{where}: joint_pos has shape {self.joint_pos.shape}, expected ({t}, {len(self.joint_names)})")
        if t < 2:
            raise MotionFileError(f"{where}: needs at least 2 frames, got {t}")

    @property
    def num_frames(self) -> int:
        return int(self.root_pos.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.num_frames - 1) / self.fps

    def in_model_order(self) -> MotionClip:
        """The same clip with joints reordered to :data:`JOINT_NAMES` (by name)."""
        if tuple(self.joint_names) == JOINT_NAMES:
            return self
        index = {n: i for i, n in enumerate(self.joint_names)}
        missing = [n for n in JOINT_NAMES if n not in index]
        if missing:
            raise MotionFileError(f"clip {self.name!r} ({self.source}): missing joints {missing}")
        order = [index[n] for n in JOINT_NAMES]
        return MotionClip(
            self.name,
            self.fps,
            self.root_pos,
            self.root_quat_wxyz,
            self.joint_pos[:, order],
            JOINT_NAMES,
            self.source,
            self.notes,
        )

    def slice_frames(self, start: int, stop: int) -> MotionClip:
        """Frames [start, stop)."""
        return MotionClip(
            self.name,
            self.fps,
            self.root_pos[start:stop],
            self.root_quat_wxyz[start:stop],
            self.joint_pos[start:stop],
            self.joint_names,
            self.source,
            self.notes,
        )

    def content_hash(self) -> str:
        """SHA-256 of the clip's numbers (for caches)."""

        h = hashlib.sha256()
        h.update(np.float64(self.fps).tobytes())
        for a in (self.root_pos, self.root_quat_wxyz, self.joint_pos):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        h.update("|".join(self.joint_names).encode())
        return h.hexdigest()


def save_clip(clip: MotionClip, path: str | Path, dtype: type = np.float64) -> Path:
    """Write ``clip`` in the project's clip format (``.npz``); ``dtype=np.float32`` halves the file (read back as float64).

    Raises:
        MotionFileError: the clip holds NaN or inf (nothing is written).
    """
    path = Path(path)
    for name in ("root_pos", "root_quat_wxyz", "joint_pos"):  # never write NaN / inf into a clip file
        bad = ~np.isfinite(np.asarray(getattr(clip, name), dtype=np.float64)).all(axis=1)
        if bad.any():
            raise MotionFileError(
                f"{path}: not written: clip {clip.name!r} field {name} holds NaN/inf from frame "
                f"{int(np.argmax(bad))} ({int(bad.sum())} frames)"
            )
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        np.savez_compressed(
            f,
            format=np.array(CLIP_FORMAT),
            version=np.array(CLIP_VERSION),
            fps=np.array(float(clip.fps)),
            root_pos=np.asarray(clip.root_pos, dtype=dtype),
            root_quat_wxyz=np.asarray(clip.root_quat_wxyz, dtype=dtype),
            joint_pos=np.asarray(clip.joint_pos, dtype=dtype),
            joint_names=np.array(clip.joint_names),
            name=np.array(clip.name),
            source=np.array(clip.source),
        )
    return path


def load_clip(path: str | Path) -> MotionClip:
    """Read a clip written by :func:`save_clip` (no validation beyond the format; see ``loaders``)."""
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as exc:
        raise MotionFileError(f"{path}: not a readable .npz file ({exc})") from exc
    with data:
        fmt = str(data["format"]) if "format" in data else None
        if fmt != CLIP_FORMAT:
            raise MotionFileError(f"{path}: field 'format' is {fmt!r}, expected {CLIP_FORMAT!r}")
        version = int(data["version"]) if "version" in data else None
        if version != CLIP_VERSION:
            raise MotionFileError(f"{path}: field 'version' is {version}, this reader supports {CLIP_VERSION}")
        for key in ("fps", "root_pos", "root_quat_wxyz", "joint_pos", "joint_names"):
            if key not in data:
                raise MotionFileError(f"{path}: missing field {key!r}")
        fields = {}
        for key in ("fps", "root_pos", "root_quat_wxyz", "joint_pos", "joint_names", "name", "source"):
            if key not in data:
                continue
            try:
                value = data[key]
                fields[key] = value if key in ("joint_names", "name", "source") else np.array(value, dtype=np.float64)
            except Exception as exc:  # noqa: BLE001 - an object (pickled) array, text in a number field, a damaged member
                raise MotionFileError(f"{path}: field {key}: cannot read as numbers ({exc})") from None
    if fields["fps"].size != 1:
        raise MotionFileError(f"{path}: field fps: expected one number, got shape {fields['fps'].shape}")
    return MotionClip(
        name=str(fields["name"]) if "name" in fields else path.stem,
        fps=float(fields["fps"].reshape(-1)[0]),
        root_pos=fields["root_pos"],
        root_quat_wxyz=fields["root_quat_wxyz"],
        joint_pos=fields["joint_pos"],
        joint_names=tuple(str(n) for n in fields["joint_names"]),
        source=str(fields["source"]) if "source" in fields else str(path),
    )
