"""``teleopit export-lerobot SESSIONS... --out DIR``: recorded MCAP sessions -> a LeRobot v3.0 dataset.

Layout written (pyarrow only; ``lerobot`` itself is not needed)::

    DIR/meta/info.json                                  codebase_version "v3.0", fps, features, paths
    DIR/meta/stats.json                                 per feature min / max / mean / std / count
    DIR/meta/tasks.parquet                              task_index, task
    DIR/meta/episodes/chunk-000/file-000.parquet        one row per episode (length, index ranges, file)
    DIR/data/chunk-000/file-000.parquet                 one row per frame

One session = one episode. Frames are the recorder's 30 Hz ticks that carry both ``/robot/state``
and ``/reference/action`` (the recorder writes a tick's topics with one log time). Columns:
``observation.state`` (43 = 29 body + hands + 2 neck), ``action`` (the absolute 50-D reference:
root pos 3, root quat w,x,y,z 4, 29 body, hands, 2 neck), ``timestamp``, ``frame_index``,
``episode_index``, ``index``, ``task_index``; with ``--chunk K`` also ``action.policy`` (K, 52): the
paper's chunk-relative action of frames t..t+K-1 relative to frame t
(:func:`teleopit_teleop.policy_action.policy_action_chunks`). Sizes follow the recorded hands.
Video: the ``/camera/neck/compressed`` JPEG frames become ``observation.images.neck``, one MP4
(``videos/observation.images.neck/chunk-000/file-000.mp4``, all episodes back to back, H.264 through
imageio-ffmpeg) at the dataset rate: each tick shows the newest camera frame logged at or before it.
Without camera frames, or without an encoder, no video is written (reported, not an error).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from teleopit_teleop.policy_action import policy_action_chunks
from teleopit_teleop.recording.topics import CAMERA_NECK, REFERENCE_ACTION, ROBOT_STATE

CODEBASE_VERSION = "v3.0"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"


class ExportError(ValueError):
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


def read_session(path: str | Path) -> Episode:
    """The ticks of ``path`` that carry both a state and a reference.

    Raises:
        ExportError: unreadable file, no synchronised frames, or varying widths.
    """
    from mcap.reader import make_reader

    ticks: dict[int, dict[str, Any]] = defaultdict(dict)
    cams = 0
    cam_t: list[int] = []
    cam_jpeg: list[bytes] = []
    try:
        with open(path, "rb") as fh:
            for _, channel, message in make_reader(fh).iter_messages():
                if channel.topic == ROBOT_STATE:
                    msg = json.loads(message.data)
                    ticks[message.log_time]["state"] = msg["joint_pos"]
                    ticks[message.log_time]["mode"] = msg.get("mode", "")
                elif channel.topic == REFERENCE_ACTION:
                    ticks[message.log_time]["action"] = json.loads(message.data)["action"]
                elif channel.topic == CAMERA_NECK:
                    import base64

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
    return Episode(str(path), (t - t[0]) * 1e-9, np.array([v["state"] for _, v in rows]),
                   np.array([v["action"] for _, v in rows]), cams, t,
                   (np.array(cam_t, dtype=np.int64), cam_jpeg) if cam_jpeg else None,
                   tuple(v["mode"] for _, v in rows))  # fmt: skip


VIDEO_KEY = "observation.images.neck"


def write_video(episodes: list[Episode], path: Path, fps: float) -> tuple[int, int] | None:
    """All episodes' ticks as one MP4; returns (height, width), or ``None`` (no frames / no encoder)."""
    import io

    if not all(e.camera is not None for e in episodes):
        return None
    try:
        import imageio.v2 as imageio
        from PIL import Image
    except ImportError:
        return None
    path.parent.mkdir(parents=True, exist_ok=True)
    shape = None
    try:
        writer = imageio.get_writer(str(path), fps=fps, codec="libx264", macro_block_size=1, pixelformat="yuv420p")
    except Exception:  # noqa: BLE001 - no ffmpeg: skip the video
        return None
    with writer:
        for ep in episodes:
            cam_t, jpegs = ep.camera  # type: ignore[misc]
            idx = np.clip(np.searchsorted(cam_t, ep.tick_ns, side="right") - 1, 0, len(jpegs) - 1)
            cache: dict[int, np.ndarray] = {}
            for i in idx:
                if int(i) not in cache:
                    cache = {int(i): np.asarray(Image.open(io.BytesIO(jpegs[int(i)])).convert("RGB"))}
                frame = cache[int(i)]
                shape = frame.shape[:2]
                writer.append_data(frame)
    return shape


def _stats(x: np.ndarray) -> dict[str, list]:
    x = x.reshape(x.shape[0], -1) if x.ndim > 1 else x[:, None]
    return {"min": x.min(0).tolist(), "max": x.max(0).tolist(), "mean": x.mean(0).tolist(), "std": x.std(0).tolist(),
            "count": [int(x.shape[0])]}  # fmt: skip


def _fixed_list(values: np.ndarray):
    import pyarrow as pa

    arr = pa.array(values.reshape(-1).astype(np.float32), type=pa.float32())
    for size in reversed(values.shape[1:]):
        arr = pa.FixedSizeListArray.from_arrays(arr, size)
    return arr


def export_lerobot(sessions: list[str | Path], out: str | Path, fps: float = 30.0, chunk: int | None = None,
                   task: str = "teleoperation", robot_type: str = "unitree_g1") -> dict:  # fmt: skip
    """Write the dataset; returns its ``info.json`` content.

    Raises:
        ExportError: bad session, or sessions of different widths.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not sessions:
        raise ExportError("no sessions given")
    episodes = [read_session(s) for s in sessions]
    widths = {(e.state.shape[1], e.action.shape[1]) for e in episodes}
    if len(widths) != 1:
        raise ExportError(f"sessions differ in state/action widths: {sorted(widths)}")
    s_dim, a_dim = widths.pop()
    out = Path(out)
    (out / "meta" / "episodes" / "chunk-000").mkdir(parents=True, exist_ok=True)
    (out / "data" / "chunk-000").mkdir(parents=True, exist_ok=True)

    cols: dict[str, list] = defaultdict(list)
    ep_rows: list[dict] = []
    index = 0
    for e_idx, ep in enumerate(episodes):
        n = len(ep.timestamps_s)
        cols["observation.state"].append(ep.state)
        cols["action"].append(ep.action)
        if chunk:
            cols["action.policy"].append(policy_action_chunks(ep.action, chunk))
        cols["timestamp"].append(np.arange(n) / fps)  # the recorder's fixed-rate ticks
        cols["frame_index"].append(np.arange(n))
        cols["episode_index"].append(np.full(n, e_idx))
        cols["index"].append(np.arange(index, index + n))
        cols["task_index"].append(np.zeros(n, dtype=np.int64))
        ep_rows.append({"episode_index": e_idx, "tasks": [task], "length": n, "dataset_from_index": index,
                        "dataset_to_index": index + n, "data/chunk_index": 0, "data/file_index": 0,
                        "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0, "source": ep.source})  # fmt: skip
        index += n
    data = {k: np.concatenate(v) for k, v in cols.items()}
    table = pa.table({
        k: (_fixed_list(v) if v.ndim > 1 else pa.array(v.astype(np.float32 if k == "timestamp" else np.int64)))
        for k, v in data.items()
    })  # fmt: skip
    pq.write_table(table, out / DATA_PATH.format(chunk_index=0, file_index=0))
    video_shape = write_video(episodes, out / VIDEO_PATH.format(video_key=VIDEO_KEY, chunk_index=0, file_index=0), fps)
    if video_shape is not None:
        t0 = 0.0
        for row, ep in zip(ep_rows, episodes):
            dur = len(ep.timestamps_s) / fps
            row.update({f"videos/{VIDEO_KEY}/chunk_index": 0, f"videos/{VIDEO_KEY}/file_index": 0,
                        f"videos/{VIDEO_KEY}/from_timestamp": t0, f"videos/{VIDEO_KEY}/to_timestamp": t0 + dur})  # fmt: skip
            t0 += dur
    pq.write_table(pa.Table.from_pylist(ep_rows), out / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    pq.write_table(pa.table({"task_index": [0], "task": [task]}), out / "meta" / "tasks.parquet")

    features: dict[str, dict] = {
        "observation.state": {"dtype": "float32", "shape": [s_dim], "names": None},
        "action": {"dtype": "float32", "shape": [a_dim], "names": None},
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
    }
    if chunk:
        features["action.policy"] = {"dtype": "float32", "shape": [chunk, a_dim + 2], "names": None}
    if video_shape is not None:
        features[VIDEO_KEY] = {"dtype": "video", "shape": [video_shape[0], video_shape[1], 3],
                               "names": ["height", "width", "channels"],
                               "info": {"video.fps": fps, "video.codec": "h264", "video.pix_fmt": "yuv420p",
                                        "video.is_depth_map": False, "has_audio": False}}  # fmt: skip
    info = {
        "codebase_version": CODEBASE_VERSION, "robot_type": robot_type, "total_episodes": len(episodes),
        "total_frames": index, "total_tasks": 1, "chunks_size": 1000, "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 500, "fps": fps, "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH, "video_path": VIDEO_PATH if video_shape is not None else None, "features": features,
        "teleopit": {"action": "absolute reference (root pos 3, root quat wxyz 4, joints)", "policy_action_chunk": chunk,
                     "video": "written" if video_shape is not None else "not written: no neck-camera frames or no encoder"},
    }  # fmt: skip
    (out / "meta" / "info.json").write_text(json.dumps(info, indent=2))
    stats = {k: _stats(v) for k, v in data.items()}
    (out / "meta" / "stats.json").write_text(json.dumps(stats))
    return info


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="teleopit export-lerobot", description="MCAP sessions -> LeRobot v3.0 dataset.")
    p.add_argument("sessions", nargs="+", help="recorded .mcap sessions (one episode each)")
    p.add_argument("--out", required=True, help="dataset folder")
    p.add_argument("--fps", type=float, default=30.0, help="recording rate (default 30)")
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
