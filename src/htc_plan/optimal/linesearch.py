"""IPOPT's filter line search along an interior-point step (the barrier objective, the violation
‖r_p‖₁ and the filter's entries; scaled units of the stage functions)."""

from __future__ import annotations

import math

import numpy as np

from .newton import NewtonSystem
from .windows import Layout, Point, WindowFunctions

ARMIJO = 1e-4
GAMMA_THETA, GAMMA_F = 1e-5, 1e-8  # filter margins (IPOPT's defaults)
MAX_BACKTRACKS = 30


def _barrier(f: float, s_l: np.ndarray, s_u: np.ndarray, mu: float) -> float:
    """The barrier objective f − μ·Σ log s over the bounds that exist (s = 1, log s = 0, on a side
    without a bound: Point's invariant)."""
    return f - mu * float(np.log(s_l).sum() + np.log(s_u).sum())


def _absolute(r_l: np.ndarray, r_u: np.ndarray) -> float:
    """‖r‖₁ of both sides' residuals."""
    return float(np.abs(r_l).sum() + np.abs(r_u).sum())


class Filter:
    """IPOPT's filter line search: a step passes the Armijo test on the barrier objective φ_μ, or
    reduces the violation θ = ‖r_p‖₁ or φ_μ, and must be acceptable to the filter. Under Mehrotra's
    free barrier parameter μ moves every iteration, so φ_μ of two iterations do not compare; the
    filter's entries are kept on (θ, objective f) instead, as IPOPT's free-mode filter keeps them,
    and hold for the whole of free mode (monotone mode starts a filter for each barrier subproblem)."""

    def __init__(self) -> None:
        self.entries: list[tuple[float, float]] = []
        self.theta_max: float | None = None

    def search(self, fns: WindowFunctions, lay: Layout, par: np.ndarray, nt: NewtonSystem, st: Point,
               alpha: float, mu: float) -> float | None:
        """The accepted primal step length along st from at most alpha, or None."""
        pt = nt.pt
        phi0 = _barrier(nt.ev.f, pt.s_l, pt.s_u, mu)
        theta0 = _absolute(nt.r_l, nt.r_u)
        if self.theta_max is None:
            self.theta_max = 1e4 * max(1.0, theta0)
        slope = float(np.dot(lay.scatter(nt.ev.grad), st.y)) - mu * float(
            (st.s_l / pt.s_l).sum() + (st.s_u / pt.s_u).sum())  # ds = 0 where there is no bound
        for _ in range(MAX_BACKTRACKS):
            s_l, s_u = pt.s_l + alpha * st.s_l, pt.s_u + alpha * st.s_u
            try:
                cost, d = fns.trial((pt.y + alpha * st.y)[lay.idx], par)
            except FloatingPointError:  # a trial point where the functions fail: step back
                alpha *= 0.5
                continue
            f = float(cost.sum())
            phi = _barrier(f, s_l, s_u, mu)
            theta = _absolute(*lay.violation(d, s_l, s_u))
            if (math.isfinite(phi) and math.isfinite(theta) and theta <= self.theta_max
                    and all(theta < th or f < fh for th, fh in self.entries)):
                f_type = slope < 0 and (theta0 == 0 or math.log(alpha) + 2.3 * math.log(-slope)
                                        > 1.1 * math.log(theta0))  # α·(−slope)^2.3 > θ^1.1
                if f_type and phi <= phi0 + ARMIJO * alpha * slope:
                    return alpha
                if not f_type and (theta <= (1 - GAMMA_THETA) * theta0 or phi <= phi0 - GAMMA_F * theta0):
                    self.entries.append(((1 - GAMMA_THETA) * theta0, nt.ev.f - GAMMA_F * theta0))
                    return alpha
            alpha *= 0.5
        return None
