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
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from ..model.status import SolverStatus
from .linesearch import Filter
from .newton import Complementarity, NewtonSystem, centring_step, dual_residual, predictor_corrector, safeguarded
from .windows import Evaluation, Layout, Point, Structure, WindowFunctions, factorise, start_point

if TYPE_CHECKING:  # restoration is imported where a solve first needs it: most never do
    from .restoration import Restoration

__all__ = ["IpmResult", "Iterate", "Mode", "NewtonSystem", "Structure", "WindowFunctions", "dual_residual", "solve"]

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


class Mode(StrEnum):
    """How the barrier parameter is set: by Mehrotra's predictor-corrector every iteration (free),
    or fixed for each barrier subproblem and lowered between them (monotone: IPOPT's fallback)."""

    FREE = "free"
    MONOTONE = "monotone"


@dataclass(frozen=True)
class Iterate:
    """One iteration, as the callback sees it (scaled units)."""

    iteration: int
    objective: float
    primal: float
    dual: float
    mu: float  # the barrier parameter: the mean complementarity product (free mode) or the fixed one
    delta: float
    mode: Mode = Mode.FREE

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
    monotone_from: int | None = None  # the iteration where free mode gave up (None: it never did)
    restorations: tuple[Restoration, ...] = ()  # every feasibility restoration, in order
    detail: str = ""  # why it failed, in words, where the status does not say it all

    @property
    def success(self) -> bool:
        return self.status is SolverStatus.SUCCEEDED


def _scaling(lay: Layout, pt: Point) -> float:
    """IPOPT's s_d (= s_c here, every multiplier belongs to a bound): 1, or the mean multiplier / S_MAX."""
    return max(S_MAX, float(np.abs(pt.lam_l).sum() + np.abs(pt.lam_u).sum()) / max(lay.bounds, 1)) / S_MAX


def _monotone_mu(mu: float, p_inf: float, d_inf: float) -> float:
    """The fixed barrier parameter when free mode gives up: no lower than the residuals call for."""
    return max(mu, MONOTONE_SHARE * min(1.0, max(p_inf, d_inf)))


@dataclass(frozen=True)
class _Problem:
    """What stays fixed during a solve: the functions, their windows and parameters, the tolerance
    and the deadline (time.perf_counter()'s s), which restoration keeps too."""

    fns: WindowFunctions
    lay: Layout
    par: np.ndarray
    tol: float
    deadline: float = math.inf


@dataclass(frozen=True)
class _Residuals:
    """One iteration's evaluation of the point: objective, residuals of the rows (r_l, r_u) and of
    the dual (r_d), the mean complementarity product μ, their largest entries and IPOPT's multiplier
    scaling s (scaled units)."""

    f: float
    r_l: np.ndarray
    r_u: np.ndarray
    r_d: np.ndarray
    mu: float
    p_inf: float
    d_inf: float
    c_inf: float
    scale: float

    @staticmethod
    def at(lay: Layout, pt: Point, ev: Evaluation) -> _Residuals:
        r_l, r_u = lay.violation(ev.d, pt.s_l, pt.s_u)
        r_d = dual_residual(lay, ev)
        comp = Complementarity.at(lay, pt)
        p_inf = float(max(np.abs(r_l).max(initial=0.0), np.abs(r_u).max(initial=0.0)))
        return _Residuals(ev.f, r_l, r_u, r_d, comp.mean, p_inf, float(np.abs(r_d).max(initial=0.0)), comp.largest,
                          _scaling(lay, pt))

    def unusable(self, pt: Point) -> SolverStatus | None:
        """INVALID_NUMBER where a value is not finite, DIVERGING where μ or a variable is beyond DIVERGING."""
        if not all(map(math.isfinite, (self.f, self.p_inf, self.d_inf, self.c_inf))):
            return SolverStatus.INVALID_NUMBER
        if self.mu > DIVERGING or np.abs(pt.y).max() > DIVERGING:
            return SolverStatus.DIVERGING
        return None

    def converged(self, tol: float) -> bool:
        """IPOPT's scaled test: rows within 10·tol, the dual within 100·tol·s, every product within tol·s."""
        return self.p_inf <= 10 * tol and self.d_inf <= 100 * tol * self.scale and self.c_inf <= tol * self.scale

    def error(self, products: float) -> float:
        """The scaled error, with products the largest complementarity error (c_inf, or the largest
        |s·λ − μ| of a barrier subproblem)."""
        return max(self.p_inf, self.d_inf / self.scale, products / self.scale)


@dataclass
class _State:
    """What one iteration hands the next; the steps below change it in place."""

    pt: Point
    ev: Evaluation  # the functions at pt
    mode: Mode = Mode.FREE
    mu_fixed: float = 0.0  # monotone mode's barrier parameter
    filter: Filter = field(default_factory=Filter)
    delta: float = 0.0  # the last regularisation of the Newton matrix
    short_steps: int = 0  # the stall window: steps in a row shorter than STALL_STEP with the rows broken
    best_error: float = math.inf  # free mode's progress: the best scaled error so far,
    since_best: int = 0  # and the iterations since it
    monotone_from: int | None = None  # the iteration where free mode gave up
    restorations: list[Restoration] = field(default_factory=list)
    status: SolverStatus | None = None  # set where the solve ends,
    detail: str = ""  # with the reason where there is one in words

    def mu(self, res: _Residuals) -> float:
        """The barrier parameter of this iteration: the mean product (free mode), or the fixed one."""
        return res.mu if self.mode is Mode.FREE else self.mu_fixed

    def stuck(self, res: _Residuals) -> bool:
        """Free mode: no 10 % progress of the scaled error in FREE_PATIENCE iterations."""
        error = res.error(res.c_inf)
        self.best_error, self.since_best = ((error, 0) if error < PROGRESS * self.best_error
                                            else (self.best_error, self.since_best + 1))
        return self.since_best >= FREE_PATIENCE

    def to_monotone(self, res: _Residuals, iteration: int) -> None:
        """IPOPT's fallback from free mode: a fixed barrier parameter and a new filter."""
        self.mode, self.mu_fixed = Mode.MONOTONE, _monotone_mu(res.mu, res.p_inf, res.d_inf / res.scale)
        self.filter, self.monotone_from = Filter(), iteration

    def end(self, status: SolverStatus, detail: str = "") -> None:
        self.status, self.detail = status, detail


def _newton(pb: _Problem, state: _State, res: _Residuals) -> NewtonSystem | None:
    """The Newton system at the state's point, its matrix regularised as little as works (the δ
    kept in the state); None, the solve ended, where no δ does."""
    chol, state.delta = factorise(pb.lay.free_band(state.ev.upper), state.delta)
    if chol is None:
        state.end(SolverStatus.REGULARISATION_FAILED)
        return None
    return NewtonSystem(pb.lay, state.ev, state.pt, chol, (res.r_l, res.r_u, res.r_d))


def _search(pb: _Problem, state: _State, nt: NewtonSystem, st: Point, ap: float, target: float) -> float | None:
    """The filter's step length along st, from at most ap and no longer than STEP_MAX; or None."""
    ap = min(ap, STEP_MAX / max(float(np.abs(st.y).max(initial=0.0)), 1e-300))
    return state.filter.search(pb.fns, pb.lay, pb.par, nt, st, ap, target)


def _advance(pb: _Problem, state: _State, res: _Residuals, st: Point, steps: tuple[float, float], target: float
             ) -> None:
    """Move the state's point by the accepted primal length alpha and dual length (steps: alpha and
    the dual fraction-to-boundary length), unless the steps have stalled with the rows broken: then
    the solve ends, restoration telling an infeasible problem apart."""
    alpha, ad = steps
    state.short_steps = state.short_steps + 1 if (alpha < STALL_STEP and res.p_inf > INFEASIBLE) else 0
    if state.short_steps >= STALL_ITERATIONS:
        from .restoration import restore

        restored = restore(pb.fns, pb.lay, pb.par, state.pt, state.mu_fixed or res.mu, pb.deadline)
        state.restorations.append(restored)
        stalled = f"stalled: {STALL_ITERATIONS} steps in a row shorter than {STALL_STEP:g} with the rows broken"
        state.end(restored.status or SolverStatus.LINE_SEARCH_FAILED,
                  f"{stalled}; {restored.reason}" if restored.reason else stalled)
        return
    moved = safeguarded(pb.lay, state.pt.moved(st, alpha, min(ad, max(alpha, DUAL_FLOOR))), target)
    try:
        state.ev = Evaluation(pb.fns, pb.lay, pb.par, moved)
    except FloatingPointError:  # keep the last point where the functions could be evaluated
        state.end(SolverStatus.INVALID_NUMBER)
        return
    state.pt = moved


def _free_step(pb: _Problem, state: _State, res: _Residuals, iteration: int) -> None:
    """Free mode: Mehrotra's predictor-corrector sets this iteration's barrier target. Where the
    line search finds no step, monotone mode from the next iteration on (IPOPT's fallback)."""
    nt = _newton(pb, state, res)
    if nt is None:
        return
    st, target, ap, ad = predictor_corrector(nt, res.mu, pb.tol, res.p_inf > INFEASIBLE)
    alpha = _search(pb, state, nt, st, ap, target)
    if alpha is None:
        state.to_monotone(res, iteration)
        return
    _advance(pb, state, res, st, (alpha, ad), target)


def _next_subproblem(pb: _Problem, state: _State, res: _Residuals) -> None:
    """Monotone mode: while the point solves the barrier subproblem of μ to KAPPA_EPS·μ, the next
    one (μ lowered ×KAPPA_MU or to μ^THETA_MU, not below tol/10, and a new filter)."""
    def solved() -> bool:
        return res.error(Complementarity.off(pb.lay, state.pt, state.mu_fixed)) <= KAPPA_EPS * state.mu_fixed

    while solved() and state.mu_fixed > pb.tol / 10:
        state.mu_fixed = max(pb.tol / 10, min(KAPPA_MU * state.mu_fixed, state.mu_fixed**THETA_MU))
        state.filter = Filter()


def _monotone_step(pb: _Problem, state: _State, res: _Residuals) -> None:
    """Monotone mode: a Newton step to the central path of the fixed μ. Where the line search finds
    no step, feasibility restoration (at most MAX_RESTORATIONS times), and the solve goes on from
    its point with a new filter; where it fails, the solve ends with its status and reason."""
    _next_subproblem(pb, state, res)
    nt = _newton(pb, state, res)
    if nt is None:
        return
    st, target, ap, ad = centring_step(nt, state.mu_fixed)
    alpha = _search(pb, state, nt, st, ap, target)
    if alpha is not None:
        _advance(pb, state, res, st, (alpha, ad), target)
        return
    if len(state.restorations) >= MAX_RESTORATIONS:  # (a stall's restoration ends the solve: none is counted here)
        state.end(SolverStatus.LINE_SEARCH_FAILED, f"no step after {MAX_RESTORATIONS} restorations")
        return
    from .restoration import restore

    restored = restore(pb.fns, pb.lay, pb.par, state.pt, state.mu_fixed, pb.deadline)
    state.restorations.append(restored)
    if restored.point is None or restored.evaluation is None:
        state.end(restored.status or SolverStatus.LINE_SEARCH_FAILED, restored.reason)
        return
    state.pt, state.ev, state.filter = restored.point, restored.evaluation, Filter()


def _finished(res: _Residuals, tol: float, last: bool, deadline: float) -> SolverStatus | None:
    """SUCCEEDED where converged, else MAX_ITERATIONS at the last iteration or TIME_LIMIT past the deadline."""
    if res.converged(tol):
        return SolverStatus.SUCCEEDED
    if last:
        return SolverStatus.MAX_ITERATIONS
    return SolverStatus.TIME_LIMIT if time.perf_counter() > deadline else None


def solve(fns: WindowFunctions, par: np.ndarray, y0: np.ndarray, lo: np.ndarray, hi: np.ndarray,
          structure: Structure, max_iter: int = 200, tol: float = 1e-10, mu0: float = 1e-3,
          deadline: float = math.inf, callback: Callable[[Iterate], None] | None = None,
          duals: tuple[np.ndarray, np.ndarray] | None = None) -> IpmResult:
    """Solve from y0 (the full vector; its first structure.fixed entries stay) with bounds lo, hi
    (N, rows), ±inf where a row has none; deadline in time.perf_counter()'s seconds; duals: the
    rows' multipliers to start from (windows.start_point), else the central path of mu0.

    Each iteration evaluates the point, ends the solve where it has converged (or is unusable, or
    out of iterations or time), and takes one step in the current mode. Free mode first
    (Mehrotra's predictor-corrector sets the barrier target each iteration); where its line search
    fails or it stops making progress, monotone mode, as IPOPT's adaptive strategy falls back: a
    fixed barrier parameter μ, Newton steps to its central path, the filter restarted for each
    barrier subproblem, μ lowered (×0.2, or to μ^1.5) once the subproblem is solved to 10·μ, and
    feasibility restoration where its line search fails. Converged when the constraint residual
    is below 10·tol, the dual residual below 100·tol·s and every complementarity product below
    tol·s, s being IPOPT's multiplier scaling (all in the stage functions' scaled units). A failure
    is a status, never an exception, and the result holds the last point where the functions could
    be evaluated."""
    lay = Layout.of(par.shape[0], lo, hi, structure)
    try:
        pt = start_point(fns, lay, par, y0, mu0, duals)
        state = _State(pt, Evaluation(fns, lay, par, pt))
    except FloatingPointError:
        return IpmResult(y0.copy(), SolverStatus.INVALID_NUMBER, 0, math.nan, math.inf, math.inf, math.inf)
    pb = _Problem(fns, lay, par, tol, deadline)
    res: _Residuals | None = None
    it = 0
    for it in range(max_iter + 1):
        res = _Residuals.at(lay, state.pt, state.ev)
        if (unusable := res.unusable(state.pt)) is not None:
            state.end(unusable)
            break
        if callback is not None:
            callback(Iterate(it, res.f, res.p_inf, res.d_inf, state.mu(res), state.delta, state.mode))
        if (done := _finished(res, tol, it == max_iter, deadline)) is not None:
            state.end(done)
            break
        if state.mode is Mode.FREE and state.stuck(res):  # free mode makes no progress: monotone from now on
            state.to_monotone(res, it)
        if state.mode is Mode.FREE:
            _free_step(pb, state, res, it)
        else:
            _monotone_step(pb, state, res)
        if state.status is not None:
            break
    f, p_inf, d_inf, c_inf = (math.nan, math.inf, math.inf, math.inf) if res is None else (
        res.f, res.p_inf, res.d_inf, res.c_inf)
    return IpmResult(state.pt.y, state.status or SolverStatus.MAX_ITERATIONS, it, f, p_inf, d_inf, c_inf, state.pt,
                     state.monotone_from, tuple(state.restorations), state.detail)
