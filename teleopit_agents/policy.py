"""Load a tracking policy with its contract and run it on numpy observations.

Used by the benchmarks and the teleop runtime.

* :class:`TrackingPolicy`: our exports, TorchScript ``.pt`` and ``torch.export`` ``.pt2``; ``.contract`` is
  the ``contract`` key of the ``.json`` beside it, else the paper's contract (exports older than contracts).
* :class:`OnnxTwist2Policy`: TWIST2's released ONNX (one input ``(B, 1432)``), ``.contract`` the built-in
  TWIST2 contract (:mod:`teleopit_envs.tracking.twist2`).
* :func:`load_policy`: either, from a path or the name ``twist2`` (``twist2-xml``: the same network with the
  contract of TWIST2's own MuJoCo model).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from teleopit_agents.errors import TeleopitAgentsError
from teleopit_agents.safe_load import load_exported_program
from teleopit_envs.extras import require
from teleopit_envs.paths import require_data
from teleopit_envs.robots.g1_model import check_xml_matches_trained
from teleopit_envs.tracking import twist2
from teleopit_envs.tracking.contract import contract_from_export_meta


class PolicyFileError(TeleopitAgentsError, ValueError):
    """A policy file that cannot be read (corrupt, truncated, not the format its suffix says); names the file."""


class TrackingPolicy:
    """``policy(obs (B,167), obs_history (B,10,167)) -> actions (B,29)``, deterministic, numpy in and out."""

    def __init__(self, module, meta: dict | None = None, path: str = ""):
        self.module = module
        self.meta = meta or {}
        self.path = path
        self.use_history = bool(self.meta.get("use_history", True))
        self.contract = contract_from_export_meta(self.meta, path)

    @staticmethod
    def load(path: str | Path) -> TrackingPolicy:
        """Read an export (``.pt`` TorchScript, ``.pt2`` torch.export, a TWIST2 ``.onnx``).

        Raises:
            FileNotFoundError: no such file.
            PolicyFileError: (a ``ValueError``) a corrupt file or sidecar JSON, an unsupported suffix.
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such policy file")
        meta: dict = {}
        side = path.with_suffix(".json")
        if side.exists():
            try:
                meta = json.loads(side.read_text())
            except (ValueError, UnicodeDecodeError) as exc:
                raise PolicyFileError(f"{side} (the metadata of {path}): not JSON ({exc})") from None
        if path.suffix == ".pt2":
            module = load_exported_program(path).module()  # checked, weights-only: no code from the file
        elif path.suffix == ".onnx":
            return load_policy(path)
        elif path.suffix == ".pt":
            extra = {"meta.json": ""}
            try:
                module = torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
                if extra["meta.json"]:
                    meta = {**json.loads(extra["meta.json"]), **meta}
            except (RuntimeError, ValueError) as exc:  # not a TorchScript zip, a damaged one, bad meta.json
                raise PolicyFileError(f"{path}: not a readable TorchScript policy ({str(exc).splitlines()[0]})") from None
        else:
            raise PolicyFileError(f"{path}: unsupported policy format {path.suffix!r} (use .pt or .pt2)")
        if meta.get("g1_xml_sha256"):
            try:
                check_xml_matches_trained(meta["g1_xml_sha256"])
            except FileNotFoundError:
                pass  # no model here: nothing to compare
        return TrackingPolicy(module, meta, str(path))

    @torch.no_grad()
    def __call__(self, obs: np.ndarray, obs_history: np.ndarray | None = None) -> np.ndarray:
        obs_t = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        squeeze = obs_t.ndim == 1
        if squeeze:
            obs_t = obs_t[None]
        if obs_history is None:
            hist_t = obs_t[:, None].expand(-1, 10, -1).contiguous()
        else:
            hist_t = torch.as_tensor(np.asarray(obs_history, dtype=np.float32))
            if squeeze:
                hist_t = hist_t[None]
        out = self.module(obs_t, hist_t).numpy()
        return out[0] if squeeze else out

    def act_from_env_obs(self, obs: dict) -> np.ndarray:
        """Actions from an env observation dict (``policy`` and, if present, ``policy_history``)."""
        return self(obs["policy"], obs.get("policy_history"))


# ----------------------------------------------------------------------------- external trackers
TWIST2_NAMES = {"twist2": "g1_mjlab", "twist2-xml": "twist2_g1_sim2sim_29dof"}


class OnnxTwist2Policy:
    """TWIST2's released tracker: ``policy(obs (B, 1432)) -> raw actions (B, 29)`` through onnxruntime.

    The normaliser is inside the graph (feed raw observations); the output is the deterministic mean,
    before TWIST2's clip (the contract's ``actuation.action_clip``).
    """

    def __init__(self, path: str | Path, contract, threads: int = 1):
        ort = require("onnxruntime", "export", "running an ONNX policy")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = max(1, int(threads))
        opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
        inputs = self.session.get_inputs()
        if len(inputs) != 1 or inputs[0].shape[-1] != contract.obs_dim:
            shapes = [(i.name, i.shape) for i in inputs]
            raise ValueError(
                f"{path}: inputs {shapes} do not match the {contract.name} contract (one input of width {contract.obs_dim})"
            )
        self.input_name = inputs[0].name
        self.path = str(path)
        self.contract = contract
        self.meta = {"source": "TWIST2 (amazon-far/TWIST2 d5c7108, MIT)", "onnx": str(path)}

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        squeeze = obs.ndim == 1
        out = self.session.run(None, {self.input_name: obs[None] if squeeze else obs})[0].astype(np.float64)
        return out[0] if squeeze else out


def is_twist2_name(spec: str | Path) -> bool:
    return str(spec) in TWIST2_NAMES


def load_policy(spec: str | Path, threads: int = 1):
    """A tracking policy from a path (``.pt``, ``.pt2``, a TWIST2 ``.onnx``) or a built-in name (``twist2``, ``twist2-xml``).

    Raises:
        FileNotFoundError: no such file (or the TWIST2 ONNX is not under the data root).
        ValueError: an ONNX file that is no TWIST2 tracker, or an unknown suffix.
    """
    name = str(spec)
    if name in TWIST2_NAMES:
        contract = twist2.contract_g1_mjlab() if TWIST2_NAMES[name] == "g1_mjlab" else twist2.contract_twist2_xml()
        return OnnxTwist2Policy(require_data(twist2.ONNX_FILE), contract, threads)
    path = Path(spec)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such policy file (built-in names: {', '.join(TWIST2_NAMES)})")
    if path.suffix == ".onnx":
        ort = require("onnxruntime", "export", "running an ONNX policy")
        try:
            inputs = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).get_inputs()
        except Exception as exc:  # noqa: BLE001 - onnxruntime's own error types (InvalidProtobuf, ...)
            raise PolicyFileError(f"{path}: not a readable ONNX model ({str(exc).splitlines()[0]})") from None
        if len(inputs) == 1 and inputs[0].shape[-1] == twist2.OBS_DIM:
            return OnnxTwist2Policy(path, twist2.contract_g1_mjlab(), threads)
        raise ValueError(
            f"{path}: an ONNX with inputs {[(i.name, i.shape) for i in inputs]}; only TWIST2 trackers "
            f"(one input of width {twist2.OBS_DIM}) run from ONNX here; load our exports as .pt / .pt2"
        )
    return TrackingPolicy.load(path)
