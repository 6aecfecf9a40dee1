"""Feasibility restoration of the interior-point method (IPOPT's idea, in its simplest form):
Gauss-Newton steps on the rows' squared violation, banded like the Newton steps."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..model.status import SolverStatus
from .bandsolve import NotPositiveDefinite, cholesky, solve
from .windows import Evaluation, Layout, Point, WindowFunctions, start_point, upper

ARMIJO = 1e-4
MAX_BACKTRACKS = 30
STEP_MAX = 2.0  # longest step of the scaled variables
INFEASIBLE = 1e-3  # a scaled violation beyond this is a broken row
STATIONARY = 1e-6  # a violation whose gradient is below this share of it cannot be reduced: infeasible
RESTORE_ITERATIONS, RESTORE_MARGIN, RESTORE_DELTA = 50, 1e-3, 1e-10


def violation(lay: Layout, d: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Signed violation of the rows (N, rows): d − hi above, d − lo below, 0 inside [lo, hi]
    narrowed by margin on each side (no more than to its middle)."""
    half = np.where(lay.has_l & lay.has_u, (lay.hi - lay.lo) / 2, np.inf)
    m = np.minimum(margin, half)
    low = np.where(lay.has_l, lay.lo + m, -np.inf)
    high = np.where(lay.has_u, lay.hi - m, np.inf)
    return d - np.clip(d, low, high)


@dataclass(frozen=True)
class Restoration:
    """How a feasibility restoration ended: succeeded, at a point inside every row with the
    functions evaluated there, or failed, with a status and the reason in words."""

    iterations: int  # Gauss-Newton steps taken
    point: Point | None = None  # where it succeeded: slacks at the rows, multipliers on μ's central path
    evaluation: Evaluation | None = None  # the functions at point
    status: SolverStatus | None = None  # where it failed: INFEASIBLE or LINE_SEARCH_FAILED
    reason: str = ""

    @property
    def succeeded(self) -> bool:
        return self.status is None


def restore(fns: WindowFunctions, lay: Layout, par: np.ndarray, pt: Point, mu: float,
            deadline: float = math.inf) -> Restoration:
    """Feasibility restoration (IPOPT's idea, in its simplest form): Gauss-Newton steps on the
    squared violation ½‖v(y)‖² of the rows narrowed by RESTORE_MARGIN, each one banded solve like
    the Newton steps, with a backtracking line search. Succeeds at a point inside every row (slacks
    at the rows, multipliers on the central path of mu); fails INFEASIBLE where the violation stops
    at a stationary point without reaching zero (the rows cannot all hold near here), else
    LINE_SEARCH_FAILED; TIME_LIMIT where deadline (time.perf_counter()'s s) passes first."""
    y, steps = pt.y.copy(), 0

    def failed(status: SolverStatus, reason: str) -> Restoration:
        return Restoration(steps, status=status, reason=f"restoration: {reason}")

    try:
        cost, d = fns.trial(y[lay.idx], par)
        for steps in range(RESTORE_ITERATIONS):
            if time.perf_counter() > deadline:
                return failed(SolverStatus.TIME_LIMIT, f"the deadline passed after {steps} steps")
            v = violation(lay, d, RESTORE_MARGIN)
            phi = 0.5 * float((v * v).sum())
            if phi == 0.0:
                fresh = start_point(fns, lay, par, y, mu)
                return Restoration(steps, fresh, Evaluation(fns, lay, par, fresh))
            ev = Evaluation(fns, lay, par, Point(y, pt.s_l, pt.s_u, np.zeros_like(pt.lam_l), np.zeros_like(pt.lam_u)))
            active = (v != 0).astype(float)
            grad = lay.scatter(np.einsum("kri,kr->ki", ev.jac, v))[lay.n_fixed:]
            slope_max = float(np.abs(grad).max(initial=0.0))
            if slope_max <= STATIONARY * float(np.abs(v).max()):
                broken = float(np.abs(violation(lay, d)).max(initial=0.0))  # beyond the true bounds
                where = f"the violation stops at {broken:.2e} (its gradient {slope_max:.1e})"
                return (failed(SolverStatus.INFEASIBLE, f"{where}: the rows cannot all hold near here")
                        if broken > INFEASIBLE else failed(SolverStatus.LINE_SEARCH_FAILED, where))
            # Gauss-Newton: JᵀJ of the broken rows
            blocks = np.matmul(ev.jac.transpose(0, 2, 1), ev.jac * active[:, :, None])
            ab = lay.free_band(upper(blocks))
            ab[-1] += RESTORE_DELTA * max(1.0, float(ab[-1].max(initial=0.0)))
            dy = np.zeros(lay.n_full)
            dy[lay.n_fixed:] = solve(cholesky(ab), -grad)
            dy *= min(1.0, STEP_MAX / max(float(np.abs(dy).max(initial=0.0)), 1e-300))
            slope, alpha = float(grad @ dy[lay.n_fixed:]), 1.0
            for _ in range(MAX_BACKTRACKS):
                trial = fns.trial((y + alpha * dy)[lay.idx], par)[1]
                v_t = violation(lay, trial, RESTORE_MARGIN)
                if np.all(np.isfinite(v_t)) and 0.5 * float((v_t * v_t).sum()) <= phi + ARMIJO * alpha * slope:
                    break
                alpha *= 0.5
            else:
                return failed(SolverStatus.LINE_SEARCH_FAILED, f"no step reduces the violation {phi:.2e}")
            y, d = y + alpha * dy, trial
        steps = RESTORE_ITERATIONS
    except FloatingPointError as exc:
        return failed(SolverStatus.LINE_SEARCH_FAILED, f"the functions failed ({exc})")
    except NotPositiveDefinite:
        return failed(SolverStatus.LINE_SEARCH_FAILED, "its Gauss-Newton matrix is not positive definite")
    return failed(SolverStatus.LINE_SEARCH_FAILED, f"rows still broken after {steps} steps")
