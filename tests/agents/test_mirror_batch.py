"""Mirror augmentation of the PPO batch: mirrored inputs, copied advantages, old quantities recomputed exactly."""

import dataclasses

import pytest
import torch
from torch.distributions import Independent, Normal
from torchrl.collectors import Collector
from torchrl.objectives.value import GAE

from teleopit_agents import ppo, ppo_update
from teleopit_agents.config import NetworkCfg, preset
from teleopit_agents.mirror_batch import mirrored_twin
from teleopit_envs.tracking.mirror import mirror_action, mirror_critic_obs, mirror_policy_history, mirror_policy_obs


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    cfg = dataclasses.replace(
        preset("cpu"),
        motions="builtin",
        num_envs=8,
        env_threads=1,
        torch_threads=1,
        network=NetworkCfg((64, 64), (64, 64), (8, 8, 8), init_std=0.5),
        log_dir=str(tmp_path_factory.mktemp("run")),
    )
    torch.manual_seed(0)
    env = ppo.make_env(cfg)
    env.set_seed(0)
    actor, critic = ppo.make_models(cfg)
    ppo.warm_up_normalizers(cfg, env, actor, critic)
    policy, value = ppo.wrap_models(cfg, actor, critic)
    loss = ppo.make_loss(cfg, policy, value)
    batch = next(iter(Collector(env, policy, frames_per_batch=8 * 24, total_frames=8 * 24)))
    batch = batch.reshape(8, 24)
    with torch.no_grad():
        ppo.compute_values(cfg, critic, batch)
        GAE(gamma=0.99, lmbda=0.95, value_network=None, average_gae=False)(batch)
    tk = loss.tensor_keys
    keys = [
        *ppo.policy_keys(cfg)[0],
        *ppo.policy_keys(cfg)[1],
        tk.action,
        tk.sample_log_prob,
        tk.advantage,
        tk.value_target,
        tk.value,
        "loc",
        "scale",
    ]
    flat = batch.select(*keys).reshape(-1)
    return cfg, actor, critic, tk, flat, mirrored_twin(flat, actor, critic, *ppo.policy_keys(cfg), tk)


def test_inputs_are_mirrored_and_targets_copied(setup):
    _cfg, _actor, _critic, tk, flat, twin = setup
    torch.testing.assert_close(twin.get("policy"), mirror_policy_obs(flat.get("policy")), rtol=0, atol=0)
    torch.testing.assert_close(twin.get("policy_history"), mirror_policy_history(flat.get("policy_history")), rtol=0, atol=0)
    torch.testing.assert_close(twin.get("critic"), mirror_critic_obs(flat.get("critic")), rtol=0, atol=0)
    torch.testing.assert_close(twin.get(tk.action), mirror_action(flat.get(tk.action)), rtol=0, atol=0)
    torch.testing.assert_close(twin.get(tk.advantage), flat.get(tk.advantage), rtol=0, atol=0)
    torch.testing.assert_close(twin.get(tk.value_target), flat.get(tk.value_target), rtol=0, atol=0)
    # mirroring twice gives the collected inputs back
    torch.testing.assert_close(mirror_policy_obs(twin.get("policy")), flat.get("policy"), rtol=0, atol=0)


def test_old_quantities_are_the_collecting_networks_at_the_mirrored_inputs(setup):
    _cfg, actor, critic, tk, flat, twin = setup
    with torch.no_grad():
        loc, scale = actor(twin.get("policy"), twin.get("policy_history"))
        value = critic(twin.get("critic"), twin.get("critic_history"))
        logp = Independent(Normal(loc, scale), 1).log_prob(twin.get(tk.action))
    # the ratio at the first mini-batch is exactly 1 and the KL exactly 0 on the twins, as on collected samples
    torch.testing.assert_close(twin.get(tk.sample_log_prob), logp.reshape(twin.get(tk.sample_log_prob).shape))
    assert float(ppo_update.gaussian_kl(twin.get("loc"), twin.get("scale"), loc, scale)) == pytest.approx(0.0, abs=1e-7)
    torch.testing.assert_close(twin.get(tk.value), value.reshape(twin.get(tk.value).shape))
    # ... and they are recomputed, not copied: the policy is not mirror-symmetric
    assert not torch.allclose(twin.get(tk.sample_log_prob), flat.get(tk.sample_log_prob))
    # the collected samples' stored log-probs are the same function at the collected inputs (consistency of keys)
    with torch.no_grad():
        loc0, scale0 = actor(flat.get("policy"), flat.get("policy_history"))
        logp0 = Independent(Normal(loc0, scale0), 1).log_prob(flat.get(tk.action))
    torch.testing.assert_close(
        flat.get(tk.sample_log_prob), logp0.reshape(flat.get(tk.sample_log_prob).shape), atol=1e-5, rtol=1e-5
    )


def test_training_with_mirror_runs(setup, tmp_path):
    cfg = dataclasses.replace(setup[0], log_dir=str(tmp_path / "m"), ppo=dataclasses.replace(setup[0].ppo, mirror=True))
    row = ppo.train(cfg, max_iterations=1, progress=False)
    assert row["iteration"] == 1 and row["env_steps"] == 8 * 24
