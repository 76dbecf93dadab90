"""The hand benchmark reads a recorded teleop session (``.mcap``, topic ``/xr/raw``).

The session is recorded with the runtime's own recorder path (``McapRecorder`` driven by a
``RecordingLoop`` whose ``/xr/raw`` tap builds messages as
``teleopit_teleop/runtime/taps.py RawTap.take_msg`` does) from the
built-in synthetic operator. Ground truth is independent of the loader's conversion chain: the
synthetic operator places OpenXR joint 1 (the wrist) exactly at the SMPL wrist joint of its body
(``synthetic.body_fk``, project frame, Z up), and the other keypoints are checked against the
Unity coordinates mapped by hand (x, y, z) -> (x, -z, y) and picked by the named OpenXR -> MediaPipe
index table.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from teleopit_envs.hands.keypoints import OPENXR26_TO_MEDIAPIPE21, match_side, mirror_left_to_right
from teleopit_envs.hands.recordings import RecordingError, load_recording

pytest.importorskip("mcap", reason="the mcap package reads teleop sessions")
T = pytest.importorskip("teleopit_teleop.recording.topics", reason="teleop package not installed")

from teleopit_teleop.bridge.tracking import encode_tracking
from teleopit_teleop.recording.loop import RecordingLoop
from teleopit_teleop.recording.mcap_writer import McapRecorder
from teleopit_teleop.skeleton import BODY_INDEX
from teleopit_teleop.synthetic import body_fk, synthetic_operator

DURATION_S, RATE_HZ = 2.0, 72.0
T0_NS = 1_700_000_000_000_000_000  # a Unix-time log start, like time.time_ns()
GOOD_ATOL = 1e-6  # the wire format keeps 1e-6 m (format_pose7)


def _record(path, messages, topics=T.TOPICS):
    """Write ``(log_time_ns, /xr/raw message or raw bytes)`` through the runtime's recorder path."""
    rec = McapRecorder(path, topics=topics)
    queue = list(messages)
    state_ok = T.ROBOT_STATE in {t.topic for t in topics}
    taps = {T.XR_RAW: lambda: queue.pop(0)[1]} if T.XR_RAW in {t.topic for t in topics} else {}
    if state_ok:  # other topics in the same ticks, as in a real recording
        taps[T.ROBOT_STATE] = lambda: T.robot_state_msg(0, np.zeros(43), mode="MOCAP")
    loop = RecordingLoop(rec, taps, rate_hz=RATE_HZ)
    for stamp, _ in list(messages):
        loop.tick(log_time_ns=stamp)
    assert rec.close() and loop.tap_errors == 0
    return path


def _xr_messages(session):
    """What ``RawTap.take_msg`` (``teleopit_teleop/runtime/taps.py``) records: ``xr_raw_msg(now, encode_tracking(tracking), tracking.timestamp_ns)``."""
    out = []
    for t, frame in zip(session.times_s, session.frames):
        stamp = T0_NS + round(t * 1e9)
        out.append((stamp, T.xr_raw_msg(stamp, encode_tracking(frame), frame.timestamp_ns)))
    return out


@pytest.fixture(scope="module")
def session():
    return synthetic_operator(duration_s=DURATION_S, rate_hz=RATE_HZ)


@pytest.fixture(scope="module")
def session_mcap(session, tmp_path_factory):
    return _record(tmp_path_factory.mktemp("session") / "session.mcap", _xr_messages(session))


def _expected(session, side):
    """Independent conversion: Unity (x, y, z) -> Z-up (x, -z, y), then the named index table."""
    unity = np.stack([getattr(f, f"{side}_hand").joints_pose7_u[:, :3] for f in session.frames])
    zup = np.stack([unity[..., 0], -unity[..., 2], unity[..., 1]], axis=-1)
    return zup[:, list(OPENXR26_TO_MEDIAPIPE21)]


@pytest.mark.parametrize("side", ["right", "left"])
def test_session_round_trip(session, session_mcap, side):
    rec = load_recording(session_mcap) if side == "right" else load_recording(session_mcap, side="left")
    n = len(session.frames)
    assert rec.keypoints.shape == (n, 21, 3) and n == round(DURATION_S * RATE_HZ)
    assert rec.num_bad == 0 and rec.side == side
    assert rec.fps == pytest.approx(RATE_HZ, rel=1e-6)
    np.testing.assert_allclose(rec.times_s, session.times_s, atol=1e-9)
    np.testing.assert_allclose(rec.keypoints, _expected(session, side), atol=GOOD_ATOL)
    # ground truth in the project frame: the synthetic hand's wrist sits on the body's wrist joint
    body_pos, _ = body_fk(np.asarray(session.times_s))
    np.testing.assert_allclose(rec.keypoints[:, 0], body_pos[:, BODY_INDEX[f"{side}_wrist"]], atol=GOOD_ATOL)
    # Z up: fingertips hang within the hand's reach of the wrist, at arm height above the floor
    assert np.all(rec.keypoints[..., 2] > 0.5)
    assert f"{side} hand" in rec.source and str(session_mcap) in rec.source


def test_the_two_sides_are_different_hands(session_mcap):
    right, left = load_recording(session_mcap, side="right"), load_recording(session_mcap, side="left")
    assert np.abs(right.keypoints - left.keypoints).max() > 0.1  # the wrists are shoulders apart
    # the synthetic right wrist is at +x (operator's right), the left one at -x
    assert np.all(right.keypoints[:, 0, 0] > 0) and np.all(left.keypoints[:, 0, 0] < 0)


def _corrupt(session):
    """The session's messages with bad frames injected; returns messages and bad indices per side."""
    msgs = _xr_messages(session)

    def tracking(k):
        return msgs[k][1]["tracking"]

    tracking(0)["Hand"]["rightHand"]["isActive"] = 0  # leading bad frame: inactive right hand
    tracking(5)["Hand"]["rightHand"]["isActive"] = 0
    tracking(9)["Hand"]["rightHand"]["HandJointLocations"][3]["p"] = "nan,0.1,0.2,0,0,0,1"  # NaN joint
    del tracking(12)["Hand"]["rightHand"]  # right hand missing
    del tracking(15)["Hand"]["rightHand"]["HandJointLocations"][-1]  # 25 joints: wrong shape
    msgs[18] = (msgs[18][0], b"{not json")  # a malformed message
    tracking(20)["Hand"]["rightHand"]["HandJointLocations"][7]["p"] = "0.1,0.2,0.3,0,0,0,0"  # zero quaternion
    # the bridge rejects a whole message with a NaN, a wrong joint count or bad JSON; the rest is per hand
    return msgs, {"right": {0, 5, 9, 12, 15, 18, 20}, "left": {9, 15, 18}}


@pytest.mark.parametrize("side", ["right", "left"])
def test_bad_frames_are_held_and_counted(session, session_mcap, tmp_path, side):
    msgs, bad = _corrupt(session)
    path = _record(tmp_path / "bad.mcap", msgs)
    rec = load_recording(path, side=side)
    clean = load_recording(session_mcap, side=side)
    assert len(rec.keypoints) == len(msgs)  # every message is a frame: held, not dropped
    assert set(np.flatnonzero(rec.bad)) == bad[side] and rec.num_bad == len(bad[side])
    for k in range(len(msgs)):
        if k not in bad[side]:
            np.testing.assert_array_equal(rec.keypoints[k], clean.keypoints[k])
        else:  # held: the last good frame (a leading bad frame takes the first good one)
            src = max((j for j in range(k) if j not in bad[side]), default=min(set(range(len(msgs))) - bad[side]))
            np.testing.assert_array_equal(rec.keypoints[k], clean.keypoints[src])
    assert rec.fps == pytest.approx(RATE_HZ, rel=1e-6)


def test_file_without_xr_raw_names_file_and_topic(tmp_path):
    only_state = tuple(t for t in T.TOPICS if t.topic in (T.ROBOT_STATE, T.EVENTS))
    path = _record(tmp_path / "nohands.mcap", [(T0_NS + k, None) for k in range(5)], topics=only_state)
    with pytest.raises(RecordingError) as err:
        load_recording(path)
    msg = str(err.value)
    assert str(path) in msg and "'/xr/raw'" in msg and "/robot/state" in msg
    # the channel registered (the recorder registers every topic) but no message on it
    empty = tmp_path / "empty.mcap"
    McapRecorder(empty).close()
    with pytest.raises(RecordingError, match=r"empty\.mcap: no message on topic '/xr/raw'"):
        load_recording(empty)


def test_unusable_files_and_arguments(tmp_path, session_mcap):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not an mcap file")
    with pytest.raises(RecordingError, match=r"junk\.mcap: not a readable MCAP file"):
        load_recording(junk)
    with pytest.raises(ValueError, match=r"side must be 'right' or 'left', got 'both'"):
        load_recording(session_mcap, side="both")
    from teleopit_envs.hands.synthetic import open_pose

    npz = tmp_path / "one.npz"
    np.savez(npz, keypoints=np.stack([open_pose(), open_pose()]))
    with pytest.raises(RecordingError, match=r"one\.npz: side='left' given, but a \.npz recording holds one hand"):
        load_recording(npz, side="left")
    assert load_recording(npz).side is None and load_recording(npz).times_s is None


def test_all_hands_inactive_is_an_error_not_a_crash(session, tmp_path):
    msgs = _xr_messages(session)[:4]
    for _, m in msgs:
        m["tracking"]["Hand"]["rightHand"]["isActive"] = 0
    path = _record(tmp_path / "inactive.mcap", msgs)
    with pytest.raises(RecordingError, match=r"inactive\.mcap \(/xr/raw, right hand\): no usable \(21, 3\) frame"):
        load_recording(path)
    assert load_recording(path, side="left").num_bad == 0


def test_hands_package_imports_without_teleop(tmp_path):
    """The hands package and its recording loaders must not need ``teleopit_teleop`` to import."""
    npz = tmp_path / "k.npz"
    np.savez(npz, joints26=np.random.default_rng(0).normal(size=(3, 26, 3)))
    code = (
        "import sys; sys.modules['teleopit_teleop'] = None\n"  # any import of it now fails
        "import teleopit_envs.hands, teleopit_envs.hands.cli, teleopit_envs.hands.bench\n"
        "from teleopit_envs.hands.recordings import load_recording\n"
        f"print(load_recording({str(npz)!r}).keypoints.shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "(3, 21, 3)"


def test_benchmark_mirrors_a_left_human_hand_for_a_right_config(data_root, session_mcap):
    from teleopit_envs.hands.bench import run_benchmark
    from teleopit_envs.hands.model import load_hand
    from teleopit_envs.hands.retargeter import SolverSettings

    hand = load_hand("linkerhand_l6_right")
    left = load_recording(session_mcap, side="left").keypoints[::6]
    settings = SolverSettings(max_iter=30)
    quiet = lambda *a, **k: None

    def solve(kp, human_side):
        res, sol = run_benchmark([hand], ["ours"], kp, settings=settings, log=quiet, human_side=human_side)
        return res, sol[hand.name]["ours"]

    res, q_side = solve(left, "left")
    _, q_mirrored = solve(mirror_left_to_right(left), None)  # what match_side must have done
    _, q_unmirrored = solve(left, None)
    np.testing.assert_array_equal(q_side, q_mirrored)
    assert np.abs(q_side - q_unmirrored).max() > 1e-3  # not mirroring changes the answer
    assert res["settings"]["human_side"] == "left" and res["settings"]["mirrored_hands"] == [hand.name]
    np.testing.assert_array_equal(match_side(left, "left", hand.config.side), mirror_left_to_right(left))
    res_r, _ = solve(left, "right")  # a right human hand and a right config: as it is
    assert res_r["settings"]["mirrored_hands"] == []


def test_bench_cli_on_a_session(data_root, session, session_mcap, tmp_path, capsys):
    from teleopit_envs.hands.cli import bench_hands_main

    out = tmp_path / "bench"
    rc = bench_hands_main(["--recording", str(session_mcap), "--hands", "linkerhand_l6_right", "--methods", "ours",
                           "--out", str(out)])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    res = json.loads((out / "results.json").read_text())
    assert res["hands"]["linkerhand_l6_right"]["ours"]["frames"] == len(session.frames)
    assert res["settings"]["human_side"] == "right" and res["settings"]["mirrored_hands"] == []
    assert res["settings"]["bad_frames_held"] == 0 and "right hand" in res["settings"]["recording"]
    left = tmp_path / "left"
    rc = bench_hands_main(["--recording", str(session_mcap), "--side", "left", "--hands", "linkerhand_l6_right",
                           "--methods", "ours", "--max-frames", "40", "--no-plots", "--out", str(left)])  # fmt: skip
    assert rc == 0
    res = json.loads((left / "results.json").read_text())
    assert res["settings"]["human_side"] == "left" and res["settings"]["mirrored_hands"] == ["linkerhand_l6_right"]


def test_bench_cli_side_needs_a_two_hand_format(tmp_path, capsys):
    from teleopit_envs.hands.cli import bench_hands_main

    npz = tmp_path / "one.npz"
    np.savez(npz, keypoints=np.zeros((2, 21, 3)))
    assert bench_hands_main(["--recording", str(npz), "--side", "left", "--out", str(tmp_path / "o")]) == 2
    assert "a side applies only to .mcap teleop sessions" in capsys.readouterr().err
