"""What a resumed training run may change, and the log of what it did change.

A campaign resumes from its newest checkpoint, possibly on another machine, with other data or another
learning-rate schedule. Three things are locked, because the saved weights mean nothing under another
value: the **network** (``TrainCfg.network`` and the env id, which picks the history encoder), the
**observation layout** (the policy / critic widths and the history length the weights read), and the
**robot model** (SHA-256 of the G1 XML the policy was trained on). Everything else may change; each
change is appended to ``<log_dir>/resume_log.csv`` with the env-step and iteration at which it took effect.
"""

from __future__ import annotations

import csv
import dataclasses
import time
from pathlib import Path
from typing import Any

from teleopit_agents.config import TrainCfg
from teleopit_agents.errors import TeleopitAgentsError
from teleopit_envs.tracking.config import G1TrackCfg
from teleopit_envs.tracking.observations import CRITIC_DIM, POLICY_DIM

LOCKED_FIELDS = ("network", "env_id")
RESUME_LOG = "resume_log.csv"
IGNORED_FIELDS = ("log_dir",)  # where the run writes, not how it learns


class ResumeRefused(TeleopitAgentsError, ValueError):
    """A resume would load weights into a different network, observation layout or robot."""


def observation_layout(env_id: str) -> dict[str, int]:
    """The widths the networks read: policy, critic, history frames (0 without a history encoder)."""
    return {"policy": POLICY_DIM, "critic": CRITIC_DIM, "history": 0 if "NoHistory" in env_id else G1TrackCfg().history_length}


def _flat(d: dict, prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = tuple(v) if isinstance(v, list) else v
    return out


def config_changes(saved: dict, cfg: TrainCfg) -> list[tuple[str, Any, Any]]:
    """``(field, saved value, new value)`` for every field the resumed run changes (dotted names).

    A field the saved configuration lacks (a checkpoint older than the field) takes its default, as
    ``cfg_from_dict`` does when it rebuilds that configuration.
    """
    new = _flat(dataclasses.asdict(cfg))
    old = {**_flat(dataclasses.asdict(TrainCfg())), **_flat(saved)}
    norm = lambda v: tuple(tuple(x) if isinstance(x, list) else x for x in v) if isinstance(v, tuple) else v
    return [(k, old.get(k), new[k]) for k in sorted(new) if k not in IGNORED_FIELDS and norm(old.get(k)) != norm(new[k])]


def check_resume(
    checkpoint: dict,
    cfg: TrainCfg,
    xml_sha256: str | None,
    path: str = "checkpoint",
    critic_fields: tuple[str, ...] = (),
) -> list[tuple[str, Any, Any]]:
    """Raise :class:`ResumeRefused` on a locked change; return the other changes.

    Args:
        checkpoint: what ``torch.load`` gave for the checkpoint.
        cfg: the configuration the resumed run will use.
        xml_sha256: the G1 XML's hash on this machine (None: the model is not reachable, nothing to compare).
        critic_fields: network fields that may change because the critic is replaced
            (:data:`teleopit_agents.critic_swap.CRITIC_FIELDS` with ``--new-critic``; none otherwise).
    """
    changes = config_changes(checkpoint["cfg"], cfg)
    for name, before, after in changes:
        if name.split(".")[0] in LOCKED_FIELDS and name not in critic_fields:
            hint = " (a critic field changes only with --new-critic)" if name.startswith("network.critic") else ""
            raise ResumeRefused(
                f"{path}: cannot resume with {name} = {after!r}: the checkpoint's weights were trained "
                f"with {name} = {before!r} (network and env id are fixed for a run; start a new run instead){hint}"
            )
    saved_layout = checkpoint.get("obs_layout", observation_layout(checkpoint["cfg"]["env_id"]))
    layout = observation_layout(cfg.env_id)
    if saved_layout != layout:
        raise ResumeRefused(f"{path}: observation layout {layout} differs from the checkpoint's {saved_layout}")
    saved_sha = checkpoint.get("g1_xml_sha256")
    if saved_sha and xml_sha256 and saved_sha != xml_sha256:
        raise ResumeRefused(
            f"{path}: robot model g1_mjlab.xml SHA-256 {xml_sha256[:12]}... differs from the one this "
            f"checkpoint was trained on ({saved_sha[:12]}...)"
        )
    return changes


def log_changes(log_dir: Path, changes: list[tuple[str, Any, Any]], env_steps: int, iteration: int, source: str) -> None:
    """Append the changes (one row each, or one 'resumed' row when nothing changed) to ``resume_log.csv``."""
    path = Path(log_dir) / RESUME_LOG
    new_file = not path.exists()
    with open(path, "a", newline="") as f:
        w = csv.writer(f)
        if new_file:
            w.writerow(["utc", "env_steps", "iteration", "field", "before", "after", "checkpoint"])
        stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        for name, before, after in changes or [("(resumed)", "", "")]:
            w.writerow([stamp, env_steps, iteration, name, before, after, source])
