"""Bound-constrained SLSQP through SciPy's compiled routine, without ``minimize``'s set-up.

:func:`scipy.optimize.minimize` (``method="SLSQP"``) rebuilds its bounds, constraint
dictionaries, ``ScalarFunction`` wrapper and workspaces on every call, about 0.3 ms, more
than the rest of a warm-started frame. :class:`BoundedSlsqp` allocates them once per hand and
drives the same compiled step (``scipy.optimize._slsqplib.slsqp``) in the same reverse-
communication loop as SciPy 1.16+'s ``_minimize_slsqp``: mode ``1`` asks for ``f(x)``, mode
``-1`` for ``∇f(x)`` at the last evaluated ``x``, any other mode ends the solve. With the same
objective it returns the same iterates bit for bit (tested against ``minimize``). Where the
private routine is missing (another SciPy), it falls back to ``minimize``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import Bounds, minimize

try:  # SciPy >= 1.16: the C port of SLSQP, reverse-communication interface
    from scipy.optimize._slsqplib import slsqp as _slsqp_step
except ImportError:  # pragma: no cover - other SciPy versions use the public path
    _slsqp_step = None


@dataclass(frozen=True)
class SlsqpResult:
    """Outcome of one solve: ``x``, last ``f``, iterations, evaluations, exit mode (0 = converged)."""

    x: np.ndarray
    fun: float
    nit: int
    nfev: int
    mode: int


class BoundedSlsqp:
    """SLSQP for ``min f(x)`` s.t. ``lower ≤ x ≤ upper`` with preallocated workspaces.

    Args:
        lower, upper: ``(n,)`` finite bounds.
        max_iter: iteration cap.
        ftol: SLSQP accuracy (``acc``), as ``minimize``'s ``ftol``.
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray, max_iter: int, ftol: float) -> None:
        self.lower = np.asarray(lower, dtype=float).copy()
        self.upper = np.asarray(upper, dtype=float).copy()
        if np.any(self.lower > self.upper):
            raise ValueError(f"BoundedSlsqp: lower > upper at {np.flatnonzero(self.lower > self.upper).tolist()}")
        self.max_iter, self.ftol = int(max_iter), float(ftol)
        n = len(self.lower)
        self.n = n
        self._xl, self._xu = self.lower.copy(), self.upper.copy()
        self._xl[~np.isfinite(self._xl)] = np.nan  # the C code marks absent bounds with NaN
        self._xu[~np.isfinite(self._xu)] = np.nan
        # workspace size of _minimize_slsqp for m = meq = mieq = 0
        self._buffer = np.zeros(n * (n + 1) // 2 + 8 * n * n + 35 * n + 28 + 2 * n * (n + 1))
        self._indices = np.zeros(max(2 * n + 2, 1), dtype=np.int32)
        self._mult = np.zeros(max(1, 2 * n + 2))
        self._c = np.zeros((1, n), order="F")
        self._d = np.zeros(1)

    @property
    def compiled(self) -> bool:
        """Whether SciPy's compiled step is driven directly (else ``minimize`` is used)."""
        return _slsqp_step is not None

    def solve(self, fun: Callable[[np.ndarray], float], grad: Callable[[np.ndarray], np.ndarray],
              x0: np.ndarray) -> SlsqpResult:  # fmt: skip
        """Minimise from ``x0`` (clipped to the bounds). ``grad`` is only ever asked at the
        point of the latest ``fun`` call, so an objective may compute its gradient lazily."""
        x = np.clip(np.asarray(x0, dtype=float), self.lower, self.upper)
        if _slsqp_step is None:  # pragma: no cover
            return self._solve_minimize(fun, grad, x)
        acc = self.ftol
        state = {"acc": acc, "alpha": 0.0, "f0": 0.0, "gs": 0.0, "h1": 0.0, "h2": 0.0, "h3": 0.0,
                 "h4": 0.0, "t": 0.0, "t0": 0.0, "tol": 10.0 * acc, "exact": 0, "inconsistent": 0,
                 "reset": 0, "iter": 0, "itermax": self.max_iter, "line": 0, "m": 0, "meq": 0,
                 "mode": 0, "n": self.n}  # fmt: skip
        self._buffer.fill(0.0)
        self._indices.fill(0)
        self._mult.fill(0.0)
        fx = fun(x)
        g = grad(x)
        nfev = 1
        while True:
            _slsqp_step(state, fx, g, self._c, self._d, x, self._mult, self._xl, self._xu,
                        self._buffer, self._indices)  # fmt: skip
            mode = state["mode"]
            if mode == 1:
                fx = fun(x)
                nfev += 1
            elif mode == -1:
                g = grad(x)
            else:
                break
        return SlsqpResult(x=x, fun=float(fx), nit=int(state["iter"]), nfev=nfev, mode=int(mode))

    def _solve_minimize(self, fun, grad, x):  # pragma: no cover - fallback for other SciPy versions
        res = minimize(fun, x, jac=grad, method="SLSQP", bounds=Bounds(self.lower, self.upper),
                       options={"maxiter": self.max_iter, "ftol": self.ftol})  # fmt: skip
        return SlsqpResult(x=res.x, fun=float(res.fun), nit=int(res.nit), nfev=int(res.nfev), mode=int(res.status))
