"""``teleopit recording inspect``: a constructed session read back against hand-computed figures."""

from __future__ import annotations

import numpy as np

from teleopit_teleop.lerobot_export import export_lerobot
from teleopit_teleop.recording import topics as T
from teleopit_teleop.recording.inspect import inspect_lerobot, inspect_session, main
from teleopit_teleop.recording.mcap_writer import McapRecorder

TICK_NS = 33_333_333  # 30 Hz


def _write(path, modes, state_width=43, action_width=50, q_offset=0.1):
    """One tick per mode; during MOCAP the state's body joints sit ``q_offset`` from the reference's."""
    with McapRecorder(path) as rec:
        for k, mode in enumerate(modes):
            t = 1_000_000_000 + k * TICK_NS
            ref = np.zeros(action_width)
            ref[3] = 1.0  # identity root quaternion
            ref[7:36] = 0.01 * k
            q = np.zeros(state_width)
            q[:29] = ref[7:36] + (q_offset if mode == "MOCAP" else 0.0)
            rec.write(T.ROBOT_STATE, T.robot_state_msg(t, q, np.zeros(state_width), mode=mode), t)
            rec.write(T.REFERENCE_ACTION, T.reference_action_msg(t, ref), t)
        rec.write(T.EVENTS, T.event_msg(t, "mode", "MOCAP -> DAMPING"), t)


def test_session_summary_matches_the_constructed_file(tmp_path):
    modes = ["STANDING"] * 3 + ["MOCAP"] * 10 + ["DAMPING"] * 4
    _write(tmp_path / "s.mcap", modes)
    s = inspect_session(tmp_path / "s.mcap")
    assert s.problems == []
    assert s.counts[T.ROBOT_STATE] == 17 and s.counts[T.EVENTS] == 1
    assert (s.state_width, s.action_width, s.synced_ticks) == (43, 50, 17)
    dt = TICK_NS * 1e-9
    assert abs(s.duration_s - 16 * dt) < 1e-9
    # Each tick's mode lasts until the next tick (the last one: 0 s).
    assert abs(s.mode_s["STANDING"] - 3 * dt) < 1e-9 and abs(s.mode_s["MOCAP"] - 10 * dt) < 1e-9
    assert abs(s.mode_s["DAMPING"] - 3 * dt) < 1e-9
    assert s.final_mode == "DAMPING" and abs(s.first_damping_s - 13 * dt) < 1e-9
    assert abs(s.mocap_joint_error_rad - 0.1) < 1e-9


def test_width_mismatch_is_a_problem_and_exit_1(tmp_path, capsys):
    _write(tmp_path / "bad.mcap", ["MOCAP"] * 3, state_width=43, action_width=48)
    s = inspect_session(tmp_path / "bad.mcap")
    assert any("48" in p and "43" in p for p in s.problems)
    assert main([str(tmp_path / "bad.mcap")]) == 1
    assert "PROBLEM" in capsys.readouterr().out


def test_lerobot_export_reads_back_with_the_session_shapes(tmp_path, capsys):
    _write(tmp_path / "s.mcap", ["STANDING"] * 2 + ["MOCAP"] * 8)
    export_lerobot([tmp_path / "s.mcap"], tmp_path / "lr")
    lr = inspect_lerobot(tmp_path / "lr")
    assert lr.problems == [] and lr.frames == 10 and lr.episodes == 1
    assert lr.shapes["observation.state"] == [43] and lr.shapes["action"] == [50]
    assert main([str(tmp_path / "s.mcap"), "--lerobot", str(tmp_path / "lr")]) == 0
    assert main([str(tmp_path / "missing.mcap")]) == 2
    assert "missing.mcap" in capsys.readouterr().err
