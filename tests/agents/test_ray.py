"""The Ray scale-out collector: argument checks (fast) and two iterations on a local loopback Ray (slow)."""

from __future__ import annotations

import dataclasses
import inspect
import os
import sys

import pytest
import torch

from teleopit_agents import ppo
from teleopit_agents.config import TrainCfg
from teleopit_agents.ray_collect import RAY_MISSING, make_ray_collector

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")


def _cfg(tmp_path, **kw) -> TrainCfg:
    cfg = TrainCfg(
        num_envs=8,
        motions="builtin",
        num_workers=2,
        collector="ray",
        env_threads=1,
        torch_threads=1,
        log_dir=str(tmp_path / "run"),
        checkpoint_every=1,
    )
    return dataclasses.replace(cfg, **kw)


def test_missing_ray_names_the_install(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ImportError, match="pip install 'ray"):
        make_ray_collector(_cfg(tmp_path), None, 8 * 24, 8 * 24)
    assert "ray" in RAY_MISSING


def test_workers_must_divide_envs(tmp_path):
    pytest.importorskip("ray")
    with pytest.raises(ValueError, match="divisible by num_workers"):
        make_ray_collector(_cfg(tmp_path, num_envs=9), None, 9 * 24, 9 * 24)
    with pytest.raises(ValueError, match="frames_per_batch"):
        make_ray_collector(_cfg(tmp_path), None, 100, 100)


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_two_iterations_on_local_ray(local_ray, tmp_path):
    cfg = _cfg(tmp_path)
    actor, critic = ppo.make_models(cfg)
    policy, _ = ppo.wrap_models(cfg, actor, critic)
    frames = cfg.num_envs * cfg.ppo.steps_per_env
    collector = make_ray_collector(cfg, policy, frames, 2 * frames)
    batches = []
    try:
        for batch in collector:
            assert batch.shape == (cfg.num_envs, cfg.ppo.steps_per_env)
            batches.append(batch)
            # an "update": change parameters and normaliser buffers, then push them to the workers
            with torch.no_grad():
                actor.log_std.fill_(-3.0)
                actor.body.obs_norm.mean.fill_(0.25)
            collector.update_policy_weights_()
    finally:
        collector.shutdown()
    assert len(batches) == 2
    # the two workers ran different env streams
    first = batches[0].get("policy")[:, 0]
    assert not torch.equal(first[:4], first[4:])
    # the second batch was collected with the pushed weights, buffers (running normalisers) included
    last = batches[1]
    with torch.no_grad():
        loc, scale = actor(last.get("policy"), last.get("policy_history"))
    torch.testing.assert_close(last.get("scale"), scale)
    torch.testing.assert_close(last.get("loc"), loc, atol=1e-5, rtol=0)
    assert local_ray.is_initialized()  # a runtime the caller started is left running


@pytest.mark.slow
def test_ppo_train_with_ray_collector(local_ray, tmp_path):
    if "ray_collect" not in inspect.getsource(ppo.train):
        pytest.skip("ppo.train does not call teleopit_agents.ray_collect.make_ray_collector yet")
    row = ppo.train(_cfg(tmp_path), max_iterations=2, progress=False)
    assert row["iteration"] == 2 and row["env_steps"] == 2 * 8 * 24
