"""Cross-process latest-only channel and the fixed-rate recording loop."""

from __future__ import annotations

import multiprocessing as mp
import time

import numpy as np
import pytest
from mcap.reader import make_reader

from teleopit_teleop.recording import topics as T
from teleopit_teleop.recording.loop import RecordingLoop
from teleopit_teleop.recording.mcap_writer import McapRecorder, RecorderConfig
from teleopit_teleop.shm_channel import ShmLatestArray


def _writer(name: str, count: int) -> None:
    ch = ShmLatestArray((64,), name=name)
    for k in range(1, count + 1):
        ch.publish(np.full(64, float(k)), stamp_ns=k)
        if k % 100 == 0:
            time.sleep(0.001)  # a real writer publishes at <= 200 Hz
    ch.close()


def test_shm_channel_reads_are_never_torn():
    ch = ShmLatestArray((64,))
    try:
        assert ch.read() is None
        proc = mp.get_context("spawn").Process(target=_writer, args=(ch.name, 20000))
        proc.start()
        seen = []
        deadline = time.monotonic() + 20.0
        while proc.is_alive() and time.monotonic() < deadline:
            msg = ch.read()
            if msg is not None:
                assert np.all(msg.value == msg.value[0]), "torn read"
                assert msg.value[0] == msg.seq == msg.stamp_ns
                seen.append(msg.seq)
        proc.join(timeout=10)
        assert proc.exitcode == 0
        assert seen == sorted(seen)
        assert ch.read().seq == 20000
    finally:
        ch.close()
        ch.unlink()


def test_shm_channel_checks_shape():
    ch = ShmLatestArray((2, 3))
    try:
        with pytest.raises(ValueError, match="shape"):
            ch.publish(np.zeros(6))
    finally:
        ch.close()
        ch.unlink()


def test_recording_loop_writes_synchronised_ticks(tmp_path):
    rec = McapRecorder(tmp_path / "loop.mcap", RecorderConfig(duration_s=0.3))
    events = [T.event_msg(0, "mode", "STANDING"), T.event_msg(0, "stale", "reference")]
    taps = {
        T.ROBOT_STATE: lambda: T.robot_state_msg(time.time_ns(), np.zeros(43)),
        T.REFERENCE_ACTION: lambda: T.reference_action_msg(time.time_ns(), np.zeros(50)),
        T.EVENTS: lambda: [events.pop()] if events else None,
        T.XR_RAW: lambda: 1 / 0,  # a broken tap is counted, not fatal
    }
    loop = RecordingLoop(rec, taps, rate_hz=30.0)
    loop.start()
    assert loop.finished.wait(3.0)  # ends by itself once the duration is reached
    loop.stop()
    assert rec.close()
    # paced at 30 Hz for 0.3 s: never more ticks than that (a loaded machine may only give fewer)
    assert loop.tap_errors == loop.ticks and 2 <= loop.ticks <= 12
    assert 0 < loop.achieved_rate_hz <= 30.0 * 1.2
    with open(tmp_path / "loop.mcap", "rb") as fh:
        msgs = [(c.topic, m.log_time) for _, c, m in make_reader(fh).iter_messages()]
    state_t = [t for topic, t in msgs if topic == T.ROBOT_STATE]
    ref_t = [t for topic, t in msgs if topic == T.REFERENCE_ACTION]
    assert len(state_t) in (9, 10) and ref_t[: len(state_t)] == state_t  # 0.3 s at 30 Hz
    assert sum(topic == T.EVENTS for topic, _ in msgs) == 2
