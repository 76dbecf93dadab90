"""Entry points of the registered ids: the base env (or vector env) with the paper's wrappers applied."""

from __future__ import annotations

from typing import Any

from teleopit_envs.tracking.adaptive import VectorAdaptiveStart
from teleopit_envs.tracking.config import G1TrackCfg
from teleopit_envs.tracking.env import G1TrackEnv, resolve_cfg
from teleopit_envs.tracking.vector_env import G1TrackVectorEnv, VectorHistoryObservation, VectorRewindReset
from teleopit_envs.tracking.wrappers import HistoryObservation, RewindReset


def make_g1track(history: bool = True, rewind: bool = True, cfg: G1TrackCfg | None = None, **kwargs: Any):
    """``G1TrackEnv`` + ``RewindReset`` (+ ``HistoryObservation``); ``rewind=False`` means keep probability 0."""
    cfg = resolve_cfg(cfg, {k: kwargs.pop(k) for k in list(kwargs) if k not in ("motions", "split", "render_mode")})
    if not rewind:
        cfg = cfg.replace(rewind_keep_prob=0.0)
    env = G1TrackEnv(cfg=cfg, **kwargs)
    env = RewindReset(env, cfg.rewind_keep_prob, cfg.rewind_s)
    if history:
        env = HistoryObservation(env, cfg.history_length)
    return env


def make_g1track_vector(
    num_envs: int = 1, history: bool = True, rewind: bool = True, cfg: G1TrackCfg | None = None, **kwargs: Any
):
    """The batched env with the same wrappers in their vector form (plus adaptive start sampling if enabled)."""
    cfg = resolve_cfg(cfg, {k: kwargs.pop(k) for k in list(kwargs) if k not in ("motions", "split", "render_mode")})
    if not rewind:
        cfg = cfg.replace(rewind_keep_prob=0.0)
    env = G1TrackVectorEnv(num_envs, cfg=cfg, **kwargs)
    if cfg.adaptive.enabled:  # below the rewind: it fills the starts that rewind leaves open
        env = VectorAdaptiveStart(env, env.core.library.durations, cfg.adaptive)
    env = VectorRewindReset(env, cfg.rewind_keep_prob, cfg.rewind_s)
    if history:
        env = VectorHistoryObservation(env, cfg.history_length)
    return env
