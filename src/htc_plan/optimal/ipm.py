"""A primal-dual interior-point method for NLPs whose terms each see one window of variables.

Problem: minimise Σ_k f_k(z_k) subject to lo <= d_k(z_k) <= hi, where z_k = y[b·k : b·k + w] is
the k-th window of the variable vector y (block size b and window w are data of a `Structure`)
and the leading variables are fixed. With slacks on every finite bound and the slacks and
multipliers eliminated, each Newton step is one symmetric banded system (half-bandwidth w − 1)
solved by banded Cholesky in O(N); a failed factorisation means the Hessian is not convex there,
and it is regularised as IPOPT does (δ·I, δ raised until it factorises). Mehrotra's
predictor-corrector sets the barrier parameter (free mode; monotone mode where it fails); steps
keep a fraction of the distance to the bounds, are at most STEP_MAX long in the scaled variables
(a longer Newton step is shortened, not bent by regularisation, so that slacks and variables move
together), and pass IPOPT's filter. Bounds are relaxed
by IPOPT's 1e-8 (relative), so a row with lo = hi is an equality the slacks can straddle.
Termination is scaled as IPOPT's (large multipliers scale the dual and complementarity tests).
Nothing is printed: each iteration goes to a callback. Units: whatever the stage functions use
(the spline form scales everything to O(1)).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..model.status import SolverStatus
from .linesearch import Filter
from .newton import Complementarity, NewtonSystem, centring_step, dual_residual, predictor_corrector, safeguarded
from .restoration import restore
from .windows import Evaluation, Layout, Point, Structure, WindowFunctions, factorise, start_point

__all__ = ["IpmResult", "Iterate", "NewtonSystem", "Structure", "WindowFunctions", "dual_residual", "solve"]

DIVERGING = 1e12  # a barrier parameter or a scaled variable beyond this ends the solve
INFEASIBLE = 1e-3  # a scaled violation beyond this: the rows are broken (more centring, stall detection)
STEP_MAX = 2.0  # longest step of the scaled variables: a longer Newton step is shortened to it
S_MAX = 100.0  # IPOPT's s_max: larger mean multipliers scale the dual and complementarity tests
STALL_ITERATIONS, STALL_STEP = 8, 1e-6  # so many steps this short with the rows still broken: stalled
MAX_RESTORATIONS = 3
FREE_PATIENCE, PROGRESS = 30, 0.9  # free mode gives up after this many iterations without 10 % progress
MONOTONE_SHARE = 0.1  # monotone mode starts at this share of the scaled residuals (at most 0.1)
KAPPA_EPS, KAPPA_MU, THETA_MU = 10.0, 0.2, 1.5  # IPOPT's monotone barrier update
DUAL_FLOOR = 0.1  # a primal step shorter than this shortens the dual step to it


@dataclass(frozen=True)
class Iterate:
    """One iteration, as the callback sees it (scaled units)."""

    iteration: int
    objective: float
    primal: float
    dual: float
    mu: float
    delta: float

    def line(self) -> str:
        return (f"{self.iteration:4d}  f {self.objective:.8e}  pr {self.primal:.2e}  du {self.dual:.2e}  "
                f"mu {self.mu:.2e}  δ {self.delta:.1e}")


@dataclass(frozen=True)
class IpmResult:
    """What the solver hands back: the full variable vector and how it got there."""

    y: np.ndarray
    status: SolverStatus
    iterations: int
    objective: float
    primal_infeasibility: float
    dual_infeasibility: float
    complementarity: float
    point: Point | None = None  # the last point with its slacks and bound multipliers (scaled rows)

    @property
    def success(self) -> bool:
        return self.status is SolverStatus.SUCCEEDED


def _scaling(lay: Layout, pt: Point) -> float:
    """IPOPT's s_d (= s_c here, every multiplier belongs to a bound): 1, or the mean multiplier / S_MAX."""
    return max(S_MAX, float(np.abs(pt.lam_l).sum() + np.abs(pt.lam_u).sum()) / max(lay.bounds, 1)) / S_MAX


def _monotone_mu(mu: float, p_inf: float, d_inf: float) -> float:
    """The fixed barrier parameter when free mode gives up: no lower than the residuals call for."""
    return max(mu, MONOTONE_SHARE * min(1.0, max(p_inf, d_inf)))


def solve(fns: WindowFunctions, par: np.ndarray, y0: np.ndarray, lo: np.ndarray, hi: np.ndarray,
          structure: Structure, max_iter: int = 200, tol: float = 1e-10, mu0: float = 1e-3,
          deadline: float = math.inf, callback: Callable[[Iterate], None] | None = None) -> IpmResult:
    """Solve from y0 (the full vector; its first structure.fixed entries stay) with bounds lo, hi
    (N, rows), ±inf where a row has none.

    Free mode first (Mehrotra's predictor-corrector sets the barrier target each iteration); where
    its line search fails or it stops making progress, monotone mode, as IPOPT's adaptive strategy
    falls back: a fixed barrier parameter μ, Newton steps to its central path, the filter restarted
    for each barrier subproblem, μ lowered (×0.2, or to μ^1.5) once the subproblem is solved to
    10·μ. Converged when the constraint residual is below 10·tol, the dual residual below
    100·tol·s and every complementarity product below tol·s, s being IPOPT's multiplier scaling
    (all in the stage functions' scaled units). A failure is a status, never an exception, and
    the result holds the last point where the functions could be evaluated."""
    lay = Layout.of(par.shape[0], lo, hi, structure)
    it, p_inf, d_inf, c_inf, f = 0, math.inf, math.inf, math.inf, math.nan
    try:
        pt = start_point(fns, lay, par, y0, mu0)
        ev = Evaluation(fns, lay, par, pt)
    except FloatingPointError:
        return IpmResult(y0.copy(), SolverStatus.INVALID_NUMBER, 0, f, p_inf, d_inf, c_inf)
    filt = Filter()
    delta, short_steps = 0.0, 0
    monotone, mu_fixed, restorations = False, 0.0, 0
    best_error, since_best = math.inf, 0
    status = SolverStatus.MAX_ITERATIONS
    for it in range(max_iter + 1):
        f = ev.f
        r_l, r_u = lay.violation(ev.d, pt.s_l, pt.s_u)
        r_d = dual_residual(lay, ev)
        comp = Complementarity.at(lay, pt)
        mu = comp.mean
        p_inf = float(max(np.abs(r_l).max(initial=0.0), np.abs(r_u).max(initial=0.0)))
        d_inf = float(np.abs(r_d).max(initial=0.0))
        c_inf = comp.largest
        if not all(map(math.isfinite, (f, p_inf, d_inf, c_inf))):
            status = SolverStatus.INVALID_NUMBER
            break
        if mu > DIVERGING or np.abs(pt.y).max() > DIVERGING:
            status = SolverStatus.DIVERGING
            break
        if callback is not None:
            callback(Iterate(it, f, p_inf, d_inf, mu_fixed if monotone else mu, delta))
        scale = _scaling(lay, pt)
        if p_inf <= 10 * tol and d_inf <= 100 * tol * scale and c_inf <= tol * scale:
            status = SolverStatus.SUCCEEDED
            break
        if it == max_iter:
            break
        if time.perf_counter() > deadline:
            status = SolverStatus.TIME_LIMIT
            break
        error = max(p_inf, d_inf / scale, c_inf / scale)
        best_error, since_best = (error, 0) if error < PROGRESS * best_error else (best_error, since_best + 1)
        if not monotone and since_best >= FREE_PATIENCE:  # free mode makes no progress
            monotone, mu_fixed = True, _monotone_mu(mu, p_inf, d_inf / scale)
            filt = Filter()
        if monotone:
            barrier_error = max(p_inf, d_inf / scale, Complementarity.off(lay, pt, mu_fixed) / scale)
            while barrier_error <= KAPPA_EPS * mu_fixed and mu_fixed > tol / 10:  # next barrier subproblem
                mu_fixed = max(tol / 10, min(KAPPA_MU * mu_fixed, mu_fixed**THETA_MU))
                barrier_error = max(p_inf, d_inf / scale, Complementarity.off(lay, pt, mu_fixed) / scale)
                filt = Filter()
        ab = lay.free_band(ev.upper)
        chol, delta = factorise(ab, delta)
        if chol is None:
            status = SolverStatus.REGULARISATION_FAILED
            break
        nt = NewtonSystem(lay, ev, pt, chol, (r_l, r_u, r_d))
        if monotone:
            st, target, ap, ad = centring_step(nt, mu_fixed)
        else:
            st, target, ap, ad = predictor_corrector(nt, mu, tol, p_inf > INFEASIBLE)
        ap = min(ap, STEP_MAX / max(float(np.abs(st.y).max(initial=0.0)), 1e-300))  # no step longer than STEP_MAX
        alpha = filt.search(fns, lay, par, nt, st, ap, target)
        if alpha is None:
            if not monotone:  # as IPOPT's adaptive strategy: fall back to a fixed barrier parameter
                monotone, mu_fixed = True, _monotone_mu(mu, p_inf, d_inf / scale)
                filt = Filter()
                continue
            if restorations < MAX_RESTORATIONS:
                restorations += 1
                restored = restore(fns, lay, par, pt, mu_fixed)
                if restored.succeeded and restored.point is not None and restored.evaluation is not None:
                    pt, ev = restored.point, restored.evaluation
                    filt = Filter()
                    continue
                status = restored.status or SolverStatus.LINE_SEARCH_FAILED
            else:
                status = SolverStatus.LINE_SEARCH_FAILED
            break
        short_steps = short_steps + 1 if (alpha < STALL_STEP and p_inf > INFEASIBLE) else 0
        if short_steps >= STALL_ITERATIONS:
            restored = restore(fns, lay, par, pt, mu_fixed or mu)
            status = restored.status or SolverStatus.LINE_SEARCH_FAILED
            break
        moved = safeguarded(lay, pt.moved(st, alpha, min(ad, max(alpha, DUAL_FLOOR))), target)
        try:
            ev = Evaluation(fns, lay, par, moved)
        except FloatingPointError:  # keep the last point where the functions could be evaluated
            status = SolverStatus.INVALID_NUMBER
            break
        pt = moved
    return IpmResult(pt.y, status, it, f, p_inf, d_inf, c_inf, pt)
