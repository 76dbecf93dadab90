"""The LeRobot export's files as LeRobot's loader and writer need them, checked without ``lerobot``
(``test_lerobot_roundtrip.py`` reads them with the real package): pandas' index metadata on the tasks
table, an integer fps, per-episode statistics and no extra episode column, quantiles, names, the tick times
as ``timestamp``, a keyframe every 2 frames, and the refusals."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from lerobot_sessions import write_session

from teleopit_teleop.lerobot_export import ExportError, export_lerobot, main, state_names

av = pytest.importorskip("av", reason="the export writes its video with PyAV (installed with the [teleop] extra, by aiortc)")

STATS = {"min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("export")
    session = write_session(tmp / "s.mcap")
    info = export_lerobot([tmp / "s.mcap"], tmp / "ds", task="stack the blocks")
    return tmp / "ds", info, session


def test_tasks_table_is_indexed_by_the_task_text(exported):
    root, _, _ = exported
    table = pq.read_table(root / "meta" / "tasks.parquet")
    assert json.loads(table.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    assert table.to_pydict() == {"task_index": [0], "task": ["stack the blocks"]}


def test_info_fps_names_and_timestamps(exported):
    root, info, s = exported
    assert info["fps"] == 30 and isinstance(json.loads((root / "meta" / "info.json").read_text())["fps"], int)
    names = info["features"]["observation.state"]["names"]
    assert names == state_names(43) and names[0] == "left_hip_pitch_joint" and names[-2:] == ["neck_yaw", "neck_pitch"]
    assert info["features"]["action"]["names"][:4] == ["root_pos_x", "root_pos_y", "root_pos_z", "root_quat_w"]
    ts = np.array(pq.read_table(root / "data" / "chunk-000" / "file-000.parquet").column("timestamp").to_pylist())
    np.testing.assert_allclose(ts, (s.tick_ns - s.tick_ns[0]) * 1e-9, atol=1e-6)
    assert ts[40] - ts[39] > 2.5 / 30  # the two lost ticks are a gap, not compressed away


def test_episode_rows_carry_stats_and_nothing_else(exported):
    root, info, s = exported
    row = pq.read_table(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()[0]
    assert "source" not in row and info["teleopit"]["sources"] == [str(root.parent / "s.mcap")]
    for feature in ("observation.state", "action", "timestamp", "observation.images.neck"):
        assert {k.rsplit("/", 1)[1] for k in row if k.startswith(f"stats/{feature}/")} == STATS
    np.testing.assert_allclose(row["stats/observation.state/q50"], np.quantile(s.state, 0.5, axis=0), atol=1e-6)
    assert np.array(row["stats/observation.images.neck/mean"]).shape == (3, 1, 1)
    assert row["stats/observation.state/count"] == [90]


def test_dataset_stats_have_quantiles(exported):
    root, _, s = exported
    stats = json.loads((root / "meta" / "stats.json").read_text())
    assert set(stats["observation.state"]) == STATS and set(stats["observation.images.neck"]) == STATS
    np.testing.assert_allclose(stats["action"]["q99"], np.quantile(s.action, 0.99, axis=0), atol=1e-6)
    red = np.array(stats["observation.images.neck"]["max"]).ravel()[0]
    assert 0.0 < red <= 1.0  # scaled to [0, 1] like LeRobot's image statistics


def test_video_has_a_keyframe_every_two_frames_at_the_tick_times(exported):
    root, info, s = exported
    path = root / "videos" / "observation.images.neck" / "chunk-000" / "file-000.mp4"
    with av.open(str(path)) as c:
        stream = c.streams.video[0]
        frames = [(float(f.pts * f.time_base), f.key_frame) for f in c.decode(stream)]
    assert len(frames) == 90 and stream.codec_context.name in {"libdav1d", "av1", "libaom-av1"}
    assert all(key for _, key in frames[::2])
    np.testing.assert_allclose([t for t, _ in frames], (s.tick_ns - s.tick_ns[0]) * 1e-9, atol=1e-4)
    assert info["features"]["observation.images.neck"]["info"]["video.g"] == 2


def test_refusals_name_the_reason(tmp_path, capsys):
    write_session(tmp_path / "s.mcap", n=10, gap_at=None)
    with pytest.raises(ExportError, match="positive integer"):
        export_lerobot([tmp_path / "s.mcap"], tmp_path / "a", fps=29.97)
    with pytest.raises(ExportError, match=r"ticks at 3\d\.\d Hz, but --fps is 10"):
        export_lerobot([tmp_path / "s.mcap"], tmp_path / "b", fps=10)
    assert main([str(tmp_path / "s.mcap"), "--out", str(tmp_path / "c"), "--fps", "10"]) == 2
    assert "--fps 30" in capsys.readouterr().err


def test_the_export_leaves_the_scheduling_policy_as_it_was(tmp_path):
    # SVT-AV1 moves the thread that starts it to SCHED_FIFO 99 when it may (root): afterwards every thread and child
    # of the process ran real-time, and a spinning child starved the rest (two hung test runs).
    import os

    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    write_session(tmp_path / "s.mcap")
    export_lerobot([tmp_path / "s.mcap"], tmp_path / "ds", task="t")
    assert (tmp_path / "ds" / "videos").exists()
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
