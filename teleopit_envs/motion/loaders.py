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
    with open(path, encoding="utf-8") as f:
        for lineno, line in enumerate(f, start=1):
            line = line.strip()
            if not line:
                continue
            cells = line.split(",")
            if len(cells) != CSV_COLUMNS:
                raise MotionFileError(f"{path}: line {lineno}: {len(cells)} columns, expected {CSV_COLUMNS} "
                                      f"(root xyz, quaternion {fmt.quat}, 29 joints)")
            try:
                rows.append([float(c) for c in cells])
            except ValueError as exc:
                raise MotionFileError(f"{path}: line {lineno}: not a number ({exc})") from exc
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
    root_pos = np.asarray(d["root_pos"], dtype=np.float64)
    root_rot = np.asarray(d["root_rot"], dtype=np.float64)
    dof = np.asarray(d["dof_pos"], dtype=np.float64)
    if root_rot.ndim != 2 or root_rot.shape[1] != 4:
        raise MotionFileError(f"{path}: field root_rot has shape {root_rot.shape}, expected (T, 4)")
    if dof.ndim != 2 or dof.shape[1] != NUM_JOINTS:
        raise MotionFileError(f"{path}: field dof_pos has shape {dof.shape}, expected (T, {NUM_JOINTS})")
    return MotionClip(path.stem, float(np.asarray(d["fps"])), root_pos, xyzw_to_wxyz(root_rot), dof, JOINT_NAMES, str(path))


def read_mjlab_npz(path: str | Path) -> MotionClip:
    """Parse an mjlab / BeyondMimic motion NPZ without validation."""
    path = Path(path)
    with np.load(path, allow_pickle=False) as z:
        for key in ("fps", "joint_pos", "body_pos_w", "body_quat_w"):
            if key not in z:
                raise MotionFileError(f"{path}: missing field {key!r} (mjlab/BeyondMimic layout)")
        fps = float(np.asarray(z["fps"]).reshape(-1)[0])
        names = tuple(str(n) for n in z["joint_names"]) if "joint_names" in z else JOINT_NAMES
        body_pos, body_quat = np.asarray(z["body_pos_w"], float), np.asarray(z["body_quat_w"], float)
        if body_pos.ndim != 3 or body_quat.ndim != 3:
            raise MotionFileError(f"{path}: body_pos_w/body_quat_w must be (T, B, 3)/(T, B, 4)")
        return MotionClip(path.stem, fps, body_pos[:, 0], body_quat[:, 0], np.asarray(z["joint_pos"], float), names, str(path))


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
    clip = read_motion(path).in_model_order()
    if Path(path).suffix.lower() == ".csv" and csv_format_for(path).repair_joint_flips:
        clip = repair_joint_flips(clip)
    return validate_clip(clip, validation)


def find_motion_files(root: str | Path) -> list[Path]:
    """Every supported motion file under ``root`` (sorted)."""
    root = Path(root)
    if root.is_file():
        return [root]
    return sorted(p for p in root.rglob("*") if p.suffix.lower() in MOTION_SUFFIXES and p.is_file())
