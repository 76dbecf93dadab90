"""BVH inputs: ``replay:FILE.bvh`` at the file's rate, ``bvh-udp`` over loopback, and the runtime on a BVH body."""

from __future__ import annotations

import itertools
import math
import socket
import time

import numpy as np
import pytest

from teleopit_envs.body.bvh import load_bvh
from teleopit_envs.body.errors import BodyInputError
from teleopit_envs.math import quat as qm
from teleopit_teleop.inputs.bvh import (
    REORDER_WINDOW,
    BvhReplaySource,
    BvhUdpSource,
    bvh_send_main,
    format_frame,
    header_text,
    parse_bvh_header,
    send_bvh,
)
from teleopit_teleop.sources import SourceOptions, make_source

SHARED_BVH = "motions/human_bvh/251021_04_boxing_120Hz_cm_3DsMax.bvh"

# Three joints, Y up, centimetres; the root's rotation channels are Z X Y (intrinsic: R = Rz Rx Ry).
TINY_HIERARCHY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Head
    {
      OFFSET 0 20 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 10 0
      }
    }
  }
}
"""

TINY_MAPPING = """name = "tiny"
up_axis = "y"
unit_scale = 0.01
nominal_height = 1.0
calibration = "rest"
rest_forward = [0.0, -1.0, 0.0]

[[task]]
name = "pelvis"
robot = "pelvis"
human = "Hips"

[[task]]
name = "torso"
robot = "torso_link"
human = "Chest"
parent = "pelvis"

[head]
robot = "torso_link"
human = "Head"
"""

FPS = 50.0


def _rows(n: int) -> np.ndarray:
    """n frames: the root walks along file X, turns about Y; the head nods about X."""
    k = np.arange(n, dtype=float)
    rows = np.zeros((n, 12))
    rows[:, 0] = k  # Xposition, cm
    rows[:, 1] = 90.0
    rows[:, 5] = 3.0 * k  # Hips Yrotation, deg
    rows[:, 10] = 20.0 * np.sin(k / 5.0)  # Head Xrotation
    return rows


@pytest.fixture
def tiny(tmp_path):
    """A 30-frame 50 Hz take of the tiny skeleton, its mapping file, and the rows."""
    rows = _rows(30)
    motion = "\n".join(" ".join(f"{v:.6f}" for v in r) for r in rows)
    bvh = tmp_path / "tiny.bvh"
    bvh.write_text(f"{TINY_HIERARCHY}MOTION\nFrames: {len(rows)}\nFrame Time: {1 / FPS:.6f}\n{motion}\n")
    mapping = tmp_path / "tiny.toml"
    mapping.write_text(TINY_MAPPING)
    return bvh, str(mapping), np.round(rows, 6)


def _record(src):
    """Record every publish of ``src.channel`` (the channel itself keeps only the newest)."""
    got = []
    publish = src.channel.publish

    def rec(value, stamp_ns=None):
        got.append((value, stamp_ns))
        return publish(value, stamp_ns)

    src.channel.publish = rec
    return got


def _wait(cond, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not cond():
        time.sleep(0.005)
    return cond()


def _rx(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


M_YUP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])


def test_decode_matches_hand_computed_fk(tiny):
    """Hips at (1, 2, 3) cm turned Rz(90) Rx(90): the chest offset (0, 10, 0) goes to +Z (Rx first)."""
    path, mapping, _ = tiny
    src = BvhReplaySource(path, mapping)
    row = np.zeros(12)
    row[:3] = [1.0, 2.0, 3.0]
    row[3], row[4] = 90.0, 90.0  # Hips Zrotation, Xrotation
    row[10] = 30.0  # Head Xrotation
    pos, quat = src.skeleton.decode(row[None])
    # BVH: hips (1, 2, 3); chest = hips + Rz Rx (0, 10, 0) = (1, 2, 13); head = chest + same R (0, 20, 0) = (1, 2, 33).
    # Z up: (x, y, z) -> (x, -z, y), cm -> m.
    np.testing.assert_allclose(pos[0], [[0.01, -0.03, 0.02], [0.01, -0.13, 0.02], [0.01, -0.33, 0.02]], atol=1e-12)
    r_head = M_YUP @ _rz(90) @ _rx(90) @ _rx(30)
    np.testing.assert_allclose(qm.to_matrix(quat[0, 2]), r_head, atol=1e-12)
    np.testing.assert_allclose(qm.to_matrix(quat[0, 0]), M_YUP @ _rz(90) @ _rx(90), atol=1e-12)
    spec = src.body_spec
    assert spec.mapping == mapping and spec.joint_names == ("Hips", "Chest", "Head")
    assert spec.torso_joint == "Chest" and spec.head_joint == "Head"
    assert spec.human_height == pytest.approx(0.40)  # rest: hips z 0 .. head end site z 0.40 m


def test_replay_plays_at_file_rate_with_fk_of_the_file(tiny):
    path, mapping, rows = tiny
    src = make_source(f"replay:{path}?mapping={mapping}", SourceOptions(loop=False))
    assert isinstance(src, BvhReplaySource) and src.fps == FPS
    got = _record(src)
    with src:
        assert src.finished.wait(5.0)
    # a frame over one period late is skipped (the machine is shared with a training job): allow two
    assert len(got) + src.skipped_late == len(rows) and src.skipped_late <= 2
    stamps = np.array([f.timestamp_ns for f, _ in got])
    ks = (stamps - stamps[0]) * FPS / 1e9  # replay clock: whole multiples of 1 / fps
    np.testing.assert_allclose(ks, np.rint(ks), atol=1e-6)
    ks = np.rint(ks).astype(int)
    assert ks[0] == 0 and ks[-1] == len(rows) - 1
    arrive = (np.array([s for _, s in got]) - got[0][1]) * 1e-9
    np.testing.assert_allclose(arrive, ks / FPS, atol=0.03)  # host arrival at the file's rate, within 30 ms
    motion = load_bvh(path, "y", 0.01)  # the body package's own (whole-file) FK, Z up, metres
    for k, (frame, _) in zip(ks, got):
        np.testing.assert_allclose(frame.body_joint_pos_w, motion.joint_pos_w[k], atol=1e-12)
        dots = np.abs(np.sum(frame.body_quat_w * motion.joint_quat_w[k], axis=-1))
        np.testing.assert_allclose(dots, 1.0, atol=1e-12)
        np.testing.assert_allclose(frame.head_quat_w, frame.body_quat_w[2])
        assert frame.body_joint_names == ("Hips", "Chest", "Head") and frame.left_hand is None
        assert not frame.body_joint_pos_w.flags.writeable
    # the root channel text itself, by hand: Xposition k cm, Yposition 90 cm -> (0.01 k, 0, 0.9) m
    k, frame = ks[-1], got[-1][0]
    np.testing.assert_allclose(frame.body_joint_pos_w[0], [0.01 * k, 0.0, 0.9], atol=1e-12)


def test_replay_loops_with_increasing_timestamps(tiny):
    path, mapping, rows = tiny
    src = BvhReplaySource(path, mapping, loop=True, max_loops=2)
    got = _record(src)
    with src:
        assert src.finished.wait(5.0)
    assert len(got) == 2 * len(rows) - src.skipped_late
    stamps = [f.timestamp_ns for f, _ in got]
    assert all(b > a for a, b in itertools.pairwise(stamps))
    ks = np.rint((np.array(stamps) - stamps[0]) * FPS / 1e9).astype(int)  # global frame index from the replay clock
    assert ks[-1] == 2 * len(rows) - 1
    for k, (frame, _) in zip(ks, got):  # pass 2 repeats pass 1
        np.testing.assert_array_equal(frame.body_joint_pos_w, src.joint_pos_w[k % len(rows)])


def test_make_source_bvh_specs(tiny, tmp_path):
    path, mapping, _ = tiny
    with pytest.raises(BodyInputError, match="no shipped body mapping"):
        make_source(f"replay:{path}")  # Hips/Chest/Head fit no shipped mapping
    with pytest.raises(BodyInputError, match="cannot read"):
        make_source(f"replay:{tmp_path / 'missing.bvh'}?mapping={mapping}")
    with pytest.raises(ValueError, match="bad option"):
        make_source(f"replay:{path}?height=2")
    with pytest.raises(ValueError, match="PORT must be an integer"):
        make_source("bvh-udp:abc")
    with pytest.raises(ValueError, match="port must be"):
        make_source("bvh-udp:70000")
    udp = make_source("bvh-udp")
    assert isinstance(udp, BvhUdpSource) and udp.address == ("127.0.0.1", 7002) and udp.body_spec is None
    udp = make_source(f"bvh-udp:0?header={path}&mapping={mapping}&avatar=1", SourceOptions(listen="0.0.0.0"))
    assert udp.host == "0.0.0.0" and udp.avatar == 1 and udp.body_spec.joint_names == ("Hips", "Chest", "Head")


def test_header_text_round_trip(tiny):
    path, mapping, _ = tiny
    src = BvhReplaySource(path, mapping)
    back = parse_bvh_header(src.skeleton.header_text, "header")
    assert back.joint_names == src.skeleton.bvh.joint_names and back.frame_time == pytest.approx(1 / FPS)
    assert header_text(back) == src.skeleton.header_text
    with pytest.raises(BodyInputError, match="line"):
        parse_bvh_header("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0\n}\n", "bad")


def test_udp_frames_arrive_identical(tiny):
    path, mapping, rows = tiny
    src = BvhUdpSource("127.0.0.1", 0, mapping=mapping)
    got = _record(src)
    with src:
        host, port = src.address
        assert host == "127.0.0.1"
        sent = send_bvh(path, port)
        assert sent == len(rows)
        assert _wait(lambda: len(got) == len(rows))
    assert src.stats()["headers"] == 1 and not src.dropped
    replay = BvhReplaySource(path, mapping)
    for k, (frame, _) in enumerate(got):
        np.testing.assert_array_equal(frame.body_joint_pos_w, replay.joint_pos_w[k])
        np.testing.assert_array_equal(frame.body_quat_w, replay.joint_quat_w[k])
    assert got[0][0].body_joint_names == ("Hips", "Chest", "Head")


def test_udp_bad_datagrams_are_dropped_and_counted(tiny):
    path, mapping, rows = tiny
    src = BvhUdpSource("127.0.0.1", 0, mapping=mapping)
    header = BvhReplaySource(path, mapping).skeleton.header_text.encode()
    good = rows[3]
    datagrams = [
        (format_frame(good, 0), "no_header"),
        (header, None),
        (format_frame(good, 5), "ok"),
        (format_frame(good[:-2], 6), "count"),  # 11 numbers: one short of C (C numbers are values, no counter)
        (format_frame(np.r_[good, 1.0, 2.0]), "count"),
        (format_frame(np.r_[good[:4], math.nan, good[5:]], 7), "nonfinite"),
        (b"hello mocap", "garbage"),
        (b"\xff\xfe\x00", "garbage"),
        (format_frame(good, 3), "reordered"),
        (format_frame(good, 5), "reordered"),  # duplicate
        (b"1.5 " + format_frame(good), "garbage"),  # counter not an integer
        (b"HIERARCHY\nROOT Hips\n{\n", "bad_header"),
        (format_frame(good, 6), "ok"),
        (format_frame(good), "ok"),  # no counter: accepted as is
        (format_frame(good, axis_neuron=True), "ok"),  # "0 Avatar00 ... ||"
        (format_frame(good, 6 + REORDER_WINDOW + 10), "ok"),
        (format_frame(good, 2), "ok"),  # far behind: a sender restart
        (format_frame(good, 3), "ok"),
        (header, None),  # the same header again: no reset
        (format_frame(good, 3), "reordered"),
    ]
    got = _record(src)
    with src, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        for data, _ in datagrams:
            tx.sendto(data, src.address)
            time.sleep(0.002)
        assert _wait(lambda: src.received == len(datagrams))
        st = src.stats()
        assert src._thread.is_alive()  # the receiver keeps going
    expected: dict[str, int] = {}
    for _, what in datagrams:
        if what not in (None, "ok"):
            expected[what] = expected.get(what, 0) + 1
    assert src.dropped == expected
    assert len(got) == sum(w == "ok" for _, w in datagrams) and st["published"] == len(got)
    assert st["headers"] == 2 and st["restarts"] == 1 and "line" in src.last_header_error
    want = BvhReplaySource(path, mapping).joint_pos_w[3]
    for frame, _ in got:
        np.testing.assert_array_equal(frame.body_joint_pos_w, want)


def test_udp_avatar_filter_and_header_file(tiny):
    path, mapping, rows = tiny
    src = BvhUdpSource("127.0.0.1", 0, header_path=str(path), mapping=mapping, avatar=0)
    got = _record(src)
    header = src.skeleton.header_text.encode()
    with src, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        for data in (header, format_frame(rows[0], axis_neuron=True), b"1 Avatar01 " + format_frame(rows[0])):
            tx.sendto(data, src.address)
        assert _wait(lambda: src.received == 3)
    assert len(got) == 1 and src.dropped == {"other_avatar": 1} and src.headers_ignored == 1


def test_bvh_send_cli_and_loopback_only(tiny, capsys):
    path, mapping, _ = tiny
    with pytest.raises(ValueError, match="loopback"):
        send_bvh(path, 9, host="192.0.2.1")
    with pytest.raises(ValueError, match="loopback"):
        send_bvh(path, 9, host="example.org")
    src = BvhUdpSource("127.0.0.1", 0, mapping=mapping)
    with src:
        assert bvh_send_main([str(path), "--port", str(src.address[1]), "--duration", "0.2", "--axis-neuron"]) == 0
        assert _wait(lambda: src.channel.published == 11)  # frames 0..10 at 50 Hz within 0.2 s
    assert "sent 11 frames" in capsys.readouterr().out and not src.dropped
    assert bvh_send_main([str(path.parent / "missing.bvh")]) == 2


# ---------------------------------------------------------------------------------------- runtime
@pytest.fixture(scope="module")
def shared_bvh():
    from teleopit_envs.paths import data_root

    path = data_root() / SHARED_BVH
    if not path.is_file():
        pytest.skip(f"shared data missing: {path}")
    return path


def test_shared_take_detects_xsens_and_view_axes(shared_bvh):
    from teleopit_envs.body import load_mapping
    from teleopit_teleop.inputs.body import pico_body_spec, view_axes

    replay = BvhReplaySource(shared_bvh)  # the streaming FK of the whole take vs the body package's
    motion = load_bvh(shared_bvh, "y", 0.01)
    assert replay.fps == motion.fps == 120.0 and replay.body_spec.mapping == "xsens"
    np.testing.assert_allclose(replay.joint_pos_w, motion.joint_pos_w, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(replay.joint_quat_w * motion.joint_quat_w, axis=-1)), 1.0, atol=1e-9)

    header = shared_bvh.read_text()[:20000]
    udp = BvhUdpSource("127.0.0.1", 0)
    udp.handle(header.encode(), 0)  # a header datagram, as bvh-send would send it
    spec = udp.body_spec
    assert spec.mapping == "xsens" and spec.torso_joint == "Chest4" and spec.head_joint == "Head"
    assert spec.human_height == pytest.approx(1.78, abs=0.03)  # the actor is 1.78 m (xsens.toml)
    f, u = view_axes(load_mapping("xsens"), spec.rest, spec.torso_joint)
    np.testing.assert_allclose(f, [0, 0, 1], atol=1e-9)  # the actor faces BVH +Z in the joints' frame
    np.testing.assert_allclose(u, [0, 1, 0], atol=1e-9)  # BVH Y up
    pico = pico_body_spec()
    f, u = view_axes(load_mapping("pico_smpl"), pico.rest, pico.torso_joint)
    np.testing.assert_allclose(f, [0, 1, 0], atol=1e-9)  # what ViewpointConfig assumes for PICO
    np.testing.assert_allclose(u, [0, 0, 1], atol=1e-9)


def test_runtime_retargets_a_bvh_stream_from_its_header(shared_bvh):
    """bvh-udp with the header on the wire: the control loop builds the xsens retargeter when it arrives."""
    import threading

    from teleopit_teleop.hands_driver import MockHandDriver
    from teleopit_teleop.robot.fake import FakeRobot
    from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopRuntime
    from teleopit_teleop.runtime.safety import SafetyConfig

    class ZeroPolicy:
        use_history = True

        def __call__(self, obs, hist=None):
            return np.zeros((1, 29))

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:  # a free port for the receiver
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    src = BvhUdpSource("127.0.0.1", port)
    cfg = TeleopConfig(robot="fake", auto_mocap_s=0.2, safety=SafetyConfig(kp_ramp_s=0.3), hands_process=False)
    rt = TeleopRuntime(cfg, policy=ZeroPolicy(), robot=FakeRobot(), hand_driver=MockHandDriver(12), source=src)
    assert rt.retargeter.spec is None  # no header yet
    stop = threading.Event()
    from teleopit_envs.body.bvh import read_bvh_file

    take = read_bvh_file(shared_bvh)  # parsed before the runtime's loops compete for the GIL
    sender = threading.Thread(target=send_bvh, args=(take, port), kwargs={"duration_s": 3.0, "stop": stop}, daemon=True)
    t0 = []

    def on_tick(r):  # runs after start(): the receiver is bound
        if sender.ident is None:
            sender.start()
            t0.append(time.monotonic())
        if time.monotonic() - t0[0] > 3.0:
            r.supervisor.stop_requested.set()

    try:
        code = rt.run(on_tick)
    finally:
        stop.set()
        if sender.ident is not None:
            sender.join(5.0)
    s = rt.summary()
    assert code == 0 and s["body"]["mapping"] == "xsens" and s["body"]["switches"] == 1, (s["body"], s["xr"])
    assert s["body"]["frames_out"] > 20 and s["body"]["human_height"] == pytest.approx(1.78, abs=0.03)
    assert rt.view.TORSO_JOINT == src.body_spec.index("Chest4")
    assert rt.control.policy_steps > 20 and "body_skeleton" in s["events"]


def test_runtime_input_that_cannot_start_fails_clearly():
    """A bvh-udp port already in use: TeleopError naming the input, the robot stopped."""
    from teleopit_teleop.hands_driver import MockHandDriver
    from teleopit_teleop.robot.fake import FakeRobot
    from teleopit_teleop.runtime.runtime import TeleopConfig, TeleopError, TeleopRuntime

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        cfg = TeleopConfig(input=f"bvh-udp:{port}", robot="fake", hands_process=False, camera=False)
        robot = FakeRobot()
        rt = TeleopRuntime(cfg, policy=lambda obs, hist=None: np.zeros((1, 29)), robot=robot, hand_driver=MockHandDriver(12))
        with pytest.raises(TeleopError, match=rf"--input bvh-udp:{port}: cannot start: .*cannot bind"):
            rt.run()
    assert robot.stopped


def test_teleop_cli_input_that_cannot_start_exits_2(capsys):
    from teleopit_teleop.cli import teleop_main

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        rc = teleop_main(["--input", f"bvh-udp:{port}", "--robot", "fake", "--camera", "off", "--no-keyboard", "--duration", "1"])
    assert rc == 2
    assert f"--input bvh-udp:{port}: cannot start" in capsys.readouterr().err


def test_teleop_cli_replays_the_shared_bvh(shared_bvh, tmp_path, capsys):
    import json

    from teleopit_teleop.cli import teleop_main

    summary = tmp_path / "summary.json"
    code = teleop_main(["--input", f"replay:{shared_bvh}", "--robot", "sim", "--viewer", "none", "--duration", "3",
                        "--no-keyboard", "--camera", "off", "--summary-json", str(summary)])  # fmt: skip
    assert code == 0, capsys.readouterr()
    s = json.loads(summary.read_text())
    assert s["body"]["mapping"] == "xsens" and s["body"]["frames_out"] > 50
    assert s["xr"]["published"] > 200  # 120 Hz for 3 s, minus start-up
    assert s["policy_steps"] > 50
