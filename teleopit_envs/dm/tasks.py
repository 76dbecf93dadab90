"""The dm_env tasks: one name per Gymnasium id, and :func:`load`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

import teleopit_envs  # noqa: F401  (registers the Gymnasium ids)
from teleopit_envs.dm.env import GymnasiumDmEnv
from teleopit_envs.dm.physics import BatchPhysics, HandPhysics, PhysicsBinding


def _tracking_binding(env: gym.Env, **_: Any) -> tuple[PhysicsBinding, float]:
    core = env.unwrapped.core
    return BatchPhysics(core.batch, 0), core.cfg.control_dt


def _hand_binding(env: gym.Env, fps: float = 30.0) -> tuple[PhysicsBinding, float]:
    return HandPhysics(env.unwrapped, fps), 1.0 / fps


@dataclass(frozen=True)
class DmTask:
    """A dm_env task: the Gymnasium id it runs and how its Physics is bound."""

    name: str
    gym_id: str
    binding: Callable[..., tuple[PhysicsBinding, float]]
    #: keyword arguments of :func:`load` that go to the binding, not to ``gym.make``
    binding_kwargs: tuple[str, ...] = ()


TASKS: dict[str, DmTask] = {
    t.name: t
    for t in (
        DmTask("g1track", "Teleopit/G1Track-v0", _tracking_binding),
        DmTask("g1track-nohistory", "Teleopit/G1Track-NoHistory-v0", _tracking_binding),
        DmTask("g1track-norewind", "Teleopit/G1Track-NoRewind-v0", _tracking_binding),
        # fps: the rate dm_control's viewer plays the recording at (the env itself has no clock)
        DmTask("handretarget", "Teleopit/HandRetarget-v0", _hand_binding, ("fps",)),
    )
}


def task(name: str) -> DmTask:
    """The task called ``name`` (a name of :data:`TASKS`, any case, or its Gymnasium id)."""
    key = name.lower()
    for t in TASKS.values():
        if key in (t.name, t.gym_id.lower()):
            return t
    raise ValueError(f"unknown dm task {name!r}; tasks: {', '.join(TASKS)} (or their Gymnasium ids)")


def load(name: str, seed: int | None = None, **kwargs: Any) -> GymnasiumDmEnv:
    """The task as a ``dm_env.Environment``.

    Args:
        name: ``"g1track"``, ``"g1track-nohistory"``, ``"g1track-norewind"``, ``"handretarget"`` (or the
            Gymnasium id).
        seed: the first reset's seed (``reset(seed=...)`` of the Gymnasium env).
        **kwargs: the Gymnasium env's (``motions="builtin"``, ``eval=True``, ``hand=...``,
            ``recording=...``), plus ``fps`` for ``handretarget``.

    Example:
        >>> from teleopit_envs.dm import load
        >>> env = load("g1track", seed=0, motions="builtin")
        >>> env.reset().observation["policy_history"].shape
        (10, 167)
    """
    t = task(name)
    bind_kwargs = {k: kwargs.pop(k) for k in t.binding_kwargs if k in kwargs}
    env = gym.make(t.gym_id, **kwargs)
    binding, dt = t.binding(env, **bind_kwargs)
    return GymnasiumDmEnv(env, binding, dt, seed)
