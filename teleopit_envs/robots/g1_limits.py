"""G1 joint limits read from the model (cached per process)."""

from __future__ import annotations

from functools import lru_cache

import mujoco
import numpy as np

from teleopit_envs.robots.g1_model import build_kinematic_model


@lru_cache(maxsize=1)
def _limits_by_name() -> dict[str, tuple[float, float]]:
    m = build_kinematic_model()
    out = {}
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            out[m.joint(j).name] = (float(m.jnt_range[j, 0]), float(m.jnt_range[j, 1]))
    return out


def joint_limits(names: tuple[str, ...] | list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) arrays for ``names``."""
    table = _limits_by_name()
    unknown = [n for n in names if n not in table]
    if unknown:
        raise KeyError(f"unknown G1 joints {unknown}; valid: {sorted(table)}")
    lo = np.array([table[n][0] for n in names])
    hi = np.array([table[n][1] for n in names])
    return lo, hi
