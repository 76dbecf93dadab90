"""Polynomial couplings fitted to closed linkage chains (for URDFs without mimic tags).

A URDF is a tree, so a linkage-driven finger (e.g. OYMotion's RoHand: a linear actuator, a
crank rod and a four-bar) is exported with every link on its own free joint and the loops
left open. The loops are closed here:

1. **Closure points.** A loop closes where a rod's far pivot meets another link. A rod with
   two equal bearing holes has its centre of mass midway between them, so its far pivot is
   estimated as ``p_a = 2 c_a`` (``c_a``: the rod's centre of mass in its own frame, whose
   origin is its near pivot). The CAD export is assembled at ``q̄ = 0``, so the matching point
   on the other link is the same world point there: ``p_b = R_b⁰ᵀ (x_a⁰ + R_a⁰ p_a - x_b⁰)``.
   Each loop is consistent at ``q̄ = 0`` by construction; the estimate only affects the rod
   length, i.e. the transmission ratio.
2. **Solve.** For driver values ``d`` on a grid over its range, the passive angles ``θ`` solve
   ``min_θ Σ_loops ||x_a(d, θ) ⊕ p_a - x_b(d, θ) ⊕ p_b||²`` (Levenberg-Marquardt, warm-started
   from the neighbouring grid point, starting at ``d = 0`` where the residual is zero).
3. **Fit.** Each passive joint gets a degree-4 polynomial ``θ_j(d) = Σ_n c_n d^n`` (what a
   MuJoCo joint equality holds), written into the hand's config as its ``[[couplings]]`` table.

``max_closure_error`` reports how far the loops open under the fitted polynomials (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.optimize import least_squares

from teleopit_envs.hands.config import load_hand_config, resolve_model_path
from teleopit_envs.hands.model import build_spec


@dataclass(frozen=True)
class Closure:
    """A loop closure: ``rod``'s far pivot coincides with a point fixed on ``link``."""

    rod: str
    link: str


@dataclass(frozen=True)
class Chain:
    """One actuated closed chain: a driver joint, its passive joints and their loop closures."""

    driver: str
    passive: tuple[str, ...]
    closures: tuple[Closure, ...]


def _body_pose(data: mujoco.MjData, body: int) -> tuple[np.ndarray, np.ndarray]:
    return data.xpos[body].copy(), data.xmat[body].reshape(3, 3).copy()


def closure_points(model: mujoco.MjModel, closures: tuple[Closure, ...]) -> list[tuple[int, np.ndarray, int, np.ndarray]]:
    """``(rod body, p_rod, link body, p_link)`` per closure, points in body frames (step 1)."""
    data = mujoco.MjData(model)
    data.qpos[:] = 0.0
    mujoco.mj_kinematics(model, data)
    out = []
    for c in closures:
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, c.rod)
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, c.link)
        if a < 0 or b < 0:
            raise ValueError(f"closure {c}: unknown body")
        p_a = 2.0 * np.array(model.body_ipos[a])
        xa, ra = _body_pose(data, a)
        xb, rb = _body_pose(data, b)
        out.append((a, p_a, b, rb.T @ (xa + ra @ p_a - xb)))
    return out


def _qpos_adr(model: mujoco.MjModel, joint: str) -> int:
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    if j < 0:
        raise ValueError(f"unknown joint {joint!r}")
    return int(model.jnt_qposadr[j])


def _residual(model, data, points, qpos) -> np.ndarray:
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    res = []
    for a, p_a, b, p_b in points:
        res.append(data.xpos[a] + data.xmat[a].reshape(3, 3) @ p_a - data.xpos[b] - data.xmat[b].reshape(3, 3) @ p_b)
    return np.concatenate(res)


def solve_chain(model: mujoco.MjModel, chain: Chain, grid: np.ndarray) -> np.ndarray:
    """Passive angles ``(len(grid), len(chain.passive))`` closing the loops at each driver value."""
    data = mujoco.MjData(model)
    points = closure_points(model, chain.closures)
    d_adr = _qpos_adr(model, chain.driver)
    p_adr = np.array([_qpos_adr(model, j) for j in chain.passive])
    out = np.zeros((len(grid), len(p_adr)))
    i0 = int(np.argmin(np.abs(grid)))
    for order in (range(i0, len(grid)), range(i0, -1, -1)):
        theta = np.zeros(len(p_adr))
        for i in order:

            def fun(th, d=grid[i]):
                qpos = np.zeros(model.nq)
                qpos[d_adr] = d
                qpos[p_adr] = th
                return _residual(model, data, points, qpos)

            theta = least_squares(fun, theta, method="lm", xtol=1e-14, ftol=1e-14).x
            out[i] = theta
    return out


def fit_chain(model: mujoco.MjModel, chain: Chain, num: int = 41, degree: int = 4) -> dict[str, tuple[float, ...]]:
    """Degree-``degree`` polynomial ``θ_j(d)`` per passive joint (coefficients ``c_0..c_degree``)."""
    lo, hi = model.jnt_range[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, chain.driver)]
    grid = np.linspace(lo, hi, num)
    theta = solve_chain(model, chain, grid)
    return {j: tuple(float(c) for c in np.polynomial.polynomial.polyfit(grid, theta[:, k], degree))
            for k, j in enumerate(chain.passive)}  # fmt: skip


def max_closure_error(model: mujoco.MjModel, chains: tuple[Chain, ...], qbar_of, num: int = 21) -> float:
    """Largest loop gap (m) over each driver's range when the passive joints follow
    ``qbar_of(qpos)`` (a function filling the passive joints of a configuration)."""
    data = mujoco.MjData(model)
    worst = 0.0
    for chain in chains:
        points = closure_points(model, chain.closures)
        d_adr = _qpos_adr(model, chain.driver)
        lo, hi = model.jnt_range[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, chain.driver)]
        for d in np.linspace(lo, hi, num):
            qpos = np.zeros(model.nq)
            qpos[d_adr] = d
            qpos = qbar_of(qpos)
            worst = max(worst, float(np.abs(_residual(model, data, points, qpos)).max()))
    return worst


# OYMotion RoHand (right): four fingers with a slider-crank (slider -> abpart rod -> proximal)
# and a four-bar (proximal -> distal, closed by the connecting rod); the thumb's slider drives
# its distal through the connecting rod.
ROHAND_CHAINS: tuple[Chain, ...] = tuple(
    Chain(
        driver=f"{f}_slider_link",
        passive=(f"{f}_slider_abpart_link", f"{f}_proximal_link", f"{f}_distal_link", f"{f}_connecting_link"),
        closures=(Closure(f"{f}_slider_abpart_link", f"{f}_proximal_link"), Closure(f"{f}_connecting_link", f"{f}_distal_link")),
    )
    for f in ("if", "mf", "rf", "lf")
) + (
    Chain(
        driver="th_slider_link",
        passive=("th_connecting_link", "th_distal_link"),
        closures=(Closure("th_connecting_link", "th_distal_link"),),
    ),
)


def rohand_coupling_table(model: mujoco.MjModel) -> str:
    """The ``[[couplings]]`` TOML of ``assets/hands/oymotion_rohand_right.toml`` (regenerate
    with ``python -m teleopit_envs.hands.linkage``)."""
    lines = []
    for chain in ROHAND_CHAINS:
        for joint, poly in fit_chain(model, chain).items():
            coeffs = ", ".join(f"{c:.10g}" for c in poly)
            lines += ["[[couplings]]", f'joint = "{joint}"', f'source = "{chain.driver}"', f"poly = [{coeffs}]", ""]
    lines += ["[[couplings]]", 'joint = "th_proximal_link"', 'source = "th_slider_link"', "poly = [0.0]", ""]
    return "\n".join(lines)


def rohand_open_model() -> mujoco.MjModel:
    """RoHand's model with its loops open (no couplings), as the fit needs it."""
    from dataclasses import replace

    cfg = replace(load_hand_config("oymotion_rohand_right"), coupling="none", couplings=())
    return build_spec(cfg, resolve_model_path(cfg.model), meshes=False).compile()


def _main() -> None:  # pragma: no cover - regeneration helper
    print(rohand_coupling_table(rohand_open_model()))


if __name__ == "__main__":  # pragma: no cover
    _main()
