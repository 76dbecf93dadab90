"""``teleopit bench tracking`` end to end on short windows of the built-in clips, and its CLI contract."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from benchmarks import bench_tracking as bt
from teleopit_envs.motion.synthetic import builtin_clips
from teleopit_envs.tracking.terminations import CAUSE_CODES

HORIZON = 1.0  # s: 50 steps, short windows keep the test fast


class ZeroPolicy(nn.Module):
    """Always the zero action: through the policy path it must equal the ``zero_action`` baseline."""

    def forward(self, obs: torch.Tensor, obs_history: torch.Tensor) -> torch.Tensor:
        return obs[:, :29] * 0.0 + obs_history[:, -1, :29] * 0.0


def export_zero_policy(path: Path) -> Path:
    inputs = (torch.zeros(2, 167), torch.zeros(2, 10, 167))
    torch.jit.save(torch.jit.trace(ZeroPolicy(), inputs), str(path))
    return path


def export_untrained_actor(path: Path) -> Path:
    from teleopit_agents.config import TrainCfg
    from teleopit_agents.export import DeterministicPolicy, example_inputs
    from teleopit_agents.ppo import make_models

    torch.manual_seed(0)
    actor, _ = make_models(TrainCfg())
    torch.jit.save(torch.jit.trace(DeterministicPolicy(actor).eval(), example_inputs()), str(path))
    return path


def read_rows(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def bench_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bench")
    zero = export_zero_policy(tmp / "zero_net.pt")
    actor = export_untrained_actor(tmp / "untrained.pt")
    out = tmp / "out"
    rc = bt.main(
        [
            "--policy",
            str(zero),
            "--policy",
            str(actor),
            "--motions",
            "builtin",
            "--subset",
            "builtin",
            "--horizon",
            str(HORIZON),
            "--stride",
            "20",
            "--max-windows",
            "2",
            "--out",
            str(out),
            "--no-progress",
            "--threads",
            "1",
        ]
    )
    return rc, out


def test_outputs_written(bench_run):
    rc, out = bench_run
    assert rc == 0
    for name in ("results.json", "windows.csv", "table.md", "sr_survival.png"):
        assert (out / name).stat().st_size > 0, name
    doc = json.loads((out / "results.json").read_text())
    assert set(doc["machine"]) >= {"start", "end", "contended"}
    entries = doc["subsets"]["builtin"]
    assert set(entries) == {"zero_net", "untrained", "pd_replay", "zero_action"}
    for e in entries.values():
        assert e["windows"] == 2
        assert set(e) >= {"sr", "sr_ci95", "survival", "mpjpe_m", "root_pos_m", "root_ori_rad", "root_vel_mps"}
        assert 0.0 <= e["survival"] <= 1.0
        assert set(e["sr_by_orientation_reading"]) == {"tilt", "geodesic", "gravity_z"}
        if e["sr"] == 0.0:
            assert e["mpjpe_m"] is None  # metrics only over successful windows
        else:
            assert e["mpjpe_m"] > 0.0
        assert e["sr_by_orientation_reading"]["geodesic"]["sr"] <= e["sr"]  # geodesic >= tilt: stricter
    rows = read_rows(out / "windows.csv")
    assert len(rows) == 4 * 2
    assert {r["clip"] for r in rows} == {"arm_swings", "squat"}


def test_policy_path_equals_zero_action_baseline(bench_run):
    _, out = bench_run
    rows = read_rows(out / "windows.csv")
    by = {(r["policy"], r["clip"]): r for r in rows}
    for clip in ("arm_swings", "squat"):
        a, b = by[("zero_net", clip)], by[("zero_action", clip)]
        assert a["survived_steps"] == b["survived_steps"]
        assert a["mpjpe_m"] == b["mpjpe_m"]


def test_table_layout(bench_run):
    _, out = bench_run
    text = (out / "table.md").read_text()
    for name in ("TWIST2", "SONIC", "HoloMotion", "pd_replay", "zero_action", "untrained"):
        assert name in text
    assert "published, on the authors' data" in text and ("not available offline" in text or "paper_tables.json" in text)
    assert "(n=2) (too small to compare)" in text


def test_table_quotes_published_rows_beside_ours():
    """All five published columns per subset, from the paper's table; ours labelled "measured here" with the data named."""
    published = {
        "windows": {"mocap": 181, "pico": 67},
        "mocap": {"TWIST2": [43.1, 0.248, 0.372, 0.235, 0.245]},
        "pico": {"TWIST2": [64.2, 0.209, 1.003, 0.292, 0.417]},
    }
    entry = {
        "windows": 30,
        "sr": 0.5,
        "sr_ci95": [0.3, 0.7],
        "survival": 0.75,
        "mpjpe_m": 0.04,
        "root_pos_m": 0.5,
        "root_ori_rad": 0.1,
        "root_vel_mps": 0.2,
        "sr_by_orientation_reading": {m: {"sr": 0.5} for m in bt.ORIENTATION_MODES},
    }
    text = bt.table_markdown(
        {"mocap": {"twist2": entry}, "pico_walks": {"twist2": entry}},
        published=published,
        data_names={"mocap": "assets/datasets/default.toml", "pico_walks": "five PICO walks"},
    )
    row = next(line for line in text.splitlines() if line.startswith("| TWIST2 (published"))
    assert "0.431 (n=181) | 0.248 | 0.372 | 0.235 | 0.245 | - | 0.642 (n=67) | 0.209 | 1.003 | 0.292 | 0.417 | -" in row
    ours = next(line for line in text.splitlines() if line.startswith("| twist2 (measured here)"))
    assert "0.500 [0.30, 0.70] | 0.0400 | 0.5000 | 0.1000 | 0.2000 | 0.750" in ours
    assert "- pico_walks: five PICO walks" in text
    assert "| SONIC (published, on the authors' data) | - |" in text  # no SONIC numbers given: dashes


def run_default_env(clip_index: int, horizon_s: float):
    """The env's own termination (orientation termination on, default tilt) under PD replay: (step, cause) at the end."""
    from teleopit_envs.tracking.factory import make_g1track_vector

    env = make_g1track_vector(1, history=True, rewind=False, motions="builtin", eval=True, episode_length_s=horizon_s)
    core = env.unwrapped.core
    env.reset(options={"reset_mask": np.ones(1, bool), "clip": np.array([clip_index]), "time": np.array([0.0])})
    for t in range(1, round(horizon_s * 50) + 1):
        _, _, term, trunc, info = env.step(bt.pd_replay_action(core))
        if term[0] or trunc[0]:
            return t, int(info["termination_cause"][0])
    raise AssertionError("the env neither terminated nor truncated at its time limit")


def test_posthoc_termination_matches_the_env():
    """The benchmark judges terminations itself: they agree with the env's own rule (default reading)."""
    cfg = bt.BenchCfg(horizon_s=2.0, stride_s=20.0, max_windows=2, progress=False, nthread=1)
    _, rows = bt.run_benchmark([], [bt.Subset("builtin", "builtin")], cfg)
    names = [c.name for c in builtin_clips()]
    replay = [r for r in rows if r.policy == "pd_replay"]
    assert len(replay) == 2 and any(not r.success(cfg.horizon_steps) for r in replay)  # PD replay falls within 2 s
    for r in replay:
        step, cause = run_default_env(names.index(r.clip), cfg.horizon_s)
        if r.success(cfg.horizon_steps):
            assert (step, cause) == (cfg.horizon_steps, CAUSE_CODES["time_limit"])
        else:
            assert step == r.survived["tilt"] + 1
            assert cause == CAUSE_CODES[r.cause]


def test_short_clip_gives_no_window(tmp_path, capsys):
    from teleopit_envs.motion.dataset import windows

    clips = builtin_clips()
    assert all(len(windows([c], 15.0, 10.0)) == 0 for c in clips)  # all built-in clips are shorter than 15 s
    rc = bt.main(["--motions", "builtin", "--subset", "short", "--horizon", "15", "--out", str(tmp_path), "--no-progress"])
    assert rc == 0
    assert json.loads((tmp_path / "results.json").read_text())["subsets"]["short"] == {}
    assert "no window" in capsys.readouterr().err


def test_motions_subset_count_mismatch(tmp_path, capsys):
    rc = bt.main(["--motions", "builtin", "--motions", "builtin", "--subset", "a", "--out", str(tmp_path)])
    assert rc == 2
    assert "pair by order" in capsys.readouterr().err


def test_with_hands_reports_both_models_and_the_gap(tmp_path):
    rc = bt.main(
        [
            "--model",
            "with-hands",
            "--motions",
            "builtin",
            "--subset",
            "b",
            "--horizon",
            "2",
            "--max-windows",
            "2",
            "--threads",
            "1",
            "--out",
            str(tmp_path),
            "--no-progress",
        ]
    )
    assert rc == 0
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["config"]["models"] == ["default", "with-hands"]
    for pol in bt.BASELINES:
        d, h, g = doc["subsets"]["b"][pol], doc["with_hands"]["b"][pol], doc["gap"]["b"][pol]
        assert d["windows"] == h["windows"] == 2
        assert g["survival"] == pytest.approx(h["survival"] - d["survival"])
        assert g["sr"] == pytest.approx(h["sr"] - d["sr"])
    rows = (tmp_path / "windows.csv").read_text().splitlines()
    models = [line.split(",")[1] for line in rows[1:]]
    assert models.count("default") == models.count("with-hands") == 2 * len(bt.BASELINES)
    assert "## Sim-to-sim" in (tmp_path / "table.md").read_text()


def test_policy_stem_clash(tmp_path, capsys):
    p = export_zero_policy(tmp_path / "pd_replay.pt")
    rc = bt.main(["--policy", str(p), "--motions", "builtin", "--subset", "b", "--out", str(tmp_path / "o")])
    assert rc == 2 and "clashes with a baseline" in capsys.readouterr().err


def test_spec_subset_pairs_with_split(tmp_path):
    """A TOML --motions picks its split by the --subset name (unknown split = clear error)."""
    spec = tmp_path / "spec.toml"
    spec.write_text('[splits.mocap]\nclips = [{ file = "nope.csv" }]\n')
    subsets = bt.parse_subsets([str(spec)], ["mocap"])
    assert subsets == [bt.Subset("mocap", str(spec))]
    assert bt.parse_subsets(None, None) == [bt.Subset("mocap", bt.DEFAULT_SPEC), bt.Subset("pico", bt.DEFAULT_SPEC)]


def test_video(tmp_path):
    """--video writes one MP4 per rendered window (skipped where no OpenGL context can be made)."""
    pytest.importorskip("imageio")
    try:
        from teleopit_envs.render import SceneRenderer
        from teleopit_envs.robots.g1_model import build_kinematic_model

        SceneRenderer(build_kinematic_model(), 64, 64).renderer.close()
    except Exception as e:  # noqa: BLE001
        pytest.skip(f"no OpenGL rendering here: {e}")
    rc = bt.main(
        [
            "--motions",
            "builtin",
            "--subset",
            "v",
            "--horizon",
            "0.2",
            "--stride",
            "20",
            "--max-windows",
            "1",
            "--video",
            str(tmp_path / "video"),
            "--video-windows",
            "1",
            "--out",
            str(tmp_path / "o"),
            "--no-progress",
        ]
    )
    assert rc == 0
    assert sorted(p.name for p in (tmp_path / "video").iterdir()) == [
        "v_pd_replay_arm_swings_0s.mp4",
        "v_zero_action_arm_swings_0s.mp4",
    ]


def test_spec_without_data_is_refused(monkeypatch, capsys, tmp_path):
    """Without the shared data a spec subset must not quietly become the built-in clips under its name."""
    from teleopit_envs import paths

    monkeypatch.setattr(paths, "data_root", lambda: None)
    rc = bt.main(["--motions", bt.DEFAULT_SPEC, "--subset", "mocap", "--out", str(tmp_path), "--no-progress"])
    assert rc == 2 and "need the shared data" in capsys.readouterr().err
    rc = bt.main(["--motions", str(tmp_path / "none.toml"), "--subset", "mocap", "--out", str(tmp_path), "--no-progress"])
    assert rc == 2 and "no such dataset spec" in capsys.readouterr().err


def test_metrics_zero_at_the_reference_state():
    """Right after a reset the robot is the reference: every metric (on the env's own containers) is ~0."""
    from teleopit_envs.tracking import metrics as mt

    cfg = bt.BenchCfg(horizon_s=1.0, progress=False, nthread=1)
    clips = builtin_clips()
    env = bt.make_env(clips, len(clips), cfg)
    env.reset(options={"reset_mask": np.ones(len(clips), bool), "clip": np.arange(len(clips)), "time": np.full(len(clips), 0.5)})
    core = env.unwrapped.core
    m = mt.step_metrics(core.robot_state(), core.reference())
    for k in ("mpjpe_m", "root_pos_m", "root_ori_rad"):
        np.testing.assert_allclose(m[k], 0.0, atol=1e-6, err_msg=k)
    np.testing.assert_allclose(m["root_vel_mps"], 0.0, atol=1e-6)


def test_bench_builds_envs_from_contracts_and_refuses_mismatches():
    import dataclasses

    from teleopit_envs.tracking import twist2 as tw
    from teleopit_envs.tracking.contract import ContractMismatchError, paper_contract

    cfg = bt.BenchCfg(nthread=1)
    assert bt.env_cfg(cfg).actuation is None  # the paper's position PD
    t = bt.env_cfg(cfg, tw.contract_g1_mjlab())
    assert (t.physics_dt, t.decimation, t.actuation.kind) == (0.001, 20, "torque_pd")
    fast = dataclasses.replace(paper_contract(), control_dt=0.01)
    with pytest.raises(ContractMismatchError, match="'control_dt'"):
        bt.env_cfg(cfg, fast)
    wrong_hash = dataclasses.replace(paper_contract(), robot=dataclasses.replace(paper_contract().robot, xml_sha256="0" * 64))
    with pytest.raises(ContractMismatchError, match="'robot.xml_sha256'"):
        bt.env_cfg(cfg, wrong_hash)
