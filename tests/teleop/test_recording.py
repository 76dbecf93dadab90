"""MCAP recorder: topics, duration, ENOSPC fault injection, kill -9 and repair."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from teleopit_teleop.bridge.tracking import encode_tracking
from teleopit_teleop.cli import recording_repair_main
from teleopit_teleop.recording import topics as T
from teleopit_teleop.recording.mcap_writer import McapRecorder, RecorderConfig
from teleopit_teleop.recording.repair import RepairError, repair_mcap
from teleopit_teleop.session import load_session


def read_all(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        out = [(ch.topic, json.loads(m.data), m.log_time, sc) for sc, ch, m in reader.iter_messages()]
        summary = reader.get_summary()
    return out, summary


def test_records_every_topic_with_json_schemas(tmp_path, short_session):
    path = tmp_path / "rec.mcap"
    with McapRecorder(path) as rec:
        t = 1_000_000_000
        rec.write(T.ROBOT_STATE, T.robot_state_msg(t, np.zeros(43), np.zeros(43), mode="STANDING"), t)
        rec.write(T.REFERENCE_ACTION, T.reference_action_msg(t, np.arange(50.0)), t)
        rec.write(T.XR_RAW, T.xr_raw_msg(t, encode_tracking(short_session.frames[0])), t)
        rec.write(T.CAMERA_NECK, T.compressed_image_msg(t, b"\xff\xd8jpeg"), t)
        rec.write(T.EVENTS, T.event_msg(t, "mode", "STANDING"), t)
    msgs, summary = read_all(path)
    # The recorder adds its Foxglove views right after their source message (recording/foxglove.py).
    assert [m[0] for m in msgs] == [T.ROBOT_STATE, "/tf", "/scene", T.REFERENCE_ACTION, T.XR_RAW, T.CAMERA_NECK, T.EVENTS, "/log"]
    assert len(msgs[0][1]["joint_pos"]) == 43 and len(msgs[3][1]["action"]) == 50
    assert all(m[3].encoding == "jsonschema" for m in msgs)
    assert {c.message_encoding for c in summary.channels.values()} == {"json"}
    assert summary.statistics.chunk_count >= 1
    # A recording's /xr/raw can be replayed as a session.
    assert len(load_session(path).frames) == 1


def test_bad_payloads_are_dropped_and_counted(tmp_path):
    with McapRecorder(tmp_path / "r.mcap") as rec:
        assert not rec.write("/nope", {"a": 1})
        assert not rec.write(T.EVENTS, {"x": float("nan")})
        assert not rec.write(T.EVENTS, {"x": object()})
        assert rec.write(T.EVENTS, T.event_msg(0, "ok"))
    assert rec.dropped == {"unknown_topic": 1, "bad_payload": 2}


def test_duration_counts_from_first_state(tmp_path):
    rec = McapRecorder(tmp_path / "d.mcap", RecorderConfig(duration_s=1.0))
    for k in range(10):  # events before the first state do not start the clock
        assert rec.write(T.EVENTS, T.event_msg(k, "pre"), k)
    accepted = 0
    for k in range(60):  # 30 Hz for 2 s
        t = 5_000_000_000 + int(k * 1e9 / 30)
        accepted += rec.write(T.ROBOT_STATE, T.robot_state_msg(t, np.zeros(43)), t)
    assert rec.done and accepted == 30
    assert rec.close()
    msgs, _ = read_all(tmp_path / "d.mcap")
    assert sum(m[0] == T.ROBOT_STATE for m in msgs) == 30


class FullDisk:
    """A stream that accepts ``budget`` bytes and then raises ENOSPC."""

    def __init__(self, path: str, budget: int) -> None:
        self.fh = open(path, "wb")  # noqa: SIM115 - closed by close()
        self.budget = budget
        self.pos = 0

    def write(self, data: bytes) -> int:
        if self.pos + len(data) > self.budget:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.fh.write(data)
        self.pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:
        self.fh.flush()

    def close(self) -> None:
        self.fh.close()


def test_enospc_stops_recording_while_caller_continues(tmp_path):
    path = tmp_path / "full.mcap"  # no Foxglove views: their /tf + /scene (~9 kB a state) would fill this 12 kB disk at once
    rec = McapRecorder(
        path, RecorderConfig(chunk_size_bytes=2000, compression="none", foxglove=False), opener=lambda p: FullDisk(p, 12000)
    )
    control_steps = 0
    results = []
    for k in range(500):  # the control loop keeps running whatever the recorder does
        results.append(rec.write(T.ROBOT_STATE, T.robot_state_msg(k, np.full(43, k * 0.01)), k))
        control_steps += 1
    assert control_steps == 500
    assert rec.failed and "No space left on device" in rec.error and "repair" in rec.error
    assert results[0] and not results[-1] and not rec.active
    assert rec.close() is False
    report = repair_mcap(path, tmp_path / "fixed.mcap")
    assert 0 < report.messages_recovered == rec.durable_messages < 500
    msgs, _ = read_all(tmp_path / "fixed.mcap")
    assert len(msgs) == report.messages_recovered


CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from teleopit_teleop.recording import topics as T
    from teleopit_teleop.recording.mcap_writer import McapRecorder, RecorderConfig
    rec = McapRecorder(sys.argv[1], RecorderConfig(chunk_period_s=0.05))
    last = 0
    for k in range(100000):
        t = 1_000_000_000 + k * 33_333_333
        rec.write(T.ROBOT_STATE, T.robot_state_msg(t, np.full(43, k * 1e-3)), t)
        rec.write(T.REFERENCE_ACTION, T.reference_action_msg(t, np.zeros(50)), t)
        if rec.chunks_closed != last:
            last = rec.chunks_closed
            print(rec.durable_messages, flush=True)
        time.sleep(0.002)
    """
)


def test_kill_9_loses_at_most_the_last_chunk(tmp_path):
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True)
    durable = 0
    try:
        deadline = time.monotonic() + 20.0
        while durable < 60 and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            durable = int(line)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    assert durable >= 60, "child did not record"
    with pytest.raises(McapError):
        read_all(path)  # unfinished: no summary/footer
    assert recording_repair_main([str(path)]) == 0
    assert (tmp_path / "killed.mcap.unfinished").exists()
    msgs, _summary = read_all(path)
    assert len(msgs) >= durable  # every message of every closed chunk survived
    states = [m[1] for m in msgs if m[0] == T.ROBOT_STATE]
    assert [s["timestamp_ns"] for s in states] == sorted(s["timestamp_ns"] for s in states)
    assert len(states[-1]["joint_pos"]) == 43


def test_repair_refuses_non_mcap(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"hello world")
    with pytest.raises(RepairError, match="magic"):
        repair_mcap(bad, tmp_path / "y.mcap")
    assert recording_repair_main([str(bad), "--out", str(tmp_path / "y.mcap")]) == 2


def test_repair_of_a_finished_file_keeps_everything(tmp_path):
    path = tmp_path / "ok.mcap"
    with McapRecorder(path, RecorderConfig(chunk_size_bytes=500)) as rec:
        for k in range(100):
            rec.write(T.EVENTS, T.event_msg(k, "tick"), k)
    report = repair_mcap(path, tmp_path / "copy.mcap")
    assert report.was_finished and report.messages_recovered == 200 and report.chunks_recovered > 1  # + their /log lines


def test_config_validates():
    with pytest.raises(ValueError, match="compression"):
        RecorderConfig(compression="bz2")
    with pytest.raises(ValueError, match="duration_s"):
        RecorderConfig(duration_s=0)
