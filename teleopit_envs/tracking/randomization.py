"""Domain randomisation and RSI perturbation draws: pure functions of an RNG and the config.

Each returns the values to write; the env writes them into its per-simulation model fields
(``mujoco.batch`` expanded fields) and recomputes derived constants (``set_const``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teleopit_envs.math import quat as qm
from teleopit_envs.tracking.config import RandomizationCfg, ResetCfg


@dataclass(frozen=True)
class ModelDraw:
    """One simulation's randomised model parameters."""

    foot_friction: float
    torso_com_offset: np.ndarray  # (3,) m
    pseudo_inertia_alpha: np.ndarray  # (len(bodies),)
    default_joint_offset: np.ndarray  # (29,) rad


def draw_model(rng: np.random.Generator, cfg: RandomizationCfg, num_joints: int = 29) -> ModelDraw:
    return ModelDraw(
        foot_friction=float(rng.uniform(*cfg.friction)),
        torso_com_offset=rng.uniform(-1.0, 1.0, 3) * np.asarray(cfg.torso_com_offset),
        pseudo_inertia_alpha=rng.uniform(
            cfg.pseudo_inertia_alpha[0], cfg.pseudo_inertia_alpha[1], len(cfg.pseudo_inertia_bodies)
        ),
        default_joint_offset=rng.uniform(-cfg.default_joint_offset, cfg.default_joint_offset, num_joints),
    )


def nominal_model(cfg: RandomizationCfg, nominal_friction: float, num_joints: int = 29) -> ModelDraw:
    return ModelDraw(nominal_friction, np.zeros(3), np.zeros(len(cfg.pseudo_inertia_bodies)), np.zeros(num_joints))


def pseudo_inertia(mass: float, inertia: np.ndarray, alpha: float) -> tuple[float, np.ndarray]:
    """Mass and (principal) inertia scaled by e^(2 alpha), CoM unchanged (a physically consistent change)."""
    s = float(np.exp(2.0 * alpha))
    return mass * s, inertia * s


@dataclass(frozen=True)
class StateDraw:
    """An RSI perturbation of the reference state."""

    root_pos: np.ndarray  # (3,)
    root_rpy: np.ndarray  # (3,)
    root_lin_vel: np.ndarray  # (3,) world
    root_ang_vel: np.ndarray  # (3,) world
    joint_pos: np.ndarray  # (29,)


def draw_state(rng: np.random.Generator, cfg: ResetCfg, num_joints: int = 29) -> StateDraw:
    u = lambda r: rng.uniform(-1.0, 1.0, len(r)) * np.asarray(r)
    return StateDraw(
        u(cfg.root_pos),
        u(cfg.root_rpy),
        u(cfg.root_lin_vel),
        u(cfg.root_ang_vel),
        rng.uniform(-cfg.joint_pos, cfg.joint_pos, num_joints),
    )


def zero_state(num_joints: int = 29) -> StateDraw:
    z = np.zeros(3)
    return StateDraw(z, z, z, z, np.zeros(num_joints))


def stack_states(states: list[StateDraw]) -> StateDraw:
    """Several draws as one with a leading batch axis (k, ...)."""
    return StateDraw(
        *(
            np.array([getattr(s, f) for s in states])
            for f in ("root_pos", "root_rpy", "root_lin_vel", "root_ang_vel", "joint_pos")
        )
    )


def perturb_root_quat(quat_wxyz: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    """q' = q_delta(rpy) * q (the perturbation applied in the world frame); broadcasts over leading axes."""
    return qm.multiply(qm.from_euler_xyz(rpy[..., 0], rpy[..., 1], rpy[..., 2]), quat_wxyz)


def draw_push(rng: np.random.Generator, cfg: RandomizationCfg) -> tuple[np.ndarray, np.ndarray]:
    """(linear (3,), angular (3,)) world-frame velocity added to the root."""
    return (rng.uniform(-1.0, 1.0, 3) * np.asarray(cfg.push_lin_vel), rng.uniform(-1.0, 1.0, 3) * np.asarray(cfg.push_ang_vel))


def draw_push_interval(rng: np.random.Generator, cfg: RandomizationCfg, control_dt: float) -> int:
    """Control steps until the next push."""
    return max(1, int(round(rng.uniform(*cfg.push_interval_s) / control_dt)))
