"""``teleopit export-lerobot SESSIONS... --out DIR``: recorded MCAP sessions -> a LeRobot v3.0 dataset.

Layout written (pyarrow and PyAV; ``lerobot`` itself is not needed, and ``tests/teleop/test_lerobot_roundtrip.py``
reads the result back with the real ``lerobot``)::

    DIR/meta/info.json                                  codebase_version "v3.0", integer fps, features with names
    DIR/meta/stats.json                                 per feature min/max/mean/std/count and q01 q10 q50 q90 q99
    DIR/meta/tasks.parquet                              index ``task`` (the task text), column ``task_index``
    DIR/meta/episodes/chunk-000/file-000.parquet        one row per episode: length, index ranges, files, and
                                                        the episode's ``stats/<feature>/<stat>``
    DIR/data/chunk-000/file-000.parquet                 one row per frame

One session = one episode. Frames are the recorder's ticks that carry both ``/robot/state`` and
``/reference/action`` (the recorder writes a tick's topics with one log time). Columns:
``observation.state`` (43 = 29 body + hands + 2 neck), ``action`` (the absolute 50-D reference:
root pos 3, root quat w,x,y,z 4, 29 body, hands, 2 neck), ``timestamp`` (the tick's log time from the
episode's first tick, s: a lost tick leaves a gap rather than compressing time), ``frame_index``,
``episode_index``, ``index``, ``task_index``; with ``--chunk K`` also ``action.policy`` (K, 52): the
paper's chunk-relative action of frames t..t+K-1 relative to frame t
(:func:`teleopit_teleop.policy_action.policy_action_chunks`). Sizes follow the recorded hands.

Video: the ``/camera/neck/compressed`` JPEG frames become ``observation.images.neck``, one MP4
(``videos/observation.images.neck/chunk-000/file-000.mp4``, all episodes back to back) encoded with PyAV
as LeRobot's own writer encodes (AV1 ``libsvtav1``, ``yuv420p``, a keyframe every 2 frames, crf 30), so
shuffled access decodes at most one extra frame and an episode appended by LeRobot concatenates onto
the file. Each tick shows the newest camera frame logged at or before it, presented at the tick's
``timestamp`` (so LeRobot's timestamp lookup finds it). Without camera frames, or without PyAV, no video is
written (reported in ``info.json``, not an error).
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import os
import sys
from collections import defaultdict
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from mcap.reader import make_reader

from teleopit_envs.robots.g1_constants import JOINT_NAMES
from teleopit_teleop.errors import TeleopitTeleopError
from teleopit_teleop.policy_action import policy_action_chunks
from teleopit_teleop.recording.topics import CAMERA_NECK, REFERENCE_ACTION, ROBOT_STATE

CODEBASE_VERSION = "v3.0"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
VIDEO_KEY = "observation.images.neck"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)  # LeRobot's q01 q10 q50 q90 q99
NECK_NAMES = ("neck_yaw", "neck_pitch")
ROOT_NAMES = ("root_pos_x", "root_pos_y", "root_pos_z", "root_quat_w", "root_quat_x", "root_quat_y", "root_quat_z")


class ExportError(TeleopitTeleopError, ValueError):
    """A session cannot be exported (names the file and the reason)."""


@dataclass(frozen=True)
class Episode:
    """One session's synchronised frames."""

    source: str
    timestamps_s: np.ndarray  # (T,) from the first frame
    state: np.ndarray  # (T, S)
    action: np.ndarray  # (T, A)
    camera_frames: int
    tick_ns: np.ndarray | None = None  # (T,) log times of the ticks
    camera: tuple[np.ndarray, list[bytes]] | None = None  # log times (C,), JPEG bytes
    modes: tuple[str, ...] = ()  # (T,) the runtime mode of each tick ("" where the state carries none)


@dataclass(frozen=True)
class VideoEncoding:
    """How the neck camera is encoded: LeRobot's ``RGBEncoderConfig`` defaults (append-compatible).

    Attributes:
        codec: PyAV encoder name.
        gop: Keyframe interval in frames (LeRobot's ``g``).
        crf: Constant rate factor.
        preset: SVT-AV1 preset (speed; 12 = fastest, LeRobot's default).
    """

    codec: str = "libsvtav1"
    gop: int = 2
    crf: int = 30
    preset: int = 12

    def options(self) -> dict[str, str]:
        """PyAV stream options."""
        return {"g": str(self.gop), "crf": str(self.crf), "preset": str(self.preset)}


def read_session(path: str | Path) -> Episode:
    """The ticks of ``path`` that carry both a state and a reference.

    Raises:
        ExportError: unreadable file, no synchronised frames, or varying widths.
    """

    ticks: dict[int, dict[str, Any]] = defaultdict(dict)
    cams = 0
    cam_t: list[int] = []
    cam_jpeg: list[bytes] = []
    try:
        with open(path, "rb") as fh:
            for _, channel, message in make_reader(fh).iter_messages(topics=[ROBOT_STATE, REFERENCE_ACTION, CAMERA_NECK]):
                if channel.topic == ROBOT_STATE:
                    msg = json.loads(message.data)
                    ticks[message.log_time]["state"] = msg["joint_pos"]
                    ticks[message.log_time]["mode"] = msg.get("mode", "")
                elif channel.topic == REFERENCE_ACTION:
                    ticks[message.log_time]["action"] = json.loads(message.data)["action"]
                elif channel.topic == CAMERA_NECK:
                    cams += 1
                    cam_t.append(message.log_time)
                    cam_jpeg.append(base64.b64decode(json.loads(message.data)["data"]))
    except Exception as exc:
        raise ExportError(f"{path}: cannot read MCAP ({exc}); an unfinished file needs `teleopit recording repair`") from exc
    rows = [(t, v) for t, v in sorted(ticks.items()) if "state" in v and "action" in v]
    if not rows:
        raise ExportError(f"{path}: no tick carries both {ROBOT_STATE} and {REFERENCE_ACTION}")
    widths = {(len(v["state"]), len(v["action"])) for _, v in rows}
    if len(widths) != 1:
        raise ExportError(f"{path}: state/action widths vary within the session: {sorted(widths)}")
    t = np.array([r[0] for r in rows], dtype=np.int64)
    arrays = {}
    for key, topic, field in (("state", ROBOT_STATE, "joint_pos"), ("action", REFERENCE_ACTION, "action")):
        try:
            arrays[key] = np.array([v[key] for _, v in rows], dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ExportError(f"{path}: {topic} field {field} is not numeric ({exc})") from None
        bad = ~np.isfinite(arrays[key]).all(axis=1)
        if bad.any():  # never exported: a NaN joint state would train a policy on garbage
            k = int(np.argmax(bad))
            raise ExportError(
                f"{path}: {topic} field {field} holds NaN/inf at tick {k} (log time {int(t[k])} ns; {int(bad.sum())} ticks)"
            )
    return Episode(str(path), (t - t[0]) * 1e-9, arrays["state"], arrays["action"], cams, t,
                   (np.array(cam_t, dtype=np.int64), cam_jpeg) if cam_jpeg else None,
                   tuple(v["mode"] for _, v in rows))  # fmt: skip


def state_names(width: int) -> list[str]:
    """Names of a ``/robot/state`` row: the G1's 29 body joints, the hand joints, the 2 neck joints.

    The recording does not say which hand model was used, so hand joints are ``{side}_hand_{i}``.
    """

    hands = width - len(JOINT_NAMES) - len(NECK_NAMES)
    if hands < 0:
        return [f"q_{i}" for i in range(width)]
    per_side = [f"{side}_hand_{i}" for side in ("left", "right") for i in range(hands // 2)] if hands % 2 == 0 else [
        f"hand_{i}" for i in range(hands)
    ]  # fmt: skip
    return [*JOINT_NAMES, *per_side, *NECK_NAMES]


def action_names(width: int) -> list[str]:
    """Names of a ``/reference/action`` row: the root pose, then the state's joints."""
    return [*ROOT_NAMES, *state_names(width - len(ROOT_NAMES))]


# ----------------------------------------------------------------------------------------------- statistics
def feature_stats(x: np.ndarray) -> dict[str, np.ndarray]:
    """LeRobot's per-feature statistics of ``x`` (N, ...) over the frames.

    Returns min, max, mean, std (population), count (N, shape (1,)) and the quantiles q01 q10 q50 q90 q99
    (exact, where LeRobot estimates them from a histogram). As in LeRobot's ``compute_episode_stats``, a
    1-D ``x`` gives shape-(1,) values and an ``x`` of more than two axes (``action.policy``, (N, K, D)) is
    pooled over all but the last axis, giving shape (D,) values that broadcast over the chunk.
    """
    x = np.asarray(x, dtype=np.float64)
    flat = x.reshape(-1, x.shape[-1]) if x.ndim > 1 else x[:, None]
    out = {"min": flat.min(0), "max": flat.max(0), "mean": flat.mean(0), "std": flat.std(0)}
    for q, v in zip(QUANTILES, np.quantile(flat, QUANTILES, axis=0)):
        out[f"q{round(q * 100):02d}"] = v
    out["count"] = np.array([len(x)])
    return out


def image_stats(frames: np.ndarray) -> dict[str, np.ndarray]:
    """Per-channel statistics of RGB frames (F, H, W, 3) uint8, scaled to [0, 1], shape (3, 1, 1).

    ``frames`` is a sample of the episode's frames and ``count`` is its size, as in LeRobot's
    ``compute_episode_stats`` (which samples and counts frames, not pixels).
    """
    pixels = frames.reshape(-1, frames.shape[-1]).astype(np.float64) / 255.0
    stats = {k: v.reshape(-1, 1, 1) for k, v in feature_stats(pixels).items() if k != "count"}
    stats["count"] = np.array([len(frames)])
    return stats


def _sample_frames(n: int) -> np.ndarray:
    """Which of ``n`` frames feed the image statistics (LeRobot's heuristic: 100 up to ~500 frames, then n**0.75)."""
    k = min(n, max(100, min(int(n**0.75), 10_000)))
    return np.unique(np.round(np.linspace(0, n - 1, k)).astype(int))


def _as_lists(stats: dict[str, np.ndarray]) -> dict[str, list]:
    return {k: v.tolist() for k, v in stats.items()}


# ----------------------------------------------------------------------------------------------- video
@dataclass(frozen=True)
class VideoResult:
    """What :func:`write_video` wrote.

    Attributes:
        shape: (height, width).
        spans_s: Per episode (from_timestamp, to_timestamp) in the file, s.
        samples: Per episode the frames sampled for the statistics (F, H, W, 3) uint8.
    """

    shape: tuple[int, int]
    spans_s: list[tuple[float, float]]
    samples: list[np.ndarray]


def _tick_frames(ep: Episode) -> np.ndarray:
    """For each tick, the index of the newest camera frame logged at or before it."""
    cam_t, jpegs = ep.camera  # type: ignore[misc]
    return np.clip(np.searchsorted(cam_t, ep.tick_ns, side="right") - 1, 0, len(jpegs) - 1)


def write_video(episodes: list[Episode], path: Path, fps: int, encoding: VideoEncoding = VideoEncoding()) -> VideoResult | None:
    """All episodes' ticks as one MP4 (see the module docstring); ``None`` without frames or without PyAV.

    Frame k of episode e is presented at ``from_e + timestamps_s[k]``; episode e+1 starts one frame period
    after episode e's last frame, where its ``to_timestamp`` is.
    """
    if not all(e.camera is not None for e in episodes):
        return None
    try:
        import av
        from PIL import Image
    except ImportError:
        return None
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its settings banner to stderr below level 1 (errors)
    time_base = Fraction(1, 1000 * fps)  # ticks are ns: 1/(1000 fps) s resolution, << LeRobot's 1e-4 s tolerance
    period = 1000  # one frame in time_base units
    path.parent.mkdir(parents=True, exist_ok=True)
    spans: list[tuple[float, float]] = []
    samples: list[np.ndarray] = []
    shape: tuple[int, int] | None = None
    keep = _SchedulingGuard()  # SVT-AV1 switches the calling thread to SCHED_FIFO 99 when it runs as root
    container = av.open(str(path), "w")
    try:
        stream = None
        offset = 0
        last_pts = -1
        for ep in episodes:
            idx = _tick_frames(ep)
            sampled = set(_sample_frames(len(idx)).tolist())
            picked: list[np.ndarray] = []
            decoded: tuple[int, np.ndarray] | None = None
            pts_list = [max(offset + round(float(t) * 1000 * fps), 0) for t in ep.timestamps_s]
            for k, (i, pts) in enumerate(zip(idx, pts_list)):
                if decoded is None or decoded[0] != int(i):
                    decoded = (int(i), np.asarray(Image.open(io.BytesIO(ep.camera[1][int(i)])).convert("RGB")))  # type: ignore[index]
                rgb = decoded[1]
                if stream is None:
                    shape = (rgb.shape[0], rgb.shape[1])
                    stream = container.add_stream(encoding.codec, rate=fps, options=encoding.options())
                    stream.width, stream.height, stream.pix_fmt = shape[1], shape[0], "yuv420p"
                    stream.time_base = time_base
                    stream.codec_context.time_base = time_base
                if (rgb.shape[0], rgb.shape[1]) != shape:
                    raise ExportError(f"{ep.source}: camera frames change size ({rgb.shape[:2]} after {shape})")
                if k in sampled:
                    picked.append(rgb[:: max(1, rgb.shape[0] // 150), :: max(1, rgb.shape[1] // 150)])
                frame = av.VideoFrame.from_ndarray(rgb, format="rgb24")
                frame.pts = max(pts, last_pts + 1)
                frame.time_base = time_base
                last_pts = frame.pts
                for packet in stream.encode(frame):
                    container.mux(packet)
                keep.restore()
            end = last_pts + period
            spans.append((offset / (1000 * fps), end / (1000 * fps)))
            samples.append(np.stack(picked))
            offset = end
        if stream is not None:
            for packet in stream.encode():
                container.mux(packet)
    finally:
        container.close()
        keep.restore()
    assert shape is not None
    return VideoResult(shape, spans, samples)


class _SchedulingGuard:
    """Puts the calling thread's scheduling policy back as it was when the guard was made.

    SVT-AV1 (the AV1 encoder LeRobot uses) moves the thread that starts it to real-time ``SCHED_FIFO`` priority 99
    when the process may (root). Left so, every later thread and child of the process runs real-time: a spinning
    one then starves the others on its core (the test suite hung on it twice: a Node reader and a viewer child
    that never got the CPU back, with their timeouts unable to fire).
    """

    def __init__(self) -> None:
        self.policy = os.sched_getscheduler(0) if hasattr(os, "sched_getscheduler") else None
        self.param = os.sched_getparam(0) if self.policy is not None else None

    def restore(self) -> None:
        if self.policy is None or os.sched_getscheduler(0) == self.policy:
            return
        try:
            os.sched_setscheduler(0, self.policy, self.param)
        except OSError:  # not permitted: nothing else to do, and nothing was changed by us
            pass


# ----------------------------------------------------------------------------------------------- parquet
def _fixed_list(values: np.ndarray):
    arr = pa.array(values.reshape(-1).astype(np.float32), type=pa.float32())
    for size in reversed(values.shape[1:]):
        arr = pa.FixedSizeListArray.from_arrays(arr, size)
    return arr


def _write_tasks(path: Path, tasks: list[str]) -> None:
    """``meta/tasks.parquet`` as pandas writes a frame indexed by ``task`` (LeRobot reads it with pandas)."""

    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }  # fmt: skip
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    pq.write_table(table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()}), path)


def _check_rate(ep: Episode, fps: int) -> None:
    """The recording's tick rate must be the dataset's (a 10 Hz session exported as 30 fps is refused)."""
    if len(ep.timestamps_s) < 3:
        return
    measured = 1.0 / float(np.median(np.diff(ep.timestamps_s)))
    if abs(measured - fps) > 0.1 * fps:
        raise ExportError(f"{ep.source}: ticks at {measured:.1f} Hz, but --fps is {fps}; export with --fps {round(measured)}")


def export_lerobot(sessions: list[str | Path], out: str | Path, fps: int = 30, chunk: int | None = None,
                   task: str = "teleoperation", robot_type: str = "unitree_g1") -> dict:  # fmt: skip
    """Write the dataset; returns its ``info.json`` content.

    Raises:
        ExportError: bad session, sessions of different widths, a non-integer ``fps``, or a tick rate that is not ``fps``.
    """

    if not sessions:
        raise ExportError("no sessions given")
    if isinstance(fps, bool) or not float(fps).is_integer() or fps < 1:
        raise ExportError(f"fps must be a positive integer (LeRobot's writer needs one), got {fps!r}")
    fps = int(fps)
    episodes = [read_session(s) for s in sessions]
    for ep in episodes:
        _check_rate(ep, fps)
    widths = {(e.state.shape[1], e.action.shape[1]) for e in episodes}
    if len(widths) != 1:
        raise ExportError(f"sessions differ in state/action widths: {sorted(widths)}")
    s_dim, a_dim = widths.pop()
    out = Path(out)
    (out / "meta" / "episodes" / "chunk-000").mkdir(parents=True, exist_ok=True)
    (out / "data" / "chunk-000").mkdir(parents=True, exist_ok=True)

    per_ep: list[dict[str, np.ndarray]] = []
    index = 0
    for e_idx, ep in enumerate(episodes):
        n = len(ep.timestamps_s)
        cols = {
            "observation.state": ep.state.astype(np.float32),
            "action": ep.action.astype(np.float32),
            "timestamp": ep.timestamps_s.astype(np.float32),
            "frame_index": np.arange(n, dtype=np.int64),
            "episode_index": np.full(n, e_idx, dtype=np.int64),
            "index": np.arange(index, index + n, dtype=np.int64),
            "task_index": np.zeros(n, dtype=np.int64),
        }
        if chunk:
            cols["action.policy"] = policy_action_chunks(ep.action, chunk).astype(np.float32)
        per_ep.append(cols)
        index += n
    data = {k: np.concatenate([c[k] for c in per_ep]) for k in per_ep[0]}
    table = pa.table({k: (_fixed_list(v) if v.ndim > 1 else pa.array(v)) for k, v in data.items()})
    pq.write_table(table, out / DATA_PATH.format(chunk_index=0, file_index=0))
    video = write_video(episodes, out / VIDEO_PATH.format(video_key=VIDEO_KEY, chunk_index=0, file_index=0), fps)

    ep_rows: list[dict[str, Any]] = []
    start = 0
    for e_idx, (ep, cols) in enumerate(zip(episodes, per_ep)):
        n = len(ep.timestamps_s)
        row: dict[str, Any] = {"episode_index": e_idx, "tasks": [task], "length": n, "data/chunk_index": 0, "data/file_index": 0,
                               "dataset_from_index": start, "dataset_to_index": start + n,
                               "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0}  # fmt: skip
        if video is not None:
            f, t = video.spans_s[e_idx]
            row.update({f"videos/{VIDEO_KEY}/chunk_index": 0, f"videos/{VIDEO_KEY}/file_index": 0,
                        f"videos/{VIDEO_KEY}/from_timestamp": f, f"videos/{VIDEO_KEY}/to_timestamp": t})  # fmt: skip
        stats = {k: feature_stats(v) for k, v in cols.items()}
        if video is not None:
            stats[VIDEO_KEY] = image_stats(video.samples[e_idx])
        for feature, fs in stats.items():
            for name, value in fs.items():
                row[f"stats/{feature}/{name}"] = value.tolist()
        ep_rows.append(row)
        start += n
    pq.write_table(pa.Table.from_pylist(ep_rows), out / EPISODES_PATH)
    _write_tasks(out / "meta" / "tasks.parquet", [task])

    names = state_names(s_dim)
    features: dict[str, dict] = {
        "observation.state": {"dtype": "float32", "shape": [s_dim], "names": names},
        "action": {"dtype": "float32", "shape": [a_dim], "names": action_names(a_dim)},
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
    }
    if chunk:
        features["action.policy"] = {"dtype": "float32", "shape": [chunk, a_dim + 2], "names": None}
    enc = VideoEncoding()
    if video is not None:
        features[VIDEO_KEY] = {"dtype": "video", "shape": [video.shape[0], video.shape[1], 3],
                               "names": ["height", "width", "channels"],
                               "info": {"video.height": video.shape[0], "video.width": video.shape[1], "video.codec": "av1",
                                        "video.pix_fmt": "yuv420p", "video.fps": fps, "video.channels": 3,
                                        "video.g": enc.gop, "video.crf": enc.crf, "video.preset": enc.preset,
                                        "video.fast_decode": 0, "video.video_backend": "pyav", "video.extra_options": {},
                                        "has_audio": False, "is_depth_map": False}}  # fmt: skip
    info = {
        "codebase_version": CODEBASE_VERSION, "robot_type": robot_type, "total_episodes": len(episodes),
        "total_frames": index, "total_tasks": 1, "chunks_size": 1000, "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 500, "fps": fps, "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH, "video_path": VIDEO_PATH if video is not None else None, "features": features,
        "teleopit": {"action": "absolute reference (root pos 3, root quat wxyz 4, joints)", "policy_action_chunk": chunk,
                     "timestamp": "tick log time from the episode's first tick (s)",
                     "sources": [e.source for e in episodes],
                     "video": "written" if video is not None else "not written: no neck-camera frames or no PyAV"},
    }  # fmt: skip
    (out / "meta" / "info.json").write_text(json.dumps(info, indent=2))
    stats_all = {k: feature_stats(v) for k, v in data.items()}
    if video is not None:
        stats_all[VIDEO_KEY] = image_stats(np.concatenate(video.samples))
    (out / "meta" / "stats.json").write_text(json.dumps({k: _as_lists(v) for k, v in stats_all.items()}, indent=1))
    return info


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="teleopit export-lerobot", description="MCAP sessions -> LeRobot v3.0 dataset.")
    p.add_argument("sessions", nargs="+", help="recorded .mcap sessions (one episode each)")
    p.add_argument("--out", required=True, help="dataset folder")
    p.add_argument("--fps", type=int, default=30, help="recording rate, an integer (default 30)")
    p.add_argument("--chunk", type=int, default=None, help="add action.policy: the 52-D chunk-relative action, K steps")
    p.add_argument("--task", default="teleoperation", help="task text")
    args = p.parse_args(argv)
    try:
        info = export_lerobot(args.sessions, args.out, args.fps, args.chunk, args.task)
    except (ExportError, OSError) as exc:
        print(f"export-lerobot: {exc}", file=sys.stderr)
        return 2
    f = info["features"]
    print(f"export-lerobot: {info['total_episodes']} episodes, {info['total_frames']} frames -> {args.out} "
          f"(observation.state {f['observation.state']['shape']}, action {f['action']['shape']}; "
          f"{'video ' + str(f[VIDEO_KEY]['shape']) if VIDEO_KEY in f else 'no video'})")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
