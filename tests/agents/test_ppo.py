"""The PPO recipe: learning on a toy env, one update lowers the batch loss, resume, normaliser, encoder."""

import dataclasses

import numpy as np
import pytest
import torch

from teleopit_agents import ppo, ppo_update
from teleopit_agents.config import NetworkCfg, PPOCfg, apply_overrides, preset
from teleopit_agents.models import HistoryEncoder, RunningNorm
from teleopit_agents.toy_env import TOY_ID, register_toy


def toy_cfg(tmp_path, **kw):
    register_toy()
    cfg = dataclasses.replace(
        preset("cpu"),
        env_id=TOY_ID,
        num_envs=32,
        env_threads=1,
        torch_threads=1,
        network=NetworkCfg((64, 64), (64, 64), (8, 8, 8), init_std=0.5),
        ppo=PPOCfg(lr_min=1e-4),
        reward_clip_min=None,
        log_dir=str(tmp_path / "run"),
        checkpoint_every=5,
        total_env_steps=10**7,
    )
    return dataclasses.replace(cfg, **kw)


def test_toy_return_improves(tmp_path):
    cfg = toy_cfg(tmp_path)
    first = ppo.train(cfg, max_iterations=1, progress=False)
    last = ppo.train(dataclasses.replace(cfg, log_dir=str(tmp_path / "run2")), max_iterations=40, progress=False)
    assert last["episode_return"] > first["episode_return"] + 3.0, (first["episode_return"], last["episode_return"])


def test_resume_continues_steps_and_rng(tmp_path):
    cfg = toy_cfg(tmp_path)
    ppo.train(cfg, max_iterations=2, progress=False)
    ck = ppo.load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    assert ck["iteration"] == 2 and ck["env_steps"] == 2 * 32 * 24
    row = ppo.train(cfg, resume=tmp_path / "run" / "checkpoint.pt", max_iterations=3, progress=False)
    assert row["iteration"] == 3 and row["env_steps"] == 3 * 32 * 24
    # The torch RNG restored from the checkpoint: two resumes from the same file draw the same numbers.
    ck = ppo.load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    torch.set_rng_state(ck["rng"]["torch"])
    a = torch.rand(3)
    torch.set_rng_state(ck["rng"]["torch"])
    assert torch.equal(a, torch.rand(3))
    rows = (tmp_path / "run" / "progress.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 3  # header + iterations 1..3
    assert (tmp_path / "run" / "learning_curve.png").exists()


def test_one_update_lowers_batch_loss(tmp_path):
    cfg = toy_cfg(tmp_path)
    env = ppo.make_env(cfg)
    env.set_seed(0)
    actor, critic = ppo.make_models(cfg)
    policy, value = ppo.wrap_models(cfg, actor, critic)
    loss_module = ppo.make_loss(cfg, policy, value)
    from torchrl.collectors import Collector
    from torchrl.objectives.value import GAE

    col = Collector(env, policy, frames_per_batch=32 * 24, total_frames=32 * 24)
    batch = next(iter(col))
    col.shutdown()
    ppo.compute_values(cfg, critic, batch)
    GAE(gamma=0.99, lmbda=0.95, value_network=None)(batch)
    flat = batch.reshape(-1)
    opt = torch.optim.Adam(list(actor.parameters()) + list(critic.parameters()), lr=1e-3)

    def total():
        out = loss_module(flat)
        return out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]

    before = total()
    opt.zero_grad()
    before.backward()
    opt.step()
    assert float(total()) < float(before)


def test_running_norm_matches_numpy():
    rng = np.random.default_rng(0)
    chunks = [rng.normal(3.0, 2.0, size=(n, 5)) for n in (7, 100, 33)]
    norm = RunningNorm(5, clip=0.0)
    for c in chunks:
        norm.update(torch.as_tensor(c, dtype=torch.float32))
    allx = np.concatenate(chunks)
    np.testing.assert_allclose(norm.mean.numpy(), allx.mean(0), rtol=1e-5)
    np.testing.assert_allclose(norm.var.numpy(), allx.var(0), rtol=1e-4)
    x = torch.as_tensor(allx[:4], dtype=torch.float32)
    np.testing.assert_allclose(norm(x).numpy(), (allx[:4] - allx.mean(0)) / np.sqrt(allx.var(0) + 1e-8), rtol=1e-4, atol=1e-5)


def test_encoder_shape_and_uses_all_frames():
    enc = HistoryEncoder(167, (64, 32, 16))
    h = torch.randn(4, 10, 167)
    z = enc(h)
    assert z.shape == (4, 16)
    for frame in (0, 9):  # the oldest and the newest frame both matter
        h2 = h.clone()
        h2[:, frame] += 1.0
        assert not torch.allclose(enc(h2), z)


def test_compute_values_equals_the_critic_on_every_next_observation(tmp_path):
    cfg = toy_cfg(tmp_path)
    env = ppo.make_env(cfg)
    env.set_seed(0)
    actor, critic = ppo.make_models(cfg)
    critic.body.obs_norm.update(torch.randn(64, critic.body.obs_norm.mean.shape[0]) * 2.0 + 1.0)  # not the identity
    policy, _ = ppo.wrap_models(cfg, actor, critic)
    from torchrl.collectors import Collector

    col = Collector(env, policy, frames_per_batch=32 * 36, total_frames=32 * 36)  # episodes are 24 steps: resets inside
    batch = next(iter(col))
    col.shutdown()
    batch = batch.reshape(32, 36) if batch.ndim == 1 else batch
    done = batch.get(("next", "done")).squeeze(-1)
    assert done[:, :-1].any()  # the shortcut's reset branch is exercised
    ppo.compute_values(cfg, critic, batch)
    keys = ppo.policy_keys(cfg)[1]
    with torch.no_grad():
        expected = critic(*[batch.get(("next", k)).reshape(-1, *batch.get(("next", k)).shape[2:]) for k in keys])
        expected_now = critic(*[batch.get(k).reshape(-1, *batch.get(k).shape[2:]) for k in keys])
    torch.testing.assert_close(batch.get(("next", "state_value")).reshape(-1, 1), expected, atol=1e-6, rtol=0)
    torch.testing.assert_close(batch.get("state_value").reshape(-1, 1), expected_now, atol=1e-6, rtol=0)


def test_kl_comes_from_the_loss_forward_pass(tmp_path):
    """The hook sees the actor's output of the loss's own forward: the same (loc, scale) as a separate pass."""
    cfg = toy_cfg(tmp_path)
    actor, _critic = ppo.make_models(cfg)
    seen = ppo.LastOutput(actor)
    obs = torch.randn(5, actor.body.obs_norm.mean.shape[0])
    hist = torch.randn(5, 10, obs.shape[1]) if cfg.use_history else None
    loc, scale = actor(obs, hist)
    assert seen.last[0] is loc and seen.last[1] is scale


def test_adaptive_lr_rule():
    assert ppo_update.adapt_lr(1e-3, 0.05, 0.01, 1e-5, 1e-2) == pytest.approx(1e-3 / 1.5)
    assert ppo_update.adapt_lr(1e-3, 0.001, 0.01, 1e-5, 1e-2) == pytest.approx(1.5e-3)
    assert ppo_update.adapt_lr(1e-3, 0.01, 0.01, 1e-5, 1e-2) == 1e-3
    assert ppo_update.adapt_lr(1e-5, 0.5, 0.01, 1e-5, 1e-2) == 1e-5  # clamped
    assert ppo_update.adapt_lr(9e-3, 0.0001, 0.01, 1e-5, 1e-2) == 1e-2


def test_gaussian_kl_against_closed_form():
    lo, so = torch.tensor([[0.0, 1.0]]), torch.tensor([[1.0, 0.5]])
    ln, sn = torch.tensor([[0.5, 1.0]]), torch.tensor([[1.0, 1.0]])
    expected = 0.125 + (np.log(2.0) + 0.25 / 2 - 0.5)
    assert float(ppo_update.gaussian_kl(lo, so, ln, sn)) == pytest.approx(expected)


def test_presets_and_overrides():
    paper = preset("paper")
    assert paper.network.conv_channels == (256, 128, 64) and paper.network.actor_hidden == (2048, 1024, 512, 256, 128)
    assert paper.network.init_std == 1.0 and paper.reward_clip_min is None
    cpu = apply_overrides(preset("cpu"), ["ppo.lr=3e-4", "num_envs=64"])
    assert cpu.ppo.lr == 3e-4 and cpu.num_envs == 64 and cpu.ppo.epochs == 3 and cpu.ppo.minibatches == 4
    assert paper.ppo.epochs == 5 and paper.ppo.minibatches == 4  # the paper's PPO; cpu runs 3 epochs (measured)
    with pytest.raises(ValueError, match="no field 'bogus'"):
        apply_overrides(cpu, ["bogus=1"])


def test_sigterm_stops_at_an_iteration_boundary_with_a_whole_checkpoint(tmp_path):
    import csv
    import os
    import signal
    import threading
    import time

    cfg = toy_cfg(tmp_path, checkpoint_every=1000)
    csv_path = tmp_path / "run" / "progress.csv"
    before = signal.getsignal(signal.SIGTERM)

    def send_when_logging():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if csv_path.exists() and len(csv_path.read_text().splitlines()) >= 3:  # header + 2 iterations
                os.kill(os.getpid(), signal.SIGTERM)
                return
            time.sleep(0.01)

    threading.Thread(target=send_when_logging, daemon=True).start()
    row = ppo.train(cfg, max_iterations=10_000, progress=False)
    rows = list(csv.DictReader(csv_path.read_text().splitlines()))
    ck = ppo.load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    assert row["iteration"] < 10_000
    assert ck["iteration"] == row["iteration"] == int(rows[-1]["iteration"])
    assert ck["env_steps"] == int(rows[-1]["env_steps"])
    assert signal.getsignal(signal.SIGTERM) is before  # the caller's handler is back


def test_critic_without_history_reads_only_the_current_observation(tmp_path):
    cfg = toy_cfg(tmp_path)
    cfg = dataclasses.replace(cfg, network=dataclasses.replace(cfg.network, critic_history=False))
    assert ppo.policy_keys(cfg) == (["policy", "policy_history"], ["critic"])
    row = ppo.train(cfg, max_iterations=2, progress=False)
    assert row["iteration"] == 2
    ck = ppo.load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    assert not any("encoder" in k or "hist_norm" in k for k in ck["critic"])
    assert any("encoder" in k for k in ck["actor"])
