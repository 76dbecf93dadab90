"""A resume refuses a new network, observation layout or robot model, and logs every other change."""

import csv
import dataclasses
from pathlib import Path

import pytest

from teleopit_agents import ppo
from teleopit_agents.config import NetworkCfg, apply_overrides
from teleopit_agents.resume import ResumeRefused, check_resume, config_changes
from tests.agents.test_ppo import toy_cfg


@pytest.fixture
def trained(tmp_path):
    cfg = toy_cfg(tmp_path)
    ppo.train(cfg, max_iterations=2, progress=False)
    return cfg, tmp_path / "run" / "checkpoint.pt"


def test_data_and_schedule_may_change_and_are_logged(trained, tmp_path):
    cfg, path = trained
    new = apply_overrides(cfg, ["ppo.desired_kl=0.02", "ppo.lr=3e-4", "seed=7"])
    row = ppo.train(new, resume=path, max_iterations=3, progress=False)
    assert row["iteration"] == 3
    with open(tmp_path / "run" / "resume_log.csv") as f:
        rows = list(csv.DictReader(f))
    changed = {r["field"]: (r["before"], r["after"]) for r in rows}
    assert changed == {"ppo.desired_kl": ("0.01", "0.02"), "ppo.lr": ("0.0005", "0.0003"), "seed": ("0", "7")}
    assert {r["env_steps"] for r in rows} == {str(2 * 32 * 24)} and {r["iteration"] for r in rows} == {"2"}


def test_unchanged_resume_logs_one_row(trained, tmp_path):
    cfg, path = trained
    ppo.train(cfg, resume=path, max_iterations=3, progress=False)
    with open(tmp_path / "run" / "resume_log.csv") as f:
        assert [r["field"] for r in csv.DictReader(f)] == ["(resumed)"]


def test_network_change_is_refused_by_name(trained):
    cfg, path = trained
    wider = dataclasses.replace(cfg, network=NetworkCfg((128, 64), (64, 64), (8, 8, 8), init_std=0.5))
    with pytest.raises(ResumeRefused, match=r"network.actor_hidden = \(128, 64\).*network.actor_hidden = \(64, 64\)"):
        ppo.train(wider, resume=path, max_iterations=3, progress=False)
    with pytest.raises(ResumeRefused, match="env_id"):
        check_resume(ppo.load_checkpoint(path), dataclasses.replace(cfg, env_id="Teleopit/G1Track-NoHistory-v0"), None)


def test_layout_and_robot_changes_are_refused(trained):
    cfg, path = trained
    ck = ppo.load_checkpoint(path)
    assert check_resume(ck, cfg, ck["g1_xml_sha256"]) == []
    with pytest.raises(ResumeRefused, match=r"robot model g1_mjlab.xml SHA-256 0123456789ab"):
        check_resume({**ck, "g1_xml_sha256": "f" * 64}, cfg, "0123456789ab" + "0" * 52)
    with pytest.raises(ResumeRefused, match="observation layout"):
        check_resume({**ck, "obs_layout": {**ck["obs_layout"], "policy": 100}}, cfg, None)


def test_config_changes_ignore_the_log_dir(trained):
    cfg, path = trained
    assert config_changes(ppo.load_checkpoint(path)["cfg"], dataclasses.replace(cfg, log_dir="elsewhere")) == []


def test_wall_time_limit_stops_with_a_checkpoint(tmp_path):
    cfg = toy_cfg(tmp_path)
    row = ppo.train(cfg, max_iterations=50, progress=False, max_wall_s=1e-3)
    assert row["iteration"] == 1  # at least one iteration, then the limit is already past
    assert ppo.load_checkpoint(tmp_path / "run" / "checkpoint.pt")["iteration"] == 1


def test_a_field_newer_than_the_checkpoint_takes_its_default(trained):
    cfg, path = trained
    ck = ppo.load_checkpoint(path)
    del ck["cfg"]["network"]["critic_history"]  # as in a checkpoint written before the field existed
    assert check_resume(ck, cfg, None) == []


class _Marker:
    """Unpickling this writes a file: a checkpoint carrying it must be refused before it runs."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_a_checkpoint_that_would_run_code_is_refused(tmp_path, capsys):
    import torch

    from teleopit_agents.train import main

    marker = tmp_path / "ran"
    evil = tmp_path / "evil.pt"
    torch.save({"cfg": {}, "payload": _Marker(marker)}, evil)
    assert main(["--resume", str(evil), "--no-progress"]) == 2
    assert "evil.pt: refused as a checkpoint" in capsys.readouterr().err
    assert not marker.exists()


CAMPAIGN = Path(__file__).resolve().parents[2] / "assets" / "policies" / "g1track_campaign" / "checkpoint.pt"


@pytest.mark.slow
def test_the_committed_campaign_checkpoint_resumes(tmp_path, data_root):
    """One more iteration of the campaign (8 envs x 4 steps): its counters go on, and the new checkpoint has the
    same keys (the training state a later burst resumes from)."""
    ck = ppo.load_checkpoint(CAMPAIGN)
    saved = ppo.cfg_from_dict(ck["cfg"])
    cfg = dataclasses.replace(
        saved,
        num_envs=8,
        env_threads=1,
        torch_threads=1,
        device="cpu",
        log_dir=str(tmp_path / "run"),
        ppo=dataclasses.replace(saved.ppo, steps_per_env=4),
    )
    row = ppo.train(cfg, resume=CAMPAIGN, max_iterations=ck["iteration"] + 1, progress=False)
    assert (row["iteration"], row["env_steps"]) == (ck["iteration"] + 1, ck["env_steps"] + 8 * 4)
    new = ppo.load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    assert sorted(new) == sorted(ck) and sorted(new["rng"]) == sorted(ck["rng"])
    with open(tmp_path / "run" / "resume_log.csv") as f:
        logged = {r["field"] for r in csv.DictReader(f)}
    assert {"num_envs", "ppo.steps_per_env"} <= logged
