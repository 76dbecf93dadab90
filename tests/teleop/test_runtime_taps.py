"""The recorder's ``/xr/raw`` tap is a subscription to the source's public raw hook: any source that publishes
Unity-space messages through ``publish_unity`` is recorded, one that publishes frames only records none."""

import json
import threading
import time

import numpy as np

from teleopit_teleop.bridge.tracking import encode_tracking
from teleopit_teleop.frames import unity_to_xr_frame
from teleopit_teleop.inputs.source import XRSource
from teleopit_teleop.runtime.taps import RawTap


class ListSource(XRSource):
    """A source of its own (not a bridge, not a replay): plays Unity messages at 50 Hz on its thread.

    ``raw=False``: publishes the converted frames straight into its channel (as the BVH sources do).
    """

    def __init__(self, frames, raw: bool = True) -> None:
        super().__init__("list")
        self.frames, self.raw = frames, raw
        self.sent: list[int] = []
        self._stop = threading.Event()
        self._thread = None

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        k = 0
        while not self._stop.wait(0.02):
            tracking = self.frames[k % len(self.frames)]
            k += 1
            if self.raw:
                self.publish_unity(tracking, time.monotonic_ns())
            else:
                self.channel.publish(unity_to_xr_frame(tracking), time.monotonic_ns())
            self.sent.append(k)

    def stop(self) -> None:
        self._stop_thread()


def test_raw_tap_gives_each_newest_message_once(short_session):
    tap = RawTap()
    assert tap.take_msg() is None
    a, b = short_session.frames[0], short_session.frames[1]
    tap.offer(a, 1)
    tap.offer(b, 2)  # latest only: a is overwritten
    msg = tap.take_msg()
    assert msg["tracking"] == encode_tracking(b) and msg["source_timestamp_ns"] == int(b.timestamp_ns or 0)
    assert tap.take_msg() is None  # taken once
    tap.offer(b, 3)
    assert tap.take_msg() is not None  # a new offer of the same content is a new message


def _record(session, tmp_path, raw: bool):
    from mcap.reader import make_reader

    from teleopit_teleop.hands_driver import MockHandDriver
    from teleopit_teleop.robot.fake import FakeRobot
    from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopRuntime
    from teleopit_teleop.runtime.safety import SafetyConfig

    class ZeroPolicy:
        use_history = True

        def __call__(self, obs, hist=None):
            return np.zeros((1, 29))

    rec = tmp_path / f"raw_{raw}.mcap"
    src = ListSource(session.frames, raw=raw)
    cfg = TeleopConfig(robot="fake", safety=SafetyConfig(kp_ramp_s=0.3), hands_process=False, record=str(rec))
    rt = TeleopRuntime(cfg, policy=ZeroPolicy(), robot=FakeRobot(), hand_driver=MockHandDriver(12), source=src)

    def on_tick(r):
        if len(src.sent) >= 60 or time.monotonic() - r.t_start > 60:
            r.supervisor.stop_requested.set()

    assert rt.run(on_tick) == 0
    with open(rec, "rb") as fh:
        raws = [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/xr/raw"])]
    return rt, raws


def test_a_new_source_publishing_unity_messages_is_recorded(short_session, tmp_path):
    rt, raws = _record(short_session, tmp_path, raw=True)
    assert len(src_sent := rt.source.sent) >= 60 and rt.control.policy_steps > 0
    assert 10 <= len(raws) <= len(src_sent)  # latest only, at the 30 Hz recording rate
    wire = [encode_tracking(f) for f in short_session.frames]
    assert all(m["tracking"] in wire for m in raws)  # what the source published, as on the wire
    loops = rt.summary()["loops"]  # delivered counts: frames forwarded, ticks that recorded something
    assert 0 < loops["xr_capture"]["outputs"] <= rt.source.channel.published
    assert 0 < loops["recording"]["outputs"] <= loops["recording"]["ticks"]


def test_a_source_without_unity_messages_records_no_raw(short_session, tmp_path):
    rt, raws = _record(short_session, tmp_path, raw=False)
    assert len(rt.source.sent) >= 60 and rt.retargeter.stats.frames_out > 0  # frames flowed
    assert raws == []
