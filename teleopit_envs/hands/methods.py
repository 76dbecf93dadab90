"""Named retargeting methods for the comparison (one process, same input and metrics).

``ours`` / ``ours-no-dist`` / ``ours-no-frame``: the SLSQP retargeter and the paper's
ablations; ``mink`` (iterated to convergence per frame) / ``mink-step`` (one IK step per
frame); ``dex-vector`` / ``dex-pilot``: dex-retargeting's optimisers when installed; ``learned``: the
exported network of :mod:`~teleopit_envs.hands.learned` where one was trained for the hand (a left hand:
its right twin's, input mirrored).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Protocol

import numpy as np

from teleopit_envs.errors import TeleopitEnvsError
from teleopit_envs.hands.kinematics import HandKinematics
from teleopit_envs.hands.model import HandModel
from teleopit_envs.hands.objective import ObjectiveWeights
from teleopit_envs.hands.retargeter import RetargetResult, SlsqpRetargeter, SolverSettings

METHODS: tuple[str, ...] = ("ours", "ours-no-dist", "ours-no-frame", "mink", "mink-step",
                            "dex-vector", "dex-pilot", "learned")  # fmt: skip


class MethodUnavailable(TeleopitEnvsError, RuntimeError):
    """A method cannot run here (e.g. an optional dependency is missing)."""


class Retargeter(Protocol):
    """What the benchmark and the env need from a retargeter."""

    kin: HandKinematics

    def reset(self, q0: np.ndarray | None = None) -> None: ...

    def retarget(self, kp_wrist: np.ndarray) -> RetargetResult: ...


def make_method(
    name: str, hand: HandModel, weights: ObjectiveWeights | None = None,
    settings: SolverSettings | None = None,
) -> Retargeter:  # fmt: skip
    """Build the named method for a hand.

    Raises:
        ValueError: unknown method name (lists the valid ones).
        MethodUnavailable: the method's optional dependency is missing.
    """
    weights = weights or ObjectiveWeights()
    if name == "ours":
        return SlsqpRetargeter(hand, weights, settings)
    if name == "ours-no-dist":
        return SlsqpRetargeter(hand, replace(weights, use_distance=False), settings)
    if name == "ours-no-frame":
        return SlsqpRetargeter(hand, replace(weights, use_frame=False), settings)
    if name in ("mink", "mink-step"):
        from teleopit_envs.hands.mink_baseline import MinkRetargeter, MinkSettings

        return MinkRetargeter(hand, MinkSettings(max_steps=1) if name == "mink-step" else None)
    if name in ("dex-vector", "dex-pilot"):
        from teleopit_envs.hands.dex_baseline import DexRetargeter, DexUnavailable

        settings = settings or SolverSettings()
        try:
            return DexRetargeter(hand, "vector" if name == "dex-vector" else "dexpilot",
                                 landmark_ema=settings.landmark_ema, output_ema=settings.output_ema)  # fmt: skip
        except DexUnavailable as err:
            raise MethodUnavailable(f"{name}: {err}") from err
    if name == "learned":
        from teleopit_envs.hands.learned import LearnedRetargeter

        try:
            return LearnedRetargeter(hand)
        except FileNotFoundError as err:
            raise MethodUnavailable(f"learned: {err}") from err
    raise ValueError(f"unknown method {name!r}; valid: {list(METHODS)}")
