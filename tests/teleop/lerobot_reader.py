"""Read a teleopit LeRobot export with the real ``lerobot`` and append an episode with LeRobot's own writer.

Runs in the separate Python >= 3.12 venv that ``make lerobot-venv`` builds (``lerobot`` is not one of the
project's extras); ``tests/teleop/test_lerobot_roundtrip.py`` starts it and checks what it prints, one JSON
object::

    python tests/teleop/lerobot_reader.py DATASET_DIR FRAMES_JSON

``FRAMES_JSON`` lists the frame indices to read back. Nothing here knows how teleopit writes the dataset:
every value comes from ``lerobot``'s own loader, statistics code and writer. The caller sets
``HF_HUB_OFFLINE=1`` (the dataset is local).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.datasets.compute_stats import compute_episode_stats

REPO_ID = "teleopit/roundtrip"
IMAGE_KEY = "observation.images.neck"
APPENDED_TASK = "wave with the right hand"


def frame_record(item: dict) -> dict:
    """The values of one ``dataset[i]`` that the test compares."""
    rec = {
        "task": item["task"],
        "timestamp": float(item["timestamp"]),
        "frame_index": int(item["frame_index"]),
        "episode_index": int(item["episode_index"]),
        "state": item["observation.state"].tolist(),
        "action": item["action"].tolist(),
    }
    if IMAGE_KEY in item:
        img = item[IMAGE_KEY]  # (3, H, W) float in [0, 1]
        rec["image_shape"] = list(img.shape)
        rec["image_channel_mean"] = img.mean(dim=(1, 2)).tolist()
    return rec


def episode_stats_columns(root: Path) -> tuple[list[str], pd.DataFrame]:
    frames = [pd.read_parquet(p) for p in sorted((root / "meta" / "episodes").glob("*/*.parquet"))]
    df = pd.concat(frames, ignore_index=True)
    return list(df.columns), df


def main() -> int:
    root = Path(sys.argv[1])
    wanted = json.loads(Path(sys.argv[2]).read_text())
    out: dict = {}

    ds = LeRobotDataset(REPO_ID, root=root, video_backend="pyav")
    out["fps"] = ds.meta.fps
    out["fps_type"] = type(ds.meta.fps).__name__
    out["num_episodes"] = ds.num_episodes
    out["num_frames"] = ds.num_frames
    out["tasks_index"] = list(ds.meta.tasks.index)
    out["names"] = {k: ds.meta.features[k]["names"] for k in ("observation.state", "action")}
    out["frames"] = {str(i): frame_record(ds[i]) for i in wanted}
    out["stats"] = {k: {s: list(np.asarray(v).shape) for s, v in fs.items()} for k, fs in ds.meta.stats.items()}

    # Per-episode statistics as LeRobot stores them, against LeRobot's own compute_episode_stats on the data.
    columns, eps = episode_stats_columns(root)
    out["episode_columns"] = columns
    ep0 = ds.hf_dataset.filter(lambda r: r["episode_index"] == 0).with_format("numpy")
    mine = {k: np.stack(ep0[k]) for k in ("observation.state", "action")}
    theirs = compute_episode_stats(mine, {k: ds.meta.features[k] for k in mine})
    diffs = {}
    for feature, fs in theirs.items():
        for stat, value in fs.items():
            stored = np.asarray(eps.loc[0, f"stats/{feature}/{stat}"], dtype=np.float64)
            span = np.maximum(np.asarray(fs["max"]) - np.asarray(fs["min"]), 1.0)  # absolute where the range is below 1
            diffs[f"{feature}/{stat}"] = float(np.max(np.abs(stored - np.asarray(value, dtype=np.float64)) / span))
    out["episode_stats_rel_diff"] = diffs

    # A shuffled batch, as a training loop would draw it.
    loader = torch.utils.data.DataLoader(ds, batch_size=8, shuffle=True, num_workers=0)
    batch = next(iter(loader))
    out["batch"] = {"state": list(batch["observation.state"].shape), "task": list(batch["task"])}
    if IMAGE_KEY in batch:
        out["batch"]["image"] = list(batch[IMAGE_KEY].shape)

    # Append one episode with LeRobot's writer (its default encoder), then load the dataset again.
    first = ds[0]
    n_new = 12
    writer = LeRobotDataset.resume(REPO_ID, root=root)
    appended_state = []
    for k in range(n_new):
        frame = {"observation.state": (first["observation.state"] + 0.01 * k).numpy(),
                 "action": (first["action"] - 0.01 * k).numpy(), "task": APPENDED_TASK}  # fmt: skip
        for key, ft in writer.meta.features.items():
            if key in frame or key in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
                continue
            if ft["dtype"] == "video":
                h, w, c = ft["shape"]
                frame[key] = np.full((h, w, c), 40 + 10 * k, dtype=np.uint8)
            else:
                frame[key] = np.zeros(ft["shape"], dtype=np.float32)
        appended_state.append(frame["observation.state"].tolist())
        writer.add_frame(frame)
    writer.save_episode()
    writer.finalize()

    again = LeRobotDataset(REPO_ID, root=root, video_backend="pyav")
    new_ep = again.num_episodes - 1
    start = int(again.meta.episodes[new_ep]["dataset_from_index"])
    out["after_append"] = {
        "num_episodes": again.num_episodes,
        "num_frames": again.num_frames,
        "tasks_index": list(again.meta.tasks.index),
        "new_first": frame_record(again[start]),
        "new_last": frame_record(again[start + n_new - 1]),
        "appended_state_first": appended_state[0],
        "old": {str(i): frame_record(again[i]) for i in wanted},
        "stats_count": {k: np.asarray(v["count"]).tolist() for k, v in again.meta.stats.items() if "count" in v},
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
