"""The training environments a :class:`~teleopit_agents.config.TrainCfg` asks for.

:func:`make_vector_env` is the Gymnasium vector env (also what the Stable-Baselines3 baseline wraps);
:func:`make_env` is the same env as a TorchRL env (what PPO collects from, locally or on each Ray worker).
"""

from __future__ import annotations

import gymnasium as gym

import teleopit_envs  # noqa: F401 - registers the Teleopit/* Gymnasium ids
from teleopit_agents.config import TrainCfg
from teleopit_agents.torchrl_env import BatchedTrackingEnv


def make_vector_env(cfg: TrainCfg, num_envs: int | None = None):
    """``cfg.env_id`` as one batched Gymnasium vector env of ``num_envs`` (default ``cfg.num_envs``) envs."""
    overrides = dict(cfg.env_overrides)
    if cfg.reward_clip_min is not None:
        overrides.setdefault("rewards__clip_min", cfg.reward_clip_min)
    return gym.make_vec(
        cfg.env_id,
        num_envs=num_envs or cfg.num_envs,
        vectorization_mode="vector_entry_point",
        motions=cfg.motions,
        split=cfg.split,
        nthread=cfg.env_threads,
        **overrides,
    )


def make_env(cfg: TrainCfg) -> BatchedTrackingEnv:
    """:func:`make_vector_env` as a TorchRL env on ``cfg.device``."""
    return BatchedTrackingEnv(make_vector_env(cfg), device=cfg.device)
