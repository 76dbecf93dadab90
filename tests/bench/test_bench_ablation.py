"""``teleopit bench ablation``: policy discovery by name, mean and spread over seeds, the no-policy error."""

import json

import numpy as np
import pytest
import torch
from torch import nn

from benchmarks import bench_ablation as ba


class ConstPolicy(nn.Module):
    def __init__(self, value: float):
        super().__init__()
        self.value = value

    def forward(self, obs: torch.Tensor, obs_history: torch.Tensor) -> torch.Tensor:
        return obs[:, :29] * 0.0 + obs_history[:, -1, :29] * 0.0 + self.value


def save_policy(path, value=0.0):
    inputs = (torch.zeros(2, 167), torch.zeros(2, 10, 167))
    torch.jit.save(torch.jit.trace(ConstPolicy(value), inputs), str(path))
    return path


@pytest.mark.parametrize(
    "stem,expected",
    [
        ("full_seed0", ("full", 0)),
        ("no_history_seed12", ("no_history", 12)),
        ("NoHistory-seed1", ("no_history", 1)),
        ("no-rewind_seed3", ("no_rewind", 3)),
        ("norewind_seed2", ("no_rewind", 2)),
        ("g1track", None),
        ("full_seedx", None),
        ("full", None),
    ],
)
def test_parse_name(stem, expected):
    assert ba.parse_name(stem) == expected


def test_find_policies(tmp_path):
    for name in (
        "full_seed1.pt",
        "full_seed0.pt",
        "full_seed0.pt2",
        "no_rewind_seed0.pt2",
        "nohistory_seed4.pt",
        "junk.pt",
        "full_seed2.json",
    ):
        (tmp_path / name).write_bytes(b"")
    found = ba.find_policies(tmp_path)
    assert [(p.path.name, p.variant, p.seed) for p in found] == [
        ("full_seed0.pt", "full", 0),
        ("full_seed1.pt", "full", 1),
        ("nohistory_seed4.pt", "no_history", 4),
        ("no_rewind_seed0.pt2", "no_rewind", 0),
    ]
    assert ba.find_policies(tmp_path / "missing") == []


def test_spread():
    s = ba.spread([0.5, 0.7, None])
    assert s["mean"] == pytest.approx(0.6) and s["std"] == pytest.approx(np.sqrt(0.02)) and s["seeds"] == 2
    assert ba.spread([0.4]) == {"mean": 0.4, "std": None, "seeds": 1}
    assert ba.spread([None]) == {"mean": None, "std": None, "seeds": 0}


def test_variant_check_warns_on_wrong_env():
    p = ba.AblationPolicy(ba.Path("full_seed0.pt"), "full", 0)
    assert ba.check_variant(p, {"env_id": "Teleopit/G1Track-NoHistory-v0"}) is not None
    assert ba.check_variant(p, {"env_id": "Teleopit/G1Track-v0"}) is None
    assert ba.check_variant(p, {}) is None


def test_no_policies_is_an_error(tmp_path, capsys):
    rc = ba.main(["--dir", str(tmp_path), "--out", str(tmp_path / "out")])
    assert rc == 1
    err = capsys.readouterr().err
    assert "no ablation policies" in err and "full_seed0.pt" in err
    assert not (tmp_path / "out").exists()


def test_end_to_end(tmp_path):
    d = tmp_path / "ablations"
    d.mkdir()
    save_policy(d / "full_seed0.pt", 0.0)
    save_policy(d / "full_seed1.pt", 0.3)
    save_policy(d / "no_history_seed0.pt", 0.0)
    out = tmp_path / "out"
    rc = ba.main(
        [
            "--dir",
            str(d),
            "--motions",
            "builtin",
            "--subset",
            "builtin",
            "--horizon",
            "1",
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
    assert rc == 0
    doc = json.loads((out / "ablation.json").read_text())
    per, agg = doc["per_policy"]["builtin"], doc["subsets"]["builtin"]
    assert set(per) == {"full_seed0", "full_seed1", "no_history_seed0"}  # no baselines in the ablation
    surv = [per["full_seed0"]["survival"], per["full_seed1"]["survival"]]
    assert agg["full"]["survival"]["mean"] == pytest.approx(np.mean(surv))
    assert agg["full"]["survival"]["std"] == pytest.approx(np.std(surv, ddof=1))
    assert agg["no_history"]["survival"] == {"mean": per["no_history_seed0"]["survival"], "std": None, "seeds": 1}
    assert "no_rewind" not in agg
    text = (out / "ablation.md").read_text()
    assert "7.9e9 env-steps" in text and "not available offline" in text and "ours: w/o rewind | - |" in text


def test_budget_line():
    """Reads the keys ``teleopit export`` writes (env_steps, train_wall_s, train_cores, preset)."""
    line = ba.budget_line(
        [
            {"env_steps": 7.9e7, "preset": "cpu", "train_cores": 2, "train_wall_s": 100.0},
            {"env_steps": 3.95e7, "train_wall_s": 250.4},
        ]
    )
    assert "3.95e+07-7.9e+07 env-steps" in line and "(1.00% of the paper's at most)" in line
    assert "100-250 s wall time" in line and "2 cores" in line and "preset cpu" in line and "7.9e9 env-steps" in line
    same = ba.budget_line([{"env_steps": 1001472, "train_wall_s": 493.0}, {"env_steps": 1001472, "train_wall_s": 493.2}])
    assert "1e+06 env-steps per policy" in same and "493 s wall time" in same
    assert "env-steps unknown" in ba.budget_line([{}])
