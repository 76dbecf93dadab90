"""``--new-critic``: a resume keeps the actor (weights and Adam moments), replaces the critic, warms it up alone."""

import csv
import dataclasses

import pytest
import torch

from teleopit_agents import ppo
from teleopit_agents.critic_swap import CriticSwap, restore_actor_only
from teleopit_agents.resume import ResumeRefused
from teleopit_agents.train import main as train_main
from tests.agents.test_ppo import toy_cfg


@pytest.fixture
def trained(tmp_path):
    cfg = toy_cfg(tmp_path)
    ppo.train(cfg, max_iterations=3, progress=False)
    return cfg, tmp_path / "run" / "checkpoint.pt"


def _no_critic_history(cfg):
    return dataclasses.replace(cfg, network=dataclasses.replace(cfg.network, critic_history=False))


def _params(module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.named_parameters()}


def test_a_critic_change_needs_new_critic(trained):
    cfg, path = trained
    with pytest.raises(ResumeRefused, match=r"network.critic_history = False.*--new-critic"):
        ppo.train(_no_critic_history(cfg), resume=path, max_iterations=4, progress=False)
    actor_change = dataclasses.replace(cfg, network=dataclasses.replace(cfg.network, actor_hidden=(32, 32)))
    with pytest.raises(ResumeRefused, match="network.actor_hidden"):  # the actor stays locked even then
        ppo.train(actor_change, resume=path, max_iterations=4, progress=False, new_critic=CriticSwap(1))


def test_restore_keeps_the_actor_its_moments_and_the_critic_normaliser(trained):
    cfg, path = trained
    ck = ppo.load_checkpoint(path)
    new_cfg = _no_critic_history(cfg)
    actor, critic = ppo.make_models(new_cfg)
    params = list(actor.parameters()) + list(critic.parameters())
    optim = torch.optim.Adam(params, lr=1e-3)
    fresh_critic = {k: v.clone() for k, v in critic.state_dict().items()}
    lr, steps, iteration, _ = restore_actor_only(ck, actor, critic, optim, None)
    assert (lr, steps, iteration) == (ck["lr"], ck["env_steps"], ck["iteration"])
    for k, v in actor.state_dict().items():
        assert torch.equal(v, ck["actor"][k]), k
    state = critic.state_dict()
    assert not any("encoder" in k or "hist_norm" in k for k in state)  # the new critic has no history encoder
    for k in ("body.obs_norm.mean", "body.obs_norm.var", "body.obs_norm.count"):
        assert torch.equal(state[k], ck["critic"][k]), k  # same critic observation: its statistics carry over
    for k, v in state.items():
        if not k.startswith("body.obs_norm."):
            assert torch.equal(v, fresh_critic[k]), k  # the rest is the fresh initialisation
    n_actor = len(list(actor.parameters()))
    saved = ck["optim"]["state"]
    assert set(optim.state_dict()["state"]) == {i for i in saved if int(i) < n_actor}
    for i in range(n_actor):
        assert torch.equal(optim.state_dict()["state"][i]["exp_avg"], saved[i]["exp_avg"])


def test_warmup_trains_the_value_only_then_the_actor(trained, tmp_path):
    cfg, path = trained
    before = ppo.load_checkpoint(path)
    new_cfg = _no_critic_history(cfg)
    ppo.train(new_cfg, resume=path, max_iterations=6, progress=False, new_critic=CriticSwap(2, 3e-3))
    after = ppo.load_checkpoint(path)  # the run writes to the same log dir
    assert after["iteration"] == 6 and after["cfg"]["network"]["critic_history"] is False
    actor_keys = [k for k in before["actor"] if "norm" not in k]  # parameters (normaliser statistics move on)
    with open(tmp_path / "run" / "progress.csv") as f:
        rows = [r for r in csv.DictReader(f) if int(r["iteration"]) > 3]
    assert [float(r["lr"]) for r in rows[:2]] == [3e-3, 3e-3] and float(rows[2]["lr"]) != 3e-3
    assert float(rows[0]["kl"]) < 1e-9 and float(rows[1]["kl"]) < 1e-9  # the actor did not move in the warm-up
    assert float(rows[2]["kl"]) > 1e-9  # then it trains
    assert any(not torch.equal(after["actor"][k], before["actor"][k]) for k in actor_keys)
    with open(tmp_path / "run" / "resume_log.csv") as f:
        log = {r["field"]: r["after"] for r in csv.DictReader(f)}
    assert log["network.critic_history"] == "False" and log["(new critic)"] == "warm-up 2 iterations at lr 0.003"
    ppo.train(new_cfg, resume=path, max_iterations=7, progress=False)  # the new network resumes as any other


def test_warmup_leaves_the_actor_parameters_bit_identical(trained):
    cfg, path = trained
    before = ppo.load_checkpoint(path)
    ppo.train(_no_critic_history(cfg), resume=path, max_iterations=5, progress=False, new_critic=CriticSwap(2))
    after = ppo.load_checkpoint(path)
    for k in before["actor"]:
        if "norm" not in k:
            assert torch.equal(after["actor"][k], before["actor"][k]), k
    assert any(not torch.equal(v, before["critic"].get(k, torch.empty(0))) for k, v in after["critic"].items())


def test_cli_refuses_new_critic_without_a_checkpoint(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        train_main(["--new-critic", "--resume", str(tmp_path / "none.pt"), "network.critic_history=False"])
    assert exc.value.code == 2 and "--new-critic needs --resume" in capsys.readouterr().err


def test_swap_settings_are_checked():
    with pytest.raises(ValueError, match="warmup_lr"):
        CriticSwap(10, 0.0)
    assert CriticSwap(2).warming_up(1) and not CriticSwap(2).warming_up(2)
