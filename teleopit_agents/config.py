"""Training presets (frozen dataclasses): ``paper`` and ``cpu``.

Both use the paper's PPO (24 steps per env, 5 epochs, 4 mini-batches, lr 5e-4 adapted to a KL of 0.01 by
the rsl_rl rule, gamma 0.99, lambda 0.95, clip 0.2 with a clipped value loss, per-mini-batch advantage
normalisation, entropy 0.005, value coefficient 1.0 with an L2 loss, max grad norm 1.0), except that ``cpu``
runs 3 epochs instead of 5 and its critic has no history encoder (``network.critic_history=False``; the actor
keeps its encoder): measured in sessions 5 and 6 (docs/agents.md, "The variant table"), 1.35x and then ~1.6x
the env-steps per second on 2 cores, with no difference in the learning figure per env-step that 614,400
env-steps could show. ``paper`` keeps 5 epochs and the critic's encoder.

``cpu`` narrows the networks so the learner keeps up with 2 cores (Conv1d 64-32-16, MLP 512-256-128) and,
as measured (see docs/agents.md), starts at std 0.5 with the per-step reward clipped at >= 0: with the
paper's std 1.0 the action-rate penalty makes every step's reward negative and PPO learns to fall at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from teleopit_envs.overrides import apply_text_overrides


@dataclass(frozen=True)
class NetworkCfg:
    actor_hidden: tuple[int, ...] = (512, 256, 128)
    critic_hidden: tuple[int, ...] = (512, 256, 128)
    conv_channels: tuple[int, ...] = (64, 32, 16)
    init_std: float = 0.5
    # The critic's own Conv1d history encoder (the paper's). False: the critic reads only the current privileged
    # observation, which already holds the true state (a documented difference; half of a mini-batch step was the
    # two encoders). The actor keeps its encoder either way.
    critic_history: bool = True


@dataclass(frozen=True)
class PPOCfg:
    steps_per_env: int = 24
    epochs: int = 5
    minibatches: int = 4
    lr: float = 5e-4
    desired_kl: float = 0.01
    lr_min: float = 1e-5
    lr_max: float = 1e-2
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip: float = 0.2
    entropy_coef: float = 0.005
    value_coef: float = 1.0
    max_grad_norm: float = 1.0
    # Left-right mirror augmentation: every sample gets its mirrored twin (teleopit_agents/mirror_batch.py); the
    # mini-batches keep their count and double in size. G1 tracking only (the maps are the G1's).
    mirror: bool = False


@dataclass(frozen=True)
class TrainCfg:
    preset: str = "cpu"
    env_id: str = "Teleopit/G1Track-v0"
    motions: str | None = None  # None: the dataset spec's train split (built-in clips without data)
    split: str = "train"
    num_envs: int = 256
    env_threads: int = 2
    torch_threads: int = 2
    total_env_steps: int = 20_000_000
    seed: int = 0
    device: str = "cpu"
    network: NetworkCfg = field(default_factory=NetworkCfg)
    ppo: PPOCfg = field(default_factory=PPOCfg)
    reward_clip_min: float | None = 0.0
    checkpoint_every: int = 50  # iterations
    log_dir: str = "runs/g1track"
    collector: str = "local"  # local | ray
    num_workers: int = 1  # ray: collector workers, each one batched env
    env_overrides: tuple[tuple[str, Any], ...] = ()

    @property
    def use_history(self) -> bool:
        return "NoHistory" not in self.env_id


def preset(name: str) -> TrainCfg:
    """The named preset."""
    if name == "cpu":
        return TrainCfg(ppo=PPOCfg(epochs=3), network=NetworkCfg(critic_history=False))
    if name == "paper":
        return TrainCfg(
            preset="paper",
            num_envs=4096,
            network=NetworkCfg(
                actor_hidden=(2048, 1024, 512, 256, 128),
                critic_hidden=(2048, 1024, 512, 256, 128),
                conv_channels=(256, 128, 64),
                init_std=1.0,
            ),
            reward_clip_min=None,
            total_env_steps=7_864_320_000,
        )
    raise ValueError(f"unknown preset {name!r}; presets: cpu, paper")


def apply_overrides(cfg: Any, pairs: list[str]) -> Any:
    """Apply ``a.b=value`` overrides (``teleopit train ppo.lr=3e-4``) in turn; an unknown field raises naming the valid ones.

    The grammar is :mod:`teleopit_envs.overrides` (:func:`~teleopit_envs.overrides.apply_text_overrides`), the
    tracking env's too: ``a__b`` is ``a.b``, and an unknown field or a pair without ``=`` raises its
    ``OverrideError`` (a ValueError). ``env_overrides`` holds typed ``(key, value)`` pairs for the env
    (``(('rewards__clip_min', 0.0),)``), passed to ``gym.make`` as keywords.
    """
    return apply_text_overrides(cfg, pairs)
