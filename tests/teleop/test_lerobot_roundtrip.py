"""The export read back by the real ``lerobot`` (0.6.1): task strings, integer fps, frames, per-episode and
dataset statistics with quantiles, a shuffled batch, and an episode appended by LeRobot's own writer.

``lerobot`` needs Python >= 3.12 and is never one of the project's extras: ``make lerobot-venv`` builds
``.venv-lerobot/`` (PyPI's torch with its CUDA libraries: about 5 GB), and ``tests/teleop/lerobot_reader.py``
runs there. Without that venv the test skips, saying how to build it.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from lerobot_sessions import expected_image_mean, write_session

from teleopit_teleop.lerobot_export import export_lerobot, state_names

REPO = Path(__file__).resolve().parents[2]
READER = Path(__file__).with_name("lerobot_reader.py")
FRAMES = [0, 39, 40, 41, 89, 90, 131, 179]  # around the lost ticks (frame 40 of each episode), both episodes


def _lerobot_python() -> Path:
    default = REPO / ".venv-lerobot" / "bin" / "python"
    py = Path(os.environ.get("TELEOPIT_LEROBOT_PYTHON", default))
    if py.exists() and (py != default or (REPO / ".venv-lerobot" / ".installed").exists()):  # a complete install only
        return py
    have312 = any(shutil.which(f"python3.{m}") for m in range(12, 20)) or any(Path.home().glob(".pyenv/versions/3.1[2-9]*"))
    if not have312:
        pytest.skip("the real lerobot needs Python >= 3.12 and none is installed here")
    pytest.skip(f"no lerobot venv at {py}: build it with `make lerobot-venv` (about 5 GB, a few minutes)")


@pytest.fixture(scope="module")
def roundtrip(tmp_path_factory):
    py = _lerobot_python()
    tmp = tmp_path_factory.mktemp("lerobot")
    sessions = [write_session(tmp / "a.mcap", seed=0), write_session(tmp / "b.mcap", seed=1)]
    export_lerobot([tmp / "a.mcap", tmp / "b.mcap"], tmp / "ds", chunk=4, task="pick up the cup")
    (tmp / "frames.json").write_text(json.dumps(FRAMES))
    env = {**os.environ, "HF_HOME": str(tmp / "hf"), "HF_HUB_OFFLINE": "1"}
    proc = subprocess.run([str(py), str(READER), str(tmp / "ds"), str(tmp / "frames.json")],
                          check=False, capture_output=True, text=True, env=env, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(proc.stdout.strip().splitlines()[-1]), sessions


def _expected(sessions, i):
    ep, k = divmod(i, 90)
    return sessions[ep], k


def test_task_fps_names_and_frames(roundtrip):
    out, sessions = roundtrip
    assert out["fps"] == 30 and out["fps_type"] == "int"
    assert out["tasks_index"] == ["pick up the cup"]
    assert (out["num_episodes"], out["num_frames"]) == (2, 180)
    assert out["names"]["observation.state"] == state_names(43) and len(out["names"]["action"]) == 50
    for i in FRAMES:
        got = out["frames"][str(i)]
        s, k = _expected(sessions, i)
        assert got["task"] == "pick up the cup"
        assert (got["episode_index"], got["frame_index"]) == divmod(i, 90)
        # timestamp is the tick's log time from the episode's first tick: the two lost ticks stay a gap
        assert got["timestamp"] == pytest.approx((s.tick_ns[k] - s.tick_ns[0]) * 1e-9, abs=1e-4)
        np.testing.assert_allclose(got["state"], s.state[k], atol=1e-6)
        np.testing.assert_allclose(got["action"], s.action[k], atol=1e-6)
        assert got["image_shape"] == [3, 240, 320]
        np.testing.assert_allclose(got["image_channel_mean"], expected_image_mean(s, k), atol=0.03)
    assert out["frames"]["41"]["timestamp"] - out["frames"]["39"]["timestamp"] > 3.5 / 30


def test_statistics_have_quantiles_for_state_action_and_camera(roundtrip):
    out, _ = roundtrip
    stats = {"min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"}
    assert set(out["stats"]["observation.state"]) == stats and out["stats"]["observation.state"]["q50"] == [43]
    assert set(out["stats"]["action"]) == stats and out["stats"]["action"]["q99"] == [50]
    assert set(out["stats"]["observation.images.neck"]) == stats
    assert out["stats"]["observation.images.neck"]["q01"] == [3, 1, 1]
    cols = set(out["episode_columns"])
    assert "source" not in cols
    for feature in ("observation.state", "action", "observation.images.neck", "timestamp", "action.policy"):
        assert {f"stats/{feature}/{s}" for s in stats} <= cols, feature
    # The stored per-episode statistics agree with LeRobot's own compute_episode_stats on the same frames
    # (its quantiles come from a 5000-bin histogram, ours are exact: within a few % of the range; its std is
    # sqrt(E[x^2] - E[x]^2) in float32, ~1e-3 on a constant channel). Differences are relative to the range,
    # absolute where the range is below 1.
    for key, rel in out["episode_stats_rel_diff"].items():
        stat = key.rsplit("/", 1)[1]
        limit = 0.05 if stat.startswith("q") else 2e-3 if stat == "std" else 1e-4
        assert rel < limit, (key, rel)


def test_shuffled_batch(roundtrip):
    out, _ = roundtrip
    assert out["batch"]["state"] == [8, 43] and out["batch"]["image"] == [8, 3, 240, 320]
    assert set(out["batch"]["task"]) == {"pick up the cup"}


def test_an_episode_appended_by_lerobot_reads_back(roundtrip):
    out, sessions = roundtrip
    a = out["after_append"]
    assert (a["num_episodes"], a["num_frames"]) == (3, 192)
    assert a["tasks_index"] == ["pick up the cup", "wave with the right hand"]
    assert a["new_first"]["task"] == a["new_last"]["task"] == "wave with the right hand"
    assert a["new_first"]["episode_index"] == 2 and a["new_last"]["frame_index"] == 11
    np.testing.assert_allclose(a["new_first"]["state"], a["appended_state_first"], atol=1e-6)
    # LeRobot's frames (grey 40 + 10 k) decode from the video it concatenated onto ours.
    np.testing.assert_allclose(a["new_first"]["image_channel_mean"], [40 / 255] * 3, atol=0.02)
    np.testing.assert_allclose(a["new_last"]["image_channel_mean"], [150 / 255] * 3, atol=0.02)
    for i in FRAMES:  # our episodes still read back unchanged
        s, k = _expected(sessions, i)
        np.testing.assert_allclose(a["old"][str(i)]["image_channel_mean"], expected_image_mean(s, k), atol=0.03)
        assert a["old"][str(i)]["task"] == "pick up the cup"
    assert set(a["stats_count"]["observation.state"]) == {192}
