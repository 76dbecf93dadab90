"""Gymnasium spaces as ``dm_env`` specs, so that a dm env's specs are derived from, and cannot drift from, the
Gymnasium env it runs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from dm_env import specs


def box_spec(space: gym.spaces.Box, name: str) -> specs.Array:
    """A ``BoundedArray`` where every bound is finite, an ``Array`` where none is.

    Raises:
        ValueError: a Box with some finite and some infinite bounds (no dm_env spec says that).
    """
    low, high = np.asarray(space.low), np.asarray(space.high)
    finite = np.isfinite(low) & np.isfinite(high)
    if finite.all():
        return specs.BoundedArray(space.shape, space.dtype, _scalar_if_uniform(low), _scalar_if_uniform(high), name)
    if not np.isfinite(low).any() and not np.isfinite(high).any():
        return specs.Array(space.shape, space.dtype, name)
    raise ValueError(f"space {name!r}: bounds are partly finite ({space}); dm_env specs are either bounded or not")


def space_spec(space: gym.Space, name: str = "") -> specs.Array | dict[str, specs.Array]:
    """A Box's spec, or a Dict's specs keyed as the Dict (nested Dicts nest; names join with ``/``)."""
    if isinstance(space, gym.spaces.Box):
        return box_spec(space, name)
    if isinstance(space, gym.spaces.Dict):
        return {k: space_spec(s, f"{name}/{k}" if name else k) for k, s in space.spaces.items()}
    raise TypeError(f"space {name!r}: {type(space).__name__} has no dm_env spec here (only Box and Dict)")


def _scalar_if_uniform(bound: np.ndarray) -> float | np.ndarray:
    """One number where every element has it (as dm_control's own action specs print), else the array."""
    flat = bound.reshape(-1)
    return float(flat[0]) if flat.size and np.all(flat == flat[0]) else bound
