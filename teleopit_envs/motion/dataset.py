"""Dataset specs (which clips train, validate, test) and 10 s evaluation windows.

A spec is a TOML file (``assets/datasets/default.toml``) mapping split names to clip entries
``{file, range=[start_frac, end_frac)}``. A file is relative to the data root, or, prefixed ``assets:``,
to the project's ``assets/`` folder (clips the project generates itself, e.g. ``assets:motions/builtin/standing.npz``).
With no data root and no spec named, every split is the built-in synthetic set.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teleopit_envs.motion.clip import MotionClip
from teleopit_envs.motion.errors import MotionFileError
from teleopit_envs.motion.loaders import find_motion_files, load_motion
from teleopit_envs.motion.synthetic import builtin_clips
from teleopit_envs.paths import ASSETS_DIR, data_root

DEFAULT_SPEC = ASSETS_DIR / "datasets" / "default.toml"
BUILTIN = "builtin"
ASSETS_PREFIX = "assets:"


def resolve_clip_file(file: str, root: Path | None) -> Path:
    """A spec entry's path: ``assets:REL`` under the project's assets, anything else under the data root."""
    if file.startswith(ASSETS_PREFIX):
        return ASSETS_DIR / file[len(ASSETS_PREFIX) :]
    if root is None:
        raise MotionFileError(f"clip {file!r} is relative to the data root, and none is set (TELEOPIT_DATA)")
    return root / file


@dataclass(frozen=True)
class ClipRef:
    """One spec entry: a file (relative to the data root) and a time range as fractions of the clip."""

    file: str
    start_frac: float = 0.0
    end_frac: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.start_frac < self.end_frac <= 1.0:
            raise ValueError(f"clip {self.file!r}: range [{self.start_frac}, {self.end_frac}) must satisfy 0 <= start < end <= 1")


@dataclass(frozen=True)
class DatasetSpec:
    """Named, disjoint splits of clip references."""

    splits: dict[str, tuple[ClipRef, ...]]
    path: str = ""

    @staticmethod
    def load(path: str | Path = DEFAULT_SPEC) -> DatasetSpec:
        """Read a spec file.

        Raises:
            MotionFileError: (a ``ValueError``) no such file, bad TOML, or a field with a bad value (named as
                ``splits.NAME.clips[i].FIELD``), overlapping splits.
        """
        path = Path(path)
        try:
            with open(path, "rb") as f:
                raw = tomllib.load(f)
        except FileNotFoundError:
            raise MotionFileError(f"{path}: no such dataset spec") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise MotionFileError(f"{path}: not valid TOML ({exc})") from None
        splits = {}
        top = raw.get("splits", {})
        if not isinstance(top, dict):
            raise MotionFileError(f"{path}: field splits must be a table of [splits.NAME], got {type(top).__name__}")
        for name, body in top.items():
            clips = body.get("clips", []) if isinstance(body, dict) else None
            if not isinstance(clips, list):
                raise MotionFileError(f"{path}: field splits.{name}.clips must be a list of {{ file, range }}, got {clips!r:.60}")
            refs = []
            for i, entry in enumerate(clips):
                where = f"{path}: splits.{name}.clips[{i}]"
                if not isinstance(entry, dict):
                    raise MotionFileError(f"{where}: expected {{ file = ..., range = [start, end] }}, got {entry!r:.60}")
                extra = set(entry) - {"file", "range"}
                if extra:
                    raise MotionFileError(f"{where}: unknown field(s) {sorted(extra)}; fields: file, range")
                if "file" not in entry:
                    raise MotionFileError(f"{where} has no 'file'")
                if not isinstance(entry["file"], str) or not entry["file"]:
                    raise MotionFileError(f"{where}.file must be a path string, got {entry['file']!r}")
                rng = entry.get("range", (0.0, 1.0))
                try:
                    lo, hi = (float(v) for v in rng) if isinstance(rng, (list, tuple)) and len(rng) == 2 else (None, None)
                except (TypeError, ValueError):
                    lo = hi = None
                if lo is None:
                    raise MotionFileError(f"{where}.range must be [start_frac, end_frac], got {rng!r}")
                try:
                    refs.append(ClipRef(entry["file"], lo, hi))
                except ValueError as exc:
                    raise MotionFileError(f"{where}.range: {exc}") from None
            splits[name] = tuple(refs)
        spec = DatasetSpec(splits, str(path))
        try:
            spec.check_disjoint()
        except ValueError as exc:
            raise MotionFileError(str(exc)) from None
        return spec

    def check_disjoint(self) -> None:
        """Raise if two splits overlap in time on the same file."""
        names = list(self.splits)
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                for ra in self.splits[a]:
                    for rb in self.splits[b]:
                        if ra.file == rb.file and ra.start_frac < rb.end_frac and rb.start_frac < ra.end_frac:
                            raise ValueError(f"{self.path}: splits {a!r} and {b!r} overlap on {ra.file}")

    def split(self, name: str) -> tuple[ClipRef, ...]:
        """The entries of split ``name``.

        Raises:
            MotionFileError: no such split (the message names the spec and its splits).
        """
        if name not in self.splits:
            raise MotionFileError(f"{self.path}: no split {name!r}; splits: {', '.join(self.splits) or '(none)'}")
        return self.splits[name]


def cut(clip: MotionClip, start_frac: float, end_frac: float) -> MotionClip:
    """The frames of ``clip`` in [start_frac, end_frac) of its length (named with the range)."""
    if start_frac == 0.0 and end_frac == 1.0:
        return clip
    n = clip.num_frames
    a, b = int(round(start_frac * n)), int(round(end_frac * n))
    part = clip.slice_frames(a, b)
    return MotionClip(
        f"{clip.name}[{start_frac:g}:{end_frac:g}]",
        part.fps,
        part.root_pos,
        part.root_quat_wxyz,
        part.joint_pos,
        part.joint_names,
        part.source,
        part.notes,
    )


def load_split(split: str = "train", spec: DatasetSpec | str | Path | None = None, root: Path | None = None) -> list[MotionClip]:
    """Clips of ``split``; with no data root (or ``split="builtin"``) the built-in synthetic set."""

    root = root if root is not None else data_root()
    if split == BUILTIN or (root is None and spec is None):
        return builtin_clips()
    spec = spec if isinstance(spec, DatasetSpec) else DatasetSpec.load(spec or DEFAULT_SPEC)
    refs = spec.split(split)  # names the spec and its splits
    try:
        paths = [resolve_clip_file(ref.file, root) for ref in refs]
    except MotionFileError as exc:
        raise MotionFileError(f"{spec.path}: splits.{split}: {exc}") from exc
    clips = []
    for i, (path, ref) in enumerate(zip(paths, spec.split(split))):
        try:
            clip = load_motion(path)
        except MotionFileError as exc:  # the clip's own error, with the spec entry that named it
            raise MotionFileError(f"{spec.path}: splits.{split}.clips[{i}] ({ref.file}): {exc}") from None
        clips.append(cut(clip, ref.start_frac, ref.end_frac))
    return clips


def load_motions(motions: str | Path | list[MotionClip] | None, split: str = "train") -> list[MotionClip]:
    """Resolve a user's ``motions=`` argument: clips, a file, a folder, a spec file, ``"builtin"`` or ``None``."""
    if motions is None:
        return load_split(split)
    if isinstance(motions, list):
        return motions
    if str(motions) == BUILTIN:
        return load_split(BUILTIN)
    path = Path(motions)
    if path.suffix == ".toml":
        return load_split(split, spec=path)
    files = find_motion_files(path)
    if not files:
        raise MotionFileError(f"{path}: no motion files (.csv, .pkl, .npz) found")
    return [load_motion(f) for f in files]


@dataclass(frozen=True)
class Window:
    """An evaluation window: clip index, start time (s), length (s)."""

    clip_index: int
    start_s: float
    length_s: float


def windows(clips: list[MotionClip], length_s: float = 10.0, stride_s: float = 10.0, fps: float = 50.0) -> list[Window]:
    """Windows of ``length_s`` starting every ``stride_s``; only windows spanning the full horizon are kept.

    A window starting at t needs reference frames up to t + length_s, i.e. ``round(length_s * fps)`` control
    steps after its first frame.
    """
    if stride_s <= 0 or length_s <= 0:
        raise ValueError(f"length_s and stride_s must be > 0, got {length_s}, {stride_s}")
    out = []
    steps = int(round(length_s * fps))
    for i, clip in enumerate(clips):
        n_ctrl = int(np.floor(clip.duration * fps + 1e-9))  # control steps the clip spans
        k = 0
        while True:
            start = k * stride_s
            first = int(round(start * fps))
            if first + steps > n_ctrl:
                break
            out.append(Window(i, start, length_s))
            k += 1
    return out
