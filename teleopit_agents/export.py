"""``teleopit export CKPT --out policy.pt``: the deterministic tracking policy, normalisers baked in.

Every exported tracking policy has one signature: ``(obs (B, 167), obs_history (B, 10, 167)) -> (B, 29)``
(the Gaussian mean; a NoHistory policy ignores ``obs_history``). Formats: TorchScript ``.pt`` (for C++ and
the runtime), ``torch.export`` ``.pt2`` (TorchScript is deprecated in torch 2.13), and ONNX (opset 18,
inputs ``obs``, ``obs_history``, output ``actions``) when ``onnx`` is installed.

The ``.json`` beside them holds the training metadata and the policy contract (``contract``:
:class:`teleopit_envs.tracking.contract.PolicyContract`, the paper's for every policy trained here); the
TorchScript file carries the same JSON as its ``meta.json`` extra file.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from torch import nn

from teleopit_agents.checkpoint import cfg_from_dict
from teleopit_agents.models import GaussianActor
from teleopit_agents.ppo import make_models
from teleopit_agents.safe_load import load_checkpoint  # weights-only: a checkpoint cannot run code
from teleopit_envs.extras import MissingExtraError, require
from teleopit_envs.robots.g1_model import xml_sha256
from teleopit_envs.tracking.contract import paper_contract
from teleopit_envs.tracking.observations import POLICY_DIM

HISTORY = 10


class DeterministicPolicy(nn.Module):
    """The actor's mean action; normalisers are buffers inside the module."""

    def __init__(self, actor: GaussianActor):
        super().__init__()
        self.body = actor.body
        self.use_history = actor.body.use_history

    def forward(self, obs: torch.Tensor, obs_history: torch.Tensor) -> torch.Tensor:
        if self.use_history:
            return self.body(obs, obs_history)
        return self.body(obs, None) + 0.0 * obs_history.sum(dim=(1, 2), keepdim=False).unsqueeze(-1)


def actor_from_checkpoint(path: str | Path) -> tuple[GaussianActor, dict]:
    ck = load_checkpoint(Path(path))
    cfg = cfg_from_dict(ck["cfg"])
    actor, _ = make_models(cfg)
    actor.load_state_dict(ck["actor"])
    actor.eval()
    meta = {
        "env_id": cfg.env_id,
        "g1_xml_sha256": ck.get("g1_xml_sha256") or xml_sha256(),
        "preset": cfg.preset,
        "env_steps": ck["env_steps"],
        "iteration": ck["iteration"],
        "train_wall_s": ck.get("wall_s"),
        "train_cores": cfg.env_threads,
        "num_envs": cfg.num_envs,
        "use_history": cfg.use_history,
        "signature": "(obs (B,167), obs_history (B,10,167)) -> actions (B,29)",
    }
    meta["contract"] = export_contract(meta["g1_xml_sha256"]).to_dict()
    return actor, meta


def export_contract(g1_xml_sha256: str, name: str = "g1track"):
    """The contract written beside every export: the paper's (what ``Teleopit/G1Track-v0`` trains under),
    with the hash of the ``g1_mjlab.xml`` the checkpoint was trained on."""
    return paper_contract(xml_sha256=g1_xml_sha256, history_length=HISTORY, name=name)


def example_inputs(batch: int = 2) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return torch.randn(batch, POLICY_DIM, generator=g), torch.randn(batch, HISTORY, POLICY_DIM, generator=g)


def export(
    ckpt: str | Path, out: str | Path, formats: tuple[str, ...] = ("torchscript", "torch_export", "onnx")
) -> dict[str, Path]:
    """Write the requested formats next to ``out`` (``.pt``, ``.pt2``, ``.onnx``) plus ``.json`` metadata."""
    actor, meta = actor_from_checkpoint(ckpt)
    out = Path(out)
    meta["contract"] = export_contract(meta["g1_xml_sha256"], out.stem).to_dict()
    module = DeterministicPolicy(actor).eval()
    out.parent.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    inputs = example_inputs()
    if "torchscript" in formats:
        scripted = torch.jit.trace(module, inputs)
        path = out.with_suffix(".pt")
        torch.jit.save(scripted, str(path), _extra_files={"meta.json": json.dumps(meta)})
        written["torchscript"] = path
    if "torch_export" in formats:
        batch = torch.export.Dim("batch", min=1, max=65536)
        ep = torch.export.export(module, inputs, dynamic_shapes={"obs": {0: batch}, "obs_history": {0: batch}})
        path = out.with_suffix(".pt2")
        torch.export.save(ep, str(path))
        written["torch_export"] = path
    if "onnx" in formats:
        try:
            require("onnx", "export", "the ONNX export")
            require("onnxscript", "export", "the ONNX export")  # torch's ONNX exporter needs it
        except MissingExtraError as exc:
            print(f"{exc}: skipping the ONNX export")
        else:
            path = out.with_suffix(".onnx")
            torch.onnx.export(
                module,
                inputs,
                str(path),
                input_names=["obs", "obs_history"],
                output_names=["actions"],
                opset_version=18,
                dynamic_axes={"obs": {0: "batch"}, "obs_history": {0: "batch"}, "actions": {0: "batch"}},
            )
            written["onnx"] = path
    meta_path = out.with_suffix(".json")
    meta_path.write_text(json.dumps(meta, indent=2))
    written["meta"] = meta_path
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="teleopit export", description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--out", type=Path, required=True, help="output path; suffixes .pt/.pt2/.onnx are added per format")
    parser.add_argument(
        "--formats", nargs="+", default=["torchscript", "torch_export", "onnx"], choices=["torchscript", "torch_export", "onnx"]
    )
    args = parser.parse_args(argv)
    for fmt, path in export(args.checkpoint, args.out, tuple(args.formats)).items():
        print(f"{fmt}: {path}")
    return 0
