"""Training checkpoints: what ``checkpoint.pt`` holds, and putting a run back where it stopped.

Keys (unchanged since the first campaign; :func:`load_checkpoint` of an old file must keep working):
``cfg`` (the :class:`~teleopit_agents.config.TrainCfg` as a dict), ``actor``, ``critic``, ``optim`` (state
dicts; ``optim`` is ``None`` in a slim shipped checkpoint), ``env_steps``, ``iteration``, ``lr``, ``wall_s``
(training seconds so far), ``rng`` (``torch``, ``numpy`` and, when the env has per-env generators, ``env``),
``g1_xml_sha256`` (the robot model trained on, ``None`` where it was not reachable) and ``obs_layout``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from teleopit_agents.config import NetworkCfg, PPOCfg, TrainCfg
from teleopit_agents.resume import observation_layout
from teleopit_agents.safe_load import load_checkpoint as _load_weights_only
from teleopit_envs.robots.g1_model import xml_sha256


def g1_xml_sha256() -> str | None:
    """SHA-256 of the G1 model file here, or ``None`` where it cannot be reached (nothing to record)."""
    try:
        return xml_sha256()
    except Exception:  # noqa: BLE001 - any failure to reach the model file (missing, download refused): nothing to record
        return None


def env_core(env):
    """The batched core of a :func:`~teleopit_agents.env_factory.make_env` env (its per-env generators
    ``rngs``), or ``None``."""
    return getattr(env.vec.unwrapped, "core", None) if env is not None else None


def save_checkpoint(
    path: Path, cfg: TrainCfg, actor, critic, optim, step: int, iteration: int, lr: float, env=None, wall_s: float = 0.0
) -> None:
    """Write ``path`` atomically (a ``.tmp`` beside it, then a rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {
        "cfg": dataclasses.asdict(cfg),
        "actor": actor.state_dict(),
        "critic": critic.state_dict(),
        "optim": optim.state_dict(),
        "env_steps": step,
        "iteration": iteration,
        "lr": lr,
        "wall_s": wall_s,
        "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state()},
        "g1_xml_sha256": g1_xml_sha256(),
        "obs_layout": observation_layout(cfg.env_id),
    }
    core = env_core(env)
    if core is not None:
        state["rng"]["env"] = [r.bit_generator.state for r in core.rngs]
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    tmp.replace(path)


def load_checkpoint(path: Path) -> dict:
    """A training checkpoint, weights-only: a file that holds any other pickled object is refused, naming it."""
    return _load_weights_only(path)


def restore_checkpoint(ck: dict, actor, critic, optim, env) -> tuple[float, int, int, float]:
    """Load ``ck``'s weights, optimiser and random states into a fresh run.

    Returns:
        ``(lr, env_steps, iteration, wall_s)`` to continue from.
    """
    actor.load_state_dict(ck["actor"])
    critic.load_state_dict(ck["critic"])
    if ck.get("optim") is not None:  # a slim checkpoint (shipped in assets/) has no optimiser state
        optim.load_state_dict(ck["optim"])
    restore_rng(ck, env)
    return ck["lr"], ck["env_steps"], ck["iteration"], ck.get("wall_s", 0.0)


def restore_rng(ck: dict, env) -> None:
    """Put torch's, numpy's and the env's per-env generators back to ``ck``'s states."""
    torch.set_rng_state(ck["rng"]["torch"])
    np.random.set_state(ck["rng"]["numpy"])
    core = env_core(env)
    for r, s in zip(core.rngs if core is not None else [], ck["rng"].get("env", [])):
        r.bit_generator.state = s


def cfg_from_dict(d: dict) -> TrainCfg:
    """The :class:`TrainCfg` a checkpoint's ``cfg`` entry describes (lists back to tuples)."""
    d = dict(d)
    d["network"] = NetworkCfg(**{k: tuple(v) if isinstance(v, list) else v for k, v in d["network"].items()})
    d["ppo"] = PPOCfg(**d["ppo"])
    d["env_overrides"] = tuple(tuple(x) for x in d.get("env_overrides", ()))
    return TrainCfg(**d)
