"""First-order low-pass on the G1 reference (root position, root orientation, joints).

``y_k = y_{k-1} + a (x_k - y_{k-1})`` with ``a = 1 - exp(-2 pi f_c dt)`` (exact for a first-order
filter sampled every ``dt``); the root quaternion uses slerp by ``a``. ``f_c = 0`` disables it.
"""

from __future__ import annotations

import math

import numpy as np

from teleopit_envs.math import quat as qm


class PoseLowPass:
    """Low-pass of (root_pos (3,), root_quat (4,), joints (29,)) with a reset."""

    def __init__(self, cutoff_hz: float) -> None:
        if not (cutoff_hz >= 0 and math.isfinite(cutoff_hz)):
            raise ValueError(f"PoseLowPass.cutoff_hz must be >= 0, got {cutoff_hz}")
        self.cutoff_hz = cutoff_hz
        self.reset()

    def reset(self) -> None:
        """Drop the state: the next sample passes through unchanged."""
        self._state: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def alpha(self, dt: float) -> float:
        """Blend factor for a step of ``dt`` seconds."""
        if self.cutoff_hz == 0:
            return 1.0
        return 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * max(dt, 0.0))

    def __call__(
        self, pos: np.ndarray, quat: np.ndarray, joints: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._state is None or self.cutoff_hz == 0:
            self._state = (pos.copy(), quat.copy(), joints.copy())
            return self._state
        a = self.alpha(dt)
        p0, q0, j0 = self._state
        self._state = (p0 + a * (pos - p0), qm.slerp(q0, quat, np.array(a)), j0 + a * (joints - j0))
        return self._state
