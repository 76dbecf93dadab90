"""bench learn: trains within its budget, evaluates the val windows with the tracking benchmark, writes the figure."""

import json

import pytest

from benchmarks import bench_learn


def test_budget_export_and_val_figure(tmp_path):
    # A budget far under one iteration: train stops after its first iteration (8 envs x 24 steps).
    rc = bench_learn.main(
        [
            "--minutes",
            "0.001",
            "--out",
            str(tmp_path),
            "--spec",
            "builtin",
            "--split",
            "val",
            "--max-windows",
            "2",
            "num_envs=8",
            "motions=builtin",
            "env_threads=1",
            "torch_threads=1",
        ]
    )
    assert rc == 0
    result = json.loads((tmp_path / "learn.json").read_text())
    assert result["env_steps"] == 8 * 24 and result["iterations"] == 1
    assert len(result["curve"]) == 1 and result["curve"][0]["env_steps"] == 8 * 24
    assert result["val"]["windows"] == 2 and 0.0 <= result["val"]["survival"] <= 1.0
    assert result["overrides"][0] == "num_envs=8"
    assert (tmp_path / "policy.pt").exists() and "contended" in result["machine"]


def test_refuses_a_non_positive_budget(tmp_path):
    with pytest.raises(SystemExit):
        bench_learn.main(["--minutes", "0", "--out", str(tmp_path)])


def test_resume_starts_from_the_checkpoint(tmp_path):
    first = tmp_path / "a"
    assert (
        bench_learn.main(
            [
                "--minutes",
                "0.001",
                "--out",
                str(first),
                "--spec",
                "builtin",
                "--split",
                "val",
                "--max-windows",
                "1",
                "num_envs=8",
                "motions=builtin",
                "env_threads=1",
                "torch_threads=1",
            ]
        )
        == 0
    )
    second = tmp_path / "b"
    assert (
        bench_learn.main(
            [
                "--minutes",
                "0.001",
                "--out",
                str(second),
                "--spec",
                "builtin",
                "--split",
                "val",
                "--max-windows",
                "1",
                "--resume",
                str(first / "run" / "checkpoint.pt"),
                "ppo.desired_kl=0.02",
            ]
        )
        == 0
    )
    result = json.loads((second / "learn.json").read_text())
    assert result["iterations"] == 2 and result["env_steps"] == 2 * 8 * 24  # continued the first run's count
    assert result["resumed_from"].endswith("checkpoint.pt")


def test_env_steps_budget_counts_this_run_from_a_checkpoint(tmp_path):
    common = ["--spec", "builtin", "--split", "val", "--max-windows", "1"]
    small = ["num_envs=8", "motions=builtin", "env_threads=1", "torch_threads=1"]
    first = tmp_path / "a"
    assert bench_learn.main(["--env-steps", "1", "--out", str(first), *common, *small]) == 0
    assert json.loads((first / "learn.json").read_text())["iterations"] == 1  # 1 step asked: one whole iteration
    second = tmp_path / "b"
    # 300 env-steps at 8 x 24 = 192 per iteration: two iterations (the first boundary at or past 300 is 384)
    ckpt = first / "run" / "checkpoint.pt"
    assert bench_learn.main(["--env-steps", "300", "--out", str(second), "--resume", str(ckpt), *common]) == 0
    result = json.loads((second / "learn.json").read_text())
    assert result["iterations"] == 3 and result["env_steps"] == 3 * 192 and result["env_steps_this_run"] == 2 * 192
    assert result["budget_env_steps"] == 300 and result["budget_minutes"] is None


def test_exactly_one_budget(tmp_path):
    with pytest.raises(SystemExit):
        bench_learn.main(["--minutes", "1", "--env-steps", "10", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        bench_learn.main(["--out", str(tmp_path)])
