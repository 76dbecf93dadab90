"""Human hand recordings: readers and frame sanitising.

Formats:

* ``.npz`` with ``keypoints (T, 21, 3)`` in metres (or ``joints26 (T, 26, 3)``, OpenXR
  order), optional ``fps`` and optional ``valid (T,)`` (False: a frame the writer already
  held, e.g. ``teleopit hands from-video`` where no hand was detected; counted as bad);
* the dex-retargeting pickle: a list of ``(21, 3)`` arrays (read with a restricted
  unpickler that admits only numpy array reconstruction);
* a teleop session ``.mcap`` (``teleopit teleop --record``): one frame per ``/xr/raw``
  message, parsed by the bridge's own ``parse_tracking``; the chosen hand's 26 OpenXR joints
  go through ``teleopit_envs.xr.unity`` (Unity -> Z up, as the runtime does) and
  ``openxr26_to_mediapipe21``; times are the messages' log times, fps their median spacing.
  It carries both hands: ``side`` picks one (default right).

Bad frames (NaN/inf, wrong shape, ``None``, degenerate wrist frame; in a session also an
unparseable message, an absent or inactive hand) are held (the last good frame repeats) and
counted, never a crash.
"""

from __future__ import annotations

import io
import json
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader

from teleopit_envs.errors import TeleopitEnvsError
from teleopit_envs.hands.keypoints import check_keypoints, openxr26_to_mediapipe21
from teleopit_envs.xr.tracking import XR_RAW_TOPIC, TrackingError, parse_tracking
from teleopit_envs.xr.unity import unity_to_xr_frame


class RecordingError(TeleopitEnvsError, ValueError):
    """A recording file cannot be read; the message names the file and the problem."""


_ALLOWED = {
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"),
    ("copyreg", "_reconstructor"),
}


class _NumpyOnlyUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):  # type: ignore[no-untyped-def]
        if (module, name) in _ALLOWED:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refusing to unpickle {module}.{name} (only numpy arrays)")


def load_numpy_pickle(path: Path) -> object:
    """Unpickle a file that may contain only numpy arrays, lists, tuples, dicts, numbers."""
    return _NumpyOnlyUnpickler(io.BytesIO(Path(path).read_bytes())).load()


@dataclass(frozen=True)
class HandRecording:
    """A sanitised keypoint sequence.

    Attributes:
        keypoints: ``(T, 21, 3)`` frames (bad ones replaced by the last good one).
        fps: frame rate.
        bad: ``(T,)`` True where the input frame was bad and held.
        source: where it came from.
        side: the human hand's side where the format says it (``"right"`` / ``"left"``, a
            teleop session), else ``None`` (unknown: the benchmark feeds it as it is).
        times_s: ``(T,)`` frame times in seconds from the first frame where the format has
            them (a teleop session's log times), else ``None``.
    """

    keypoints: np.ndarray
    fps: float
    bad: np.ndarray
    source: str
    side: str | None = None
    times_s: np.ndarray | None = None

    @property
    def num_bad(self) -> int:
        """Number of held frames."""
        return int(self.bad.sum())


def sanitize_frames(frames: list[object] | np.ndarray, fps: float = 30.0, source: str = "") -> HandRecording:
    """Hold bad frames at the last good one and count them.

    Raises:
        RecordingError: when no frame at all is usable.
    """
    out, bad = [], []
    last = None
    for frame in frames:
        arr = None
        try:
            arr = np.asarray(frame, dtype=float)
        except (TypeError, ValueError):
            arr = None
        ok = arr is not None and check_keypoints(arr)
        if ok:
            last = arr
        bad.append(not ok)
        out.append(last)
    first_good = next((f for f in out if f is not None), None)
    if first_good is None:
        raise RecordingError(f"{source or 'recording'}: no usable (21, 3) frame")
    out = [first_good if f is None else f for f in out]
    return HandRecording(np.stack(out), float(fps), np.array(bad, dtype=bool), source)


SESSION_SIDES = ("right", "left")


def _session_topics(reader: object) -> str:
    summary = reader.get_summary()  # type: ignore[attr-defined]
    if summary is None:
        return "unknown (no summary: an unfinished file; `teleopit recording repair` finishes it)"
    return str(sorted({ch.topic for ch in summary.channels.values()}))


def load_session_recording(path: str | Path, side: str = "right", fps: float = 30.0) -> HandRecording:
    """Read one hand of a teleop session ``.mcap`` (its ``/xr/raw`` topic).

    Each ``/xr/raw`` message is one frame: its ``tracking`` object is parsed with
    :func:`teleopit_envs.xr.tracking.parse_tracking`, converted with
    :func:`teleopit_envs.xr.unity.unity_to_xr_frame` (Unity -> Z up; a hand with a
    zero-norm joint quaternion becomes inactive) and the hand's 26 joint positions with
    :func:`~teleopit_envs.hands.keypoints.openxr26_to_mediapipe21`. A message that does not
    parse, or whose hand is absent or inactive, is a bad frame (held and counted).

    Args:
        path: the ``.mcap`` file.
        side: ``"right"`` or ``"left"``: which hand.
        fps: used only when fewer than two messages have distinct log times.

    Returns:
        The recording; ``times_s`` from the log times, ``fps`` = 1 / median spacing.

    Raises:
        RecordingError: not an MCAP file, no ``/xr/raw`` message, or no usable frame.
        ValueError: ``side`` is not ``"right"`` or ``"left"``.
    """
    if side not in SESSION_SIDES:
        raise ValueError(f"load_session_recording: side must be 'right' or 'left', got {side!r}")
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    rows: list[tuple[int, bytes]] = []
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh)
            rows = [(m.log_time, bytes(m.data)) for _s, _c, m in reader.iter_messages(topics=[XR_RAW_TOPIC])]
            topics = _session_topics(reader) if not rows else ""
    except (McapError, EOFError, ValueError) as err:
        raise RecordingError(f"{path}: not a readable MCAP file ({type(err).__name__}: {err})") from err
    if not rows:
        raise RecordingError(
            f"{path}: no message on topic {XR_RAW_TOPIC!r} (the headset's raw tracking); topics in the file: {topics}"
        )
    rows.sort(key=lambda r: r[0])  # log-time order (an unindexed file is read in write order)
    frames: list[np.ndarray | None] = []
    for _t, data in rows:
        kp = None
        try:
            msg = json.loads(data)
            tracking = parse_tracking(msg["tracking"])
            hand = getattr(unity_to_xr_frame(tracking), f"{side}_hand")
            if hand is not None and hand.is_active:
                kp = openxr26_to_mediapipe21(hand.joint_pos_w)
        except (ValueError, KeyError, TypeError, TrackingError):
            kp = None
        frames.append(kp)
    log_ns = np.array([r[0] for r in rows], dtype=np.int64)
    times_s = (log_ns - log_ns[0]) * 1e-9
    steps = np.diff(log_ns)
    steps = steps[steps > 0]
    rate = 1e9 / float(np.median(steps)) if len(steps) else float(fps)
    rec = sanitize_frames(frames, rate, f"{path} ({XR_RAW_TOPIC}, {side} hand)")
    return HandRecording(rec.keypoints, rec.fps, rec.bad, rec.source, side=side, times_s=times_s)


def load_recording(path: str | Path, fps: float = 30.0, side: str | None = None) -> HandRecording:
    """Read a ``.npz``, dex-retargeting ``.pkl`` or teleop session ``.mcap`` recording.

    Args:
        path: the file; its suffix picks the format.
        fps: frame rate where the file does not give one.
        side: ``"right"`` / ``"left"``: which hand of a ``.mcap`` session (default
            ``"right"``); the one-hand formats (``.npz``, ``.pkl``) take no side.

    Raises:
        RecordingError: unknown suffix, missing arrays or wrong shapes, a side given for a
            one-hand format; see :func:`load_session_recording` for ``.mcap``.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    if path.suffix == ".mcap":
        return load_session_recording(path, side or "right", fps)
    if side is not None:
        raise RecordingError(
            f"{path}: side={side!r} given, but a {path.suffix} recording holds one hand; "
            "a side applies only to .mcap teleop sessions (both hands)"
        )
    if path.suffix == ".npz":
        try:
            data = np.load(path, allow_pickle=False)
        except Exception as err:  # noqa: BLE001 - not a zip / npy, an empty file, pickled content (refused)
            raise RecordingError(f"{path}: not a readable .npz file ({type(err).__name__}: {err})") from None
        with data:

            def field(key: str) -> np.ndarray:
                try:
                    return np.asarray(data[key], dtype=float if key != "valid" else None)
                except Exception as err:  # noqa: BLE001 - an object (pickled) array, text, a damaged member
                    raise RecordingError(f"{path}: field {key!r}: cannot read as numbers ({err})") from None

            if "fps" in data:
                f = field("fps")
                if f.size != 1 or not np.isfinite(f).all() or not f.reshape(-1)[0] > 0:
                    raise RecordingError(f"{path}: field 'fps' must be one positive number, got {f.tolist()!r:.60}")
                fps = float(f.reshape(-1)[0])
            if "keypoints" in data:
                kp = field("keypoints")
                if kp.ndim != 3 or kp.shape[1:] != (21, 3):
                    raise RecordingError(f"{path}: 'keypoints' must be (T, 21, 3), got {kp.shape}")
            elif "joints26" in data:
                j26 = field("joints26")
                if j26.ndim != 3 or j26.shape[1:] != (26, 3):
                    raise RecordingError(f"{path}: 'joints26' must be (T, 26, 3), got {j26.shape}")
                kp = openxr26_to_mediapipe21(j26)
            else:
                raise RecordingError(f"{path}: needs a 'keypoints' or 'joints26' array, has {list(data)}")
            valid = field("valid") if "valid" in data else None
        if valid is not None and (valid.dtype != bool or valid.shape != (len(kp),)):
            raise RecordingError(f"{path}: 'valid' must be a ({len(kp)},) bool array, got {valid.dtype} {valid.shape}")
        rec = sanitize_frames(list(kp), fps, str(path))
        if valid is not None:
            rec = HandRecording(rec.keypoints, rec.fps, rec.bad | ~valid, rec.source)
        return rec
    if path.suffix in (".pkl", ".pickle"):
        try:
            obj = load_numpy_pickle(path)
        except pickle.UnpicklingError as err:
            raise RecordingError(f"{path}: {err}") from err
        except Exception as err:  # noqa: BLE001 - empty, truncated or not a pickle at all
            raise RecordingError(f"{path}: cannot read pickle ({type(err).__name__}: {err})") from None
        if not isinstance(obj, (list, tuple)):
            raise RecordingError(f"{path}: expected a list of (21, 3) arrays, got {type(obj).__name__}")
        return sanitize_frames(list(obj), fps, str(path))
    raise RecordingError(f"{path}: unknown recording suffix {path.suffix!r} (use .npz, .pkl or .mcap)")
