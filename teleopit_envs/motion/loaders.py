"""Readers for the motion formats in the shared data, each returning a validated :class:`MotionClip`.

* G1 CSV (LAFAN1, BONES-SEED, G1 Moves, Unitree dances, Kimodo): 36 columns per row, root xyz (m),
  root quaternion, 29 joint positions in the G1 model order, no header. The frame rate and quaternion
  order are declared per folder (:mod:`teleopit_envs.motion.csv_format`; default 30 fps, x, y, z, w).
* PICO-teleop pickle (TWIST2): dict with ``fps``, ``root_pos (T,3)``, ``root_rot (T,4)`` (x,y,z,w),
  ``dof_pos (T,29)``; read with a numpy-only unpickler.
* mjlab / BeyondMimic NPZ: ``fps``, ``joint_pos (T,29)``, ``body_pos_w (T,B,3)``, ``body_quat_w (T,B,4)``
  (w,x,y,z); the root is body 0; joints in model order unless a ``joint_names`` array is present.
* The project's own clip NPZ (``format="teleopit_clip"``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from teleopit_envs.math.quat import xyzw_to_wxyz
from teleopit_envs.motion.clip import CLIP_FORMAT, MotionClip, load_clip
from teleopit_envs.motion.csv_format import CsvFormat, csv_format_for
from teleopit_envs.motion.errors import MotionFileError
from teleopit_envs.motion.repair import repair_joint_flips
from teleopit_envs.motion.safe_pickle import load_numpy_pickle
from teleopit_envs.motion.validate import ValidationConfig, validate_clip
from teleopit_envs.robots.g1_constants import JOINT_NAMES, NUM_JOINTS

CSV_COLUMNS = 7 + NUM_JOINTS  # 36
MOTION_SUFFIXES = (".csv", ".pkl", ".npz")


def read_g1_csv(path: str | Path, fmt: CsvFormat | None = None) -> MotionClip:
    """Parse a G1 CSV without validation (see :func:`load_motion`); ``fmt`` defaults to the folder's declaration."""
    path = Path(path)
    fmt = fmt if fmt is not None else csv_format_for(path)
    try:  # numpy's C parser; any irregular file goes through the line-by-line reader below for a precise error
        a = np.loadtxt(path, delimiter=",", dtype=np.float64, ndmin=2)
        if a.shape[1] == CSV_COLUMNS and a.shape[0] >= 2:
            return _csv_clip(path, a, fmt)
    except ValueError:
        pass
    rows = []
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise MotionFileError(f"{path}: not a UTF-8 text CSV (byte {exc.start}: {exc.reason})") from None
    for lineno, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line:
            continue
        cells = line.split(",")
        if len(cells) != CSV_COLUMNS:
            raise MotionFileError(
                f"{path}: line {lineno}: {len(cells)} columns, expected {CSV_COLUMNS} "
                f"(root xyz, quaternion {fmt.quat}, 29 joints)"
            )
        for col, c in enumerate(cells, start=1):
            try:
                float(c)
            except ValueError:
                raise MotionFileError(f"{path}: line {lineno}: column {col}: not a number: {c.strip()!r}") from None
        rows.append([float(c) for c in cells])
    if len(rows) < 2:
        raise MotionFileError(f"{path}: {len(rows)} rows, need at least 2")
    return _csv_clip(path, np.asarray(rows), fmt)


def _csv_clip(path: Path, a: np.ndarray, fmt: CsvFormat) -> MotionClip:
    quat_wxyz = xyzw_to_wxyz(a[:, 3:7]) if fmt.quat == "xyzw" else a[:, 3:7]
    return MotionClip(path.stem, fmt.fps, a[:, :3], quat_wxyz, a[:, 7:], JOINT_NAMES, str(path))


def read_pico_pickle(path: str | Path) -> MotionClip:
    """Parse a TWIST2 PICO-teleop pickle without validation."""
    path = Path(path)
    try:
        d = load_numpy_pickle(path)
    except MotionFileError:
        raise
    except Exception as exc:
        raise MotionFileError(f"{path}: cannot read pickle ({exc})") from exc
    if not isinstance(d, dict):
        raise MotionFileError(f"{path}: expected a dict, got {type(d).__name__}")
    for key in ("fps", "root_pos", "root_rot", "dof_pos"):
        if key not in d:
            raise MotionFileError(f"{path}: missing field {key!r}")
    fps = _scalar(path, "fps", d["fps"])
    root_pos = _array(path, "root_pos", d["root_pos"], 3)
    root_rot = _array(path, "root_rot", d["root_rot"], 4)
    dof = _array(path, "dof_pos", d["dof_pos"], NUM_JOINTS)
    _same_length(path, root_pos=root_pos, root_rot=root_rot, dof_pos=dof)
    return _clip(path, fps, root_pos, xyzw_to_wxyz(root_rot), dof, JOINT_NAMES)


def _scalar(path: Path, field: str, value: object) -> float:
    """A field that must hold one number."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise MotionFileError(f"{path}: field {field}: not a number: {value!r:.60}") from None
    if a.size != 1:
        raise MotionFileError(f"{path}: field {field}: expected one number, got shape {a.shape}")
    return float(a.reshape(-1)[0])


def _array(path: Path, field: str, value: object, width: int | None, ndim: int = 2) -> np.ndarray:
    """A numeric array field of ``ndim`` dimensions whose last is ``width`` (any, with None)."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MotionFileError(f"{path}: field {field}: not numeric ({exc})") from None
    want = ", ".join(["T"] + ["B"] * (ndim - 2) + [str(width) if width is not None else "N"])
    if a.ndim != ndim or (width is not None and a.shape[-1] != width):
        raise MotionFileError(f"{path}: field {field} has shape {a.shape}, expected ({want})")
    return a


def _same_length(path: Path, **fields: np.ndarray) -> None:
    lengths = {k: len(v) for k, v in fields.items()}
    if len(set(lengths.values())) > 1:
        raise MotionFileError(f"{path}: fields differ in length (frames): {lengths}")


def _clip(
    path: Path, fps: float, root_pos: np.ndarray, quat_wxyz: np.ndarray, joints: np.ndarray, names: tuple[str, ...]
) -> MotionClip:
    """A MotionClip whose shape / fps errors name the file first."""
    try:
        return MotionClip(path.stem, fps, root_pos, quat_wxyz, joints, names, str(path))
    except MotionFileError as exc:
        raise MotionFileError(_named(path, str(exc))) from None


def _named(path: Path, msg: str) -> str:
    return msg if str(path) in msg else f"{path}: {msg}"


def read_mjlab_npz(path: str | Path) -> MotionClip:
    """Parse an mjlab / BeyondMimic motion NPZ without validation."""
    path = Path(path)
    with np.load(path, allow_pickle=False) as z:
        for key in ("fps", "joint_pos", "body_pos_w", "body_quat_w"):
            if key not in z:
                raise MotionFileError(f"{path}: missing field {key!r} (mjlab/BeyondMimic layout)")
        fields = {
            key: _npz_field(path, z, key) for key in ("fps", "joint_pos", "body_pos_w", "body_quat_w", "joint_names") if key in z
        }
    fps_a = np.asarray(fields["fps"]).reshape(-1)
    if fps_a.size == 0:
        raise MotionFileError(f"{path}: field fps is empty")
    fps = _scalar(path, "fps", fps_a[0])
    names = tuple(str(n) for n in fields["joint_names"]) if "joint_names" in fields else JOINT_NAMES
    body_pos = _array(path, "body_pos_w", fields["body_pos_w"], 3, ndim=3)
    body_quat = _array(path, "body_quat_w", fields["body_quat_w"], 4, ndim=3)
    joints = _array(path, "joint_pos", fields["joint_pos"], len(names))
    _same_length(path, body_pos_w=body_pos, body_quat_w=body_quat, joint_pos=joints)
    return _clip(path, fps, body_pos[:, 0], body_quat[:, 0], joints, names)


def _npz_field(path: Path, z: np.lib.npyio.NpzFile, key: str) -> np.ndarray:
    try:
        return z[key]
    except Exception as exc:  # noqa: BLE001 - object arrays (pickled: refused), a damaged member
        raise MotionFileError(f"{path}: field {key}: cannot read ({exc})") from None


def read_motion(path: str | Path) -> MotionClip:
    """Parse any supported format (by suffix / content), without validation."""
    path = Path(path)
    if not path.is_file():
        raise MotionFileError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return read_g1_csv(path)
    if suffix == ".pkl":
        return read_pico_pickle(path)
    if suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                is_own = "format" in z and str(z["format"]) == CLIP_FORMAT
        except Exception as exc:
            raise MotionFileError(f"{path}: not a readable .npz file ({exc})") from exc
        return load_clip(path) if is_own else read_mjlab_npz(path)
    raise MotionFileError(f"{path}: unsupported motion format {suffix!r}; supported: {', '.join(MOTION_SUFFIXES)}")


def load_motion(path: str | Path, validation: ValidationConfig = ValidationConfig()) -> MotionClip:
    """Read and validate a motion file of any supported format (joints in model order).

    A CSV whose folder declares ``repair_joint_flips`` has its single-frame IK flips blended out first.
    """
    path = Path(path)
    try:
        clip = read_motion(path).in_model_order()
        if path.suffix.lower() == ".csv":
            fmt = csv_format_for(path)
            if fmt.repair_joint_flips:
                clip = repair_joint_flips(clip)
            if fmt.acrobatic:
                validation = dataclasses.replace(validation, max_inverted_share=1.0)
        return validate_clip(clip, validation)
    except MotionFileError as exc:  # every refusal names the file first (a clip's stored source may be another path)
        if str(path) in str(exc):
            raise
        raise MotionFileError(f"{path}: {exc}") from None


def find_motion_files(root: str | Path) -> list[Path]:
    """Every supported motion file under ``root`` (sorted)."""
    root = Path(root)
    if root.is_file():
        return [root]
    return sorted(p for p in root.rglob("*") if p.suffix.lower() in MOTION_SUFFIXES and p.is_file())
