"""Export round trip: every format equals the checkpoint's deterministic action (atol 1e-6)."""

import dataclasses

import numpy as np
import torch

from teleopit_agents import ppo
from teleopit_agents.config import NetworkCfg, preset
from teleopit_agents.export import DeterministicPolicy, example_inputs, export
from teleopit_agents.policy import TrackingPolicy


def _checkpoint(tmp_path, env_id="Teleopit/G1Track-v0"):
    cfg = dataclasses.replace(preset("cpu"), env_id=env_id, network=NetworkCfg((32, 32), (32, 32), (8, 8, 4)))
    actor, critic = ppo.make_models(cfg)
    with torch.no_grad():  # non-trivial normalisers
        actor.body.update_normalizers(torch.randn(50, 167) * 3 + 1, torch.randn(50, 10, 167) * 2)
    opt = torch.optim.Adam(actor.parameters())
    path = tmp_path / "ck.pt"
    ppo.save_checkpoint(path, cfg, actor, critic, opt, step=123, iteration=1, lr=1e-3)
    return path, actor


def test_export_round_trip(tmp_path):
    path, actor = _checkpoint(tmp_path)
    written = export(path, tmp_path / "policy", formats=("torchscript", "torch_export"))
    obs, hist = example_inputs(5)
    expected = DeterministicPolicy(actor)(obs, hist)
    for fmt in ("torchscript", "torch_export"):
        pol = TrackingPolicy.load(written[fmt])
        got = torch.as_tensor(pol(obs.numpy(), hist.numpy()))
        torch.testing.assert_close(got, expected, atol=1e-6, rtol=0)
        assert pol.meta["env_steps"] == 123
    one = TrackingPolicy.load(written["torchscript"])(obs[0].numpy(), hist[0].numpy())
    assert one.shape == (29,)


def test_nohistory_policy_ignores_history(tmp_path):
    path, _actor = _checkpoint(tmp_path, "Teleopit/G1Track-NoHistory-v0")
    written = export(path, tmp_path / "p", formats=("torchscript",))
    pol = TrackingPolicy.load(written["torchscript"])
    obs, hist = example_inputs(3)
    a = pol(obs.numpy(), hist.numpy())
    b = pol(obs.numpy(), np.zeros_like(hist.numpy()))
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_onnx_export_matches(tmp_path):
    import pytest

    pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    path, actor = _checkpoint(tmp_path)
    written = export(path, tmp_path / "policy", formats=("onnx",))
    sess = ort.InferenceSession(str(written["onnx"]))
    assert [i.name for i in sess.get_inputs()] == ["obs", "obs_history"] and sess.get_outputs()[0].name == "actions"
    obs, hist = example_inputs(4)
    got = sess.run(["actions"], {"obs": obs.numpy(), "obs_history": hist.numpy()})[0]
    torch.testing.assert_close(torch.as_tensor(got), DeterministicPolicy(actor)(obs, hist), atol=1e-5, rtol=0)


def test_export_writes_the_contract_and_it_loads_back(tmp_path):
    import json

    from teleopit_envs.tracking.contract import PolicyContract, paper_contract

    path, _actor = _checkpoint(tmp_path)
    written = export(path, tmp_path / "mypolicy", formats=("torchscript", "torch_export"))
    meta = json.loads(written["meta"].read_text())
    contract = PolicyContract.from_dict(meta["contract"])
    assert contract == paper_contract(xml_sha256=meta["g1_xml_sha256"], name="mypolicy")
    for fmt in ("torchscript", "torch_export"):
        assert TrackingPolicy.load(written[fmt]).contract == contract


def test_shipped_exports_without_a_contract_still_load():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "assets" / "policies"
    for name in ("g1track", "g1track_teleop"):
        for suffix in (".pt", ".pt2"):
            pol = TrackingPolicy.load(root / f"{name}{suffix}")
            assert pol.contract.observation == "teleopit_g1track" and pol.contract.history_length == 10
            assert pol(np.zeros((1, 167), np.float32), np.zeros((1, 10, 167), np.float32)).shape == (1, 29)
