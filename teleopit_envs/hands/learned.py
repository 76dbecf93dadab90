"""A learned hand retargeter: one MLP call from the env's keypoint observation to the env's action.

``a = tanh(MLP((x - μ) / σ))`` with ``x`` the flattened ``keypoints`` observation of
``Teleopit/HandRetarget-v0`` (:func:`~teleopit_envs.hands.env.observe_keypoints`, 63 values) and
``a`` its action (independent joints normalised over the limits); ``q = q_lo + (a + 1)/2 (q_hi - q_lo)``.
No optimiser, no state: the output depends on the current frame only. Trained by
:mod:`teleopit_envs.hands.learned_train`.

Export: ``<stem>.pt`` (the state dict, ``torch.load(weights_only=True)``) + ``<stem>.json`` (hand,
layer sizes, joint names and limits, provenance). A left hand with no weights of its own uses its
right twin's with the input mirrored (``z -> -z`` in the wrist frame): the mirrored model's joint
angles for mirror-image keypoints equal the right model's (:mod:`teleopit_envs.hands.mirror`).
"""

from __future__ import annotations

import json
import time
from itertools import pairwise
from pathlib import Path

import numpy as np
import torch
from torch import nn

from teleopit_envs.hands.env import observe_keypoints
from teleopit_envs.hands.kinematics import HandKinematics
from teleopit_envs.hands.model import HandModel
from teleopit_envs.hands.retargeter import RetargetResult

POLICY_DIR = Path(__file__).resolve().parents[2] / "assets" / "policies"
IN_DIM = 63


class HandPolicyMLP(nn.Module):
    """``tanh(MLP((x - mean) / std))``; ``mean`` / ``std`` are buffers saved with the weights."""

    def __init__(self, out_dim: int, hidden: tuple[int, ...] = (128, 128)) -> None:
        super().__init__()
        self.hidden = tuple(hidden)
        dims = (IN_DIM, *self.hidden)
        layers = [m for a, b in pairwise(dims) for m in (nn.Linear(a, b), nn.ELU())]
        self.net = nn.Sequential(*layers, nn.Linear(dims[-1], out_dim))
        self.register_buffer("mean", torch.zeros(IN_DIM))
        self.register_buffer("std", torch.ones(IN_DIM))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x``: ``(B, 63)`` flattened observations -> ``(B, out_dim)`` actions in ``[-1, 1]``."""
        return torch.tanh(self.net((x - self.mean) / self.std))


def policy_paths(hand: str, directory: Path | None = None) -> tuple[Path, Path]:
    """``(weights .pt, metadata .json)`` of a hand's learned policy."""
    stem = Path(directory or POLICY_DIR) / f"hand_learned_{hand}"
    return stem.with_suffix(".pt"), stem.with_suffix(".json")


def save_policy(net: HandPolicyMLP, meta: dict, hand: str, directory: Path | None = None) -> tuple[Path, Path]:
    """Write the state dict and the metadata (``meta`` plus hand and layer sizes)."""
    pt, js = policy_paths(hand, directory)
    pt.parent.mkdir(parents=True, exist_ok=True)
    torch.save({k: v.detach().cpu().float() for k, v in net.state_dict().items()}, pt)
    js.write_text(json.dumps({**meta, "hand": hand, "hidden": list(net.hidden)}, indent=2) + "\n")
    return pt, js


def load_policy(hand: str, directory: Path | None = None) -> tuple[HandPolicyMLP, dict]:
    """The exported network (eval mode) and its metadata.

    Raises:
        FileNotFoundError: no policy for this hand (names the paths looked for).
    """
    pt, js = policy_paths(hand, directory)
    if not (pt.is_file() and js.is_file()):
        raise FileNotFoundError(f"no learned policy for {hand}: {pt} / {js} not found")
    meta = json.loads(js.read_text())
    state = torch.load(pt, map_location="cpu", weights_only=True)
    out_dim = state[f"net.{2 * len(meta['hidden'])}.weight"].shape[0]
    net = HandPolicyMLP(out_dim, tuple(meta["hidden"]))
    net.load_state_dict(state)
    return net.eval(), meta


def _policy_for(hand: HandModel, directory: Path | None) -> tuple[HandPolicyMLP, dict, bool]:
    """The hand's own policy, else (left hand) its right twin's with ``mirrored=True``."""
    try:
        return (*load_policy(hand.name, directory), False)
    except FileNotFoundError:
        if hand.config.side != "left":
            raise
        return (*load_policy(hand.name.removesuffix("_left") + "_right", directory), True)


class LearnedRetargeter:
    """The exported network as a retargeter (same interface as ``SlsqpRetargeter``).

    Raises:
        FileNotFoundError: no policy for the hand (nor, for a left hand, its right twin).
        ValueError: the policy's joints differ from the hand's.
    """

    def __init__(self, hand: HandModel, directory: Path | None = None) -> None:
        self.kin = HandKinematics(hand)
        self.net, self.meta, self.mirrored = _policy_for(hand, directory)
        cpl = self.kin.coupling
        if list(self.meta.get("joints", [])) != list(cpl.names):
            raise ValueError(f"learned policy {self.meta.get('hand')}: joints {self.meta.get('joints')} != {list(cpl.names)}")
        self._lo, self._hi = cpl.lower.astype(np.float64), cpl.upper.astype(np.float64)
        self._flip = np.array([1.0, 1.0, -1.0]) if self.mirrored else np.ones(3)
        torch.set_num_threads(1)

    def reset(self, q0: np.ndarray | None = None) -> None:
        """Stateless: nothing to forget."""

    def action(self, kp_wrist: np.ndarray) -> np.ndarray:
        """The network's action for wrist-frame keypoints (one forward call)."""
        x = torch.from_numpy(observe_keypoints(np.asarray(kp_wrist) * self._flip).reshape(1, IN_DIM))
        with torch.inference_mode():
            return self.net(x)[0].numpy().astype(np.float64)

    def retarget(self, kp_wrist: np.ndarray) -> RetargetResult:
        """``q`` from one frame; ``solve_s`` is the observation + network call + action -> q."""
        t0 = time.perf_counter()
        a = self.action(kp_wrist)
        q = self._lo + 0.5 * (np.clip(a, -1.0, 1.0) + 1.0) * (self._hi - self._lo)
        solve_s = time.perf_counter() - t0
        return RetargetResult(q=q, qbar=self.kin.coupling.expand(q), solve_s=solve_s, nit=0, value=float("nan"))
