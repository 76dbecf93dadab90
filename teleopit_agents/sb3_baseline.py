"""The Stable-Baselines3 PPO baseline on the same batched simulator (``teleopit train --algo sb3-ppo``).

Same env (``make_vector_env(cfg)``, reward clip included), same budget flags (``total_env_steps``, ``num_envs``,
``seed``, ``log_dir``), the same network sizes where SB3 allows, the paper's PPO numbers mapped to SB3:

==========================  ===============================  =====================================
paper / ``ppo.py``           SB3                              note
==========================  ===============================  =====================================
24 steps per env             ``n_steps=24``
epochs, 4 mini-batches       ``n_epochs=epochs``, ``batch_size=num_envs*24/4``  5 in the paper, 3 in ``cpu``
gamma 0.99, lambda 0.95      ``gamma``, ``gae_lambda``
clip 0.2, clipped value      ``clip_range=0.2``, ``clip_range_vf=0.2``   SB3: MSE of the clipped value only
                                                                    (rsl_rl: max of clipped / unclipped)
entropy 0.005, value 1.0     ``ent_coef``, ``vf_coef``
max grad norm 1.0            ``max_grad_norm=1.0``
adv. norm per mini-batch     ``normalize_advantage=True``
lr 5e-4, KL-adaptive         :class:`KLAdaptiveLR` callback   once per iteration from SB3's
                                                                    ``train/approx_kl`` (rsl_rl: every
                                                                    mini-batch); ``target_kl=None``
running obs normalisation    ``VecNormalize(norm_reward=False, clip_obs=10)``  per element of the
                                                                    history (ours: per feature)
==========================  ===============================  =====================================

SB3's ``target_kl`` is *not* the rsl_rl rule: it stops the epoch loop early once the approximate KL of a
mini-batch exceeds 1.5 x target_kl and leaves the learning rate alone; rsl_rl keeps every epoch and changes
the learning rate instead. So ``target_kl`` stays ``None`` and :class:`KLAdaptiveLR` applies the rsl_rl rule
(``adapt_lr`` of ``ppo.py``) between iterations.

The actor and the critic each have their own :class:`TemporalFeatures` (Conv1d x 3 over ``policy_history``,
kernel 3, ELU, global average pooling, concatenated with the current ``policy`` observation) followed by
SB3's MLP (``net_arch`` = the preset's hidden sizes, ELU). SB3 sees ``policy`` + ``policy_history`` only,
so its critic is *not* privileged (ours uses ``critic`` + ``critic_history``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize
from torch import nn

from teleopit_agents.config import TrainCfg
from teleopit_agents.env_factory import make_vector_env
from teleopit_agents.models import HistoryEncoder
from teleopit_agents.ppo_update import adapt_lr
from teleopit_agents.sb3_vecenv import TrackingSB3VecEnv

MODEL_NAME = "sb3_model.zip"
VECNORM_NAME = "sb3_vecnormalize.pkl"


class TemporalFeatures(BaseFeaturesExtractor):
    """``policy`` ++ HistoryEncoder(``policy_history``): the paper's temporal-CNN front end, as an SB3 extractor.

    Inputs arrive already normalised by ``VecNormalize``; without ``policy_history`` in the space (NoHistory)
    the extractor is the identity on ``policy``.
    """

    def __init__(self, observation_space: spaces.Dict, conv_channels: tuple[int, ...] = (64, 32, 16)):
        obs_dim = observation_space["policy"].shape[-1]
        self.use_history = "policy_history" in observation_space.spaces
        latent = conv_channels[-1] if self.use_history else 0
        super().__init__(observation_space, features_dim=obs_dim + latent)
        self.encoder = HistoryEncoder(observation_space["policy_history"].shape[-1], conv_channels) if self.use_history else None

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        x = observations["policy"]
        if self.encoder is None:
            return x
        return torch.cat([x, self.encoder(observations["policy_history"])], dim=-1)


class KLAdaptiveLR(BaseCallback):
    """The rsl_rl adaptive learning rate, applied once per PPO iteration from SB3's ``train/approx_kl``."""

    def __init__(self, cfg: TrainCfg, lr: float | None = None):
        super().__init__()
        self.p = cfg.ppo
        self.lr = cfg.ppo.lr if lr is None else lr

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:  # runs after the previous iteration's train(): its KL is logged
        kl = self.model.logger.name_to_value.get("train/approx_kl")
        if kl is None or not math.isfinite(kl):
            return
        self.lr = adapt_lr(self.lr, float(kl), self.p.desired_kl, self.p.lr_min, self.p.lr_max)
        lr = self.lr
        self.model.lr_schedule = lambda _progress: lr  # SB3 reads it at the start of train()
        self.model.logger.record("train/adaptive_lr", lr)


class TimingStats(BaseCallback):
    """Per-iteration wall time split into collection and update, and the share of episodes ending by timeout."""

    def __init__(self):
        super().__init__()
        self.t_start = self.t_end = 0.0
        self.iterations: list[tuple[float, float]] = []  # (collect_s, update_s)
        self.dones = 0
        self.timeouts = 0

    def _on_rollout_start(self) -> None:
        now = time.perf_counter()
        if self.t_end:
            self.iterations.append((self.t_end - self.t_start, now - self.t_end))
        self.t_start = now

    def _on_rollout_end(self) -> None:
        self.t_end = time.perf_counter()
        if self.dones:
            self.logger.record("rollout/timeout_share", self.timeouts / self.dones)
        self.dones = self.timeouts = 0

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done:
                self.dones += 1
                self.timeouts += int(info.get("TimeLimit.truncated", False))
        return True

    def _on_training_end(self) -> None:
        if self.t_end > self.t_start:  # the last iteration (no rollout start follows its update)
            self.iterations.append((self.t_end - self.t_start, time.perf_counter() - self.t_end))


def make_sb3_env(cfg: TrainCfg, training: bool = True) -> VecNormalize:
    """The batched env as SB3 sees it: adapter -> VecMonitor (episode stats) -> VecNormalize (observations)."""
    venv = VecMonitor(TrackingSB3VecEnv(make_vector_env(cfg)))
    return VecNormalize(venv, training=training, norm_obs=True, norm_reward=False, clip_obs=10.0, gamma=cfg.ppo.gamma)


def make_sb3_model(cfg: TrainCfg, env: VecNormalize, tensorboard: bool = True) -> PPO:
    """SB3 PPO with the paper's hyper-parameters (see the module docstring for the mapping)."""
    p, net = cfg.ppo, cfg.network
    n_batch = cfg.num_envs * p.steps_per_env
    if n_batch % p.minibatches:
        raise ValueError(f"num_envs * steps_per_env = {n_batch} is not divisible by ppo.minibatches = {p.minibatches}")
    policy_kwargs = {
        "features_extractor_class": TemporalFeatures,
        "features_extractor_kwargs": {"conv_channels": tuple(net.conv_channels)},
        "share_features_extractor": False,
        "net_arch": {"pi": list(net.actor_hidden), "vf": list(net.critic_hidden)},
        "activation_fn": nn.ELU,
        "log_std_init": math.log(net.init_std),
        "ortho_init": False,
        "normalize_images": False,
    }
    return PPO(
        "MultiInputPolicy",
        env,
        learning_rate=p.lr,
        n_steps=p.steps_per_env,
        batch_size=n_batch // p.minibatches,
        n_epochs=p.epochs,
        gamma=p.gamma,
        gae_lambda=p.gae_lambda,
        clip_range=p.clip,
        clip_range_vf=p.clip,
        normalize_advantage=True,
        ent_coef=p.entropy_coef,
        vf_coef=p.value_coef,
        max_grad_norm=p.max_grad_norm,
        target_kl=None,
        policy_kwargs=policy_kwargs,
        seed=cfg.seed,
        device=cfg.device,
        verbose=0,
    )


def vecnormalize_path(model_path: str | Path) -> Path:
    """The VecNormalize file saved with a model: ``sb3_model.zip`` -> ``sb3_vecnormalize.pkl``,
    ``checkpoints/sb3_<N>_steps.zip`` -> ``checkpoints/sb3_vecnormalize_<N>_steps.pkl``."""
    model_path = Path(model_path)
    if model_path.name == MODEL_NAME:
        return model_path.with_name(VECNORM_NAME)
    return model_path.with_name(model_path.stem.replace("sb3_", "sb3_vecnormalize_", 1) + ".pkl")


def train_sb3(
    cfg: TrainCfg, max_iterations: int | None = None, progress: bool = False, resume: str | Path | None = None
) -> dict[str, Any]:
    """Train SB3 PPO; writes ``sb3_model.zip`` + ``sb3_vecnormalize.pkl``, checkpoints, CSV and TensorBoard logs
    under ``cfg.log_dir``. ``resume``: a saved model (its VecNormalize beside it, see :func:`vecnormalize_path`);
    the step count, weights, optimiser, normaliser statistics and adaptive rate continue.
    Returns a summary row (env-steps, steps/s and collection share of the last iteration)."""
    torch.set_num_threads(cfg.torch_threads)
    log_dir = Path(cfg.log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    (log_dir / "config.json").write_text(json.dumps({"algo": "sb3-ppo", **dataclasses.asdict(cfg)}, indent=2, default=str))
    lr = None
    if resume is not None and Path(resume).exists():
        venv = VecMonitor(TrackingSB3VecEnv(make_vector_env(cfg)))
        env = VecNormalize.load(str(vecnormalize_path(resume)), venv)
        env.training = True
        model = PPO.load(resume, env=env, device=cfg.device)
        lr = float(model.lr_schedule(1.0))
    else:
        env = make_sb3_env(cfg)
        env.seed(cfg.seed)
        model = make_sb3_model(cfg, env)
    formats = ["csv", "tensorboard"] if _has_tensorboard() else ["csv"]
    model.set_logger(configure(str(log_dir), formats))
    per_iteration = cfg.num_envs * cfg.ppo.steps_per_env
    done_steps = int(model.num_timesteps)
    remaining = max(cfg.total_env_steps - done_steps, 0)
    total = remaining if max_iterations is None else min(remaining, max_iterations * per_iteration)
    timing = TimingStats()
    callbacks = [
        KLAdaptiveLR(cfg, lr),
        timing,
        CheckpointCallback(
            save_freq=max(1, cfg.checkpoint_every * cfg.ppo.steps_per_env),
            save_path=str(log_dir / "checkpoints"),
            name_prefix="sb3",
            save_vecnormalize=True,
        ),
    ]
    t0 = time.perf_counter()
    try:
        # SB3 counts total_timesteps from the loaded step count when reset_num_timesteps=False
        model.learn(
            total_timesteps=total, callback=CallbackList(callbacks), progress_bar=progress, reset_num_timesteps=done_steps == 0
        )
    except KeyboardInterrupt:
        print("\ninterrupted: saving the SB3 model")
    finally:
        wall = time.perf_counter() - t0
        model.save(log_dir / MODEL_NAME)
        env.save(str(log_dir / VECNORM_NAME))
        env.close()
    row: dict[str, Any] = {
        "algo": "sb3-ppo",
        "env_steps": int(model.num_timesteps),
        "wall_s": wall,
        "iterations": len(timing.iterations),
        "iteration_times": list(timing.iterations),
    }
    if timing.iterations:
        collect, update = timing.iterations[-1]
        row.update(steps_per_s=per_iteration / (collect + update), collect_share=collect / (collect + update))
        c = np.array(timing.iterations)
        row.update(mean_steps_per_s=per_iteration * len(c) / c.sum(), mean_collect_share=float(c[:, 0].sum() / c.sum()))
    return row


def load_sb3(log_dir: str | Path, cfg: TrainCfg | None = None, device: str = "cpu") -> tuple[PPO, VecNormalize | None]:
    """The saved model and, with ``cfg``, a fresh env wrapped in the saved ``VecNormalize`` (eval mode)."""
    log_dir = Path(log_dir)
    model = PPO.load(log_dir / MODEL_NAME, device=device)
    if cfg is None:
        return model, None
    venv = VecMonitor(TrackingSB3VecEnv(make_vector_env(cfg)))
    env = VecNormalize.load(str(log_dir / VECNORM_NAME), venv)
    env.training = False
    return model, env


def _has_tensorboard() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True
