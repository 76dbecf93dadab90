"""The paper's hand tables (published beside measured, ratios) and the E_dist split, against hand-computed values."""

from __future__ import annotations

import json

import numpy as np
import pytest

from teleopit_envs.hands.bench import paper_markdown
from teleopit_envs.hands.dist_analysis import at_or_below, make_weights
from teleopit_envs.hands.keypoints import to_wrist_frame
from teleopit_envs.hands.metrics import distance_split, frame_metrics, summarize, timing_stats
from teleopit_envs.hands.synthetic import open_pose, pinch_pose


def test_distance_split_by_hand():
    # two frames x four thumb-finger pairs; only (frame 0, pair 0) is under 4 cm (4 cm itself is free)
    ph = np.array([[0.01, 0.05, 0.06, 0.07], [0.04, 0.10, 0.10, 0.10]])
    pr = np.array([[0.02, 0.05, 0.08, 0.04], [0.04, 0.12, 0.10, 0.09]])
    d = distance_split(ph, pr, np.array([0.1, 0.1]), np.array([0.05, 0.05]), radius=0.04)
    # |d_R - d_H| mm: [10, 0, 20, 30], [0, 20, 0, 10]; E_dist = (15 + 7.5) / 2 = 11.25
    assert d["pinch_share"] == pytest.approx(1 / 8)
    assert d["pinch_frames_share"] == pytest.approx(0.5)
    assert d["e_dist_pinch_mm"] == pytest.approx(10.0)
    assert d["e_dist_free_mm"] == pytest.approx(80.0 / 7)
    assert d["pinch_contrib_mm"] == pytest.approx(10.0 / 8)
    assert d["free_contrib_mm"] == pytest.approx(80.0 / 8)
    assert d["pinch_contrib_mm"] + d["free_contrib_mm"] == pytest.approx(11.25)
    assert d["signed_pinch_mm"] == pytest.approx(10.0)
    assert d["signed_free_mm"] == pytest.approx(0.0, abs=1e-9)  # (0 + 20 - 30 + 0 + 20 + 0 - 10) / 7
    # against 2 d_H (L_R / L_H = 2): |d_R - 2 d_H| over the free terms = 50+40+100+40+80+100+110
    assert d["size_ratio"] == pytest.approx(2.0)
    assert d["e_dist_free_scaled_mm"] == pytest.approx(520.0 / 7)


def test_distance_split_finds_a_uniform_scale():
    ph = np.array([[0.05, 0.06, 0.08, 0.10], [0.07, 0.09, 0.11, 0.12]])
    d = distance_split(ph, 1.5 * ph, np.ones(2), np.ones(2))
    assert d["pinch_share"] == 0.0 and np.isnan(d["e_dist_pinch_mm"])
    assert d["free_best_scale"] == pytest.approx(1.5)
    assert d["e_dist_free_best_scale_mm"] == pytest.approx(0.0, abs=1e-9)
    assert d["e_dist_free_mm"] == pytest.approx(500.0 * np.mean(ph))  # |1.5 d - d| = d / 2, in mm


def test_summarize_split_adds_up_to_e_dist():
    human = [to_wrist_frame(pinch_pose()), to_wrist_frame(open_pose())]
    robot = [1.3 * h for h in human]  # a bigger hand: pinch gap and free-motion gap
    s = summarize([frame_metrics(r, h) for r, h in zip(robot, human, strict=True)])
    d = s["dist_split"]
    assert 0.0 < d["pinch_share"] < 1.0
    assert d["pinch_contrib_mm"] + d["free_contrib_mm"] == pytest.approx(s["e_dist_mm"])
    assert d["free_best_scale"] == pytest.approx(1.3)
    assert d["size_ratio"] == pytest.approx(1.3)


def test_solve_time_over_all_frames_and_changed_frames():
    t = timing_stats(np.array([0.001, 0.002, 0.0, 0.003]), np.array([False, False, True, False]))
    assert t["solve_ms_mean_all_frames"] == pytest.approx(1.5)  # the paper's mean: every frame
    assert t["solve_ms_mean"] == pytest.approx(2.0)  # per changed frame


def _row(e_dir, e_dist, solve_all, solve_changed, e_key=0.5, e_frame=10.0, active=16, passive=5):
    return {"e_dir_deg": e_dir, "e_key": e_key, "e_dist_mm": e_dist, "e_frame_deg": e_frame,
            "solve_ms_mean_all_frames": solve_all, "solve_ms_mean": solve_changed,
            "active": active, "passive": passive}  # fmt: skip


PAPER = {
    "hands_cross": {
        "columns": ["active", "passive", "e_dir_deg", "e_key", "e_dist_mm", "solve_ms_mean"],
        "rows": {"linkerhand_l20": [16, 5, 14.0, 2.0, 20.0, 4.0], "linkerhand_l6": [6, 5, 19.0, 1.0, 21.0, 2.0]},
        "recording": "authors' test recording",
    },
    "hands_distance_ablation": {"hand": "linkerhand_l20", "columns": ["e_dist_mm", "e_dir_deg", "e_key", "solve_ms_mean"],
                                "rows": {"no_distance": [40.0, 10.0, 1.0, 2.0], "full": [20.0, 14.0, 2.0, 4.0]}},
    "hands_frame_ablation": {"hand": "linkerhand_l20", "columns": ["e_frame_deg", "e_dir_deg", "e_key", "solve_ms_mean"],
                             "rows": {"no_frame": [30.0, 15.0, 1.0, 3.0], "full": [20.0, 14.0, 2.0, 4.0],
                                      "other_variant": [1.0, 1.0, 1.0, 1.0]}},
}  # fmt: skip


def _results():
    return {
        "hands": {
            "linkerhand_l20_right": {"ours": _row(7.0, 30.0, 2.0, 3.0), "ours-no-dist": _row(7.0, 36.0, 1.0, 1.5)},
            "linkerhand_l6_right": {"ours": _row(9.5, 10.5, 1.0, 1.0, active=6, passive=4)},
        },
        "settings": {"recording": "/data/rec.pkl", "frames": 10, "warmup_frames": "pass"},
        "machine": {"processor": "x86_64", "cpu_count": 2, "load_average": [1.0, 1.0, 1.0]},
    }


def test_paper_tables_quote_published_rows_beside_ours_with_ratios():
    md = paper_markdown(_results(), PAPER)
    assert "### published, on the authors' recording" in md
    assert "### measured here, on rec.pkl (10 frames)" in md
    assert "authors' test recording" in md
    # published row quoted as it is
    assert "| LinkerHand L20 | 16 | 5 | 14.00 | 2.000 | 20.00 | 4.00 |" in md
    # measured: the paper's mean solve (every frame) then per changed frame
    assert "| LinkerHand L20 | linkerhand_l20_right | 16 | 5 | 7.00 | 0.500 | 30.00 | 2.00 | 3.00 | 10.00 |" in md
    # ratios ours / published: 7/14, 0.5/2, 30/20, 2/4; L6: 9.5/19, 10.5/21, passive differs
    assert "| LinkerHand L20 | same | same | 0.50 | 0.25 | 1.50 | 0.50 |" in md
    assert "| LinkerHand L6 | same | 4 vs 5 | 0.50 | 0.50 | 0.50 | 0.50 |" in md
    # hands not run say so
    assert "| Dex5 | unitree_dex5_right | not run" in md
    # distance ablation: w/o distance 36/40 = 0.90, 7/10, 0.5/1, 1/2
    assert "| w/o distance | ours-no-dist | 36.00 | 7.00 | 0.500 | 1.00 | 1.50 |" in md
    assert "| w/o distance | 0.90 | 0.70 | 0.50 | 0.50 |" in md
    # frame ablation: ours-no-frame was not run; a paper row with no counterpart here says so
    assert "| w/o frame | ours-no-frame (not run) |" in md
    assert "| other_variant | no counterpart here |" in md
    assert "| full | 0.50 | 0.50 | 0.25 | 0.50 |" in md  # E_frame 10/20, E_dir 7/14, E_key 0.5/2, solve 2/4


def test_paper_tables_without_the_published_file_say_so():
    md = paper_markdown(_results(), None)
    assert "not found" in md
    assert "| LinkerHand L20 | linkerhand_l20_right | 16 | 5 | 7.00 |" in md


def test_sweep_helpers():
    w = make_weights({"pinch_scale": 2.0, "pinch_radius": 0.06})
    assert w.pinch == (4000.0, 3000.0, 2000.0, 1600.0) and w.pinch_radius == 0.06
    cols = ["e_dir_deg", "e_dist_mm"]
    assert at_or_below({"e_dir_deg": 10.0, "e_dist_mm": 20.0}, [10.0, 20.0], cols)
    assert not at_or_below({"e_dir_deg": 9.0, "e_dist_mm": 21.0}, [10.0, 20.0], cols)


def test_bench_cli_paper_mode(data_root, tmp_path):
    from teleopit_envs.hands.bench import PAPER_HANDS
    from teleopit_envs.hands.cli import bench_hands_main

    assert bench_hands_main(["--hands", "paper", "--max-frames", "4", "--out", str(tmp_path), "--no-plots"]) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    assert set(res["hands"]) == set(PAPER_HANDS.values())
    assert set(res["hands"]["linkerhand_l20_right"]) == {"ours", "ours-no-dist", "ours-no-frame"}
    assert all(set(rows) == {"ours"} for h, rows in res["hands"].items() if h != "linkerhand_l20_right")
    assert res["settings"]["warmup_frames"] == "pass"
    assert len(res["machine"]["load_average"]) == 3
    md = (tmp_path / "paper_tables.md").read_text()
    assert "published, on the authors' recording" in md and "measured here, on human_joint_right.pkl (4 frames" in md
    # the published L20 row, as paper_tables.json has it
    paper = json.loads((data_root / "paper_tables.json").read_text())
    pub = paper["hands_cross"]["rows"]["linkerhand_l20"]
    assert f"| LinkerHand L20 | {pub[0]} | {pub[1]} | {pub[2]:.2f} |" in md
