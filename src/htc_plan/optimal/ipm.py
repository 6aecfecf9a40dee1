"""A primal-dual interior-point method for NLPs whose terms each see one window of variables.

Problem: minimise Σ_k f_k(z_k) subject to lo <= d_k(z_k) <= hi, where z_k = y[b·k : b·k + 3b] is
the k-th window of the variable vector y and the first 2b variables are fixed. With slacks on
every finite bound and the slacks and multipliers eliminated, each Newton step is one symmetric
banded system (half-bandwidth 3b − 1) solved by banded Cholesky in O(N); a failed factorisation
means the Hessian is not convex there, and it is regularised as IPOPT does (δ·I, δ raised until
it factorises). Mehrotra's predictor-corrector sets the barrier parameter; steps keep a fraction
of the distance to the bounds and pass IPOPT's filter on (constraint violation, objective).
Units: whatever the stage functions use (spline scales everything to O(1)).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError, cho_solve_banded, cholesky_banded

from .spline import NB, WINDOW, StageFunctions

TAU_MIN = 0.99  # fraction-to-boundary
ARMIJO = 1e-4
GAMMA_THETA, GAMMA_F = 1e-5, 1e-8  # filter margins (IPOPT's defaults)
MAX_BACKTRACKS = 30
SLACK_FLOOR = 1e-2  # initial slacks at least this far inside their bounds
DELTA_MIN, DELTA_MAX = 1e-8, 1e20 # Hessian regularisation
KAPPA_SIGMA = 1e10
DIVERGING = 1e12  # a barrier parameter or a scaled variable beyond this ends the solve
SIGMA_INFEASIBLE, INFEASIBLE = 0.1, 1e-3  # least centring while some scaled residual exceeds INFEASIBLE
STEP_MAX, STEP_TRIES, DELTA_STEP = 2.0, 8, 1e-4  # longest step (scaled variables) before regularising


@dataclass(frozen=True)
class IpmResult:
    """What the solver hands back: the full variable vector and how it got there."""

    y: np.ndarray
    success: bool
    status: str
    iterations: int
    objective: float
    primal_infeasibility: float
    dual_infeasibility: float
    complementarity: float


@dataclass(frozen=True)
class _Layout:
    """Where the windows sit and which bounds exist."""

    idx: np.ndarray  # (N, 3b) window indices into y
    n_full: int
    n_fixed: int
    has_l: np.ndarray  # (N, rows)
    has_u: np.ndarray
    lo: np.ndarray  # bounds with 0 where there is none
    hi: np.ndarray

    @staticmethod
    def of(n: int, lo: np.ndarray, hi: np.ndarray) -> _Layout:
        has_l, has_u = np.isfinite(lo), np.isfinite(hi)
        return _Layout(NB * np.arange(n)[:, None] + np.arange(WINDOW)[None, :], NB * (n + 2), 2 * NB,
                       has_l, has_u, np.where(has_l, lo, 0.0), np.where(has_u, hi, 0.0))

    def scatter(self, per_window: np.ndarray) -> np.ndarray:
        """Σ_k of per-window vectors (N, 3b) placed at their windows: a full vector."""
        out = np.zeros(self.n_full)
        n = per_window.shape[0]
        for a in range(3):
            out[NB * a: NB * a + NB * n] += per_window[:, NB * a: NB * a + NB].ravel()
        return out

    def violation(self, d: np.ndarray, s_l: np.ndarray, s_u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals of d − lo = s_l and hi − d = s_u (0 where there is no bound)."""
        return np.where(self.has_l, d - self.lo - s_l, 0.0), np.where(self.has_u, self.hi - d - s_u, 0.0)


@dataclass(frozen=True)
class _Point:
    y: np.ndarray  # full variables
    s_l: np.ndarray  # (N, rows) slacks of the lower bounds (1 where there is none)
    s_u: np.ndarray
    lam_l: np.ndarray  # (N, rows) multipliers (0 where there is no bound)
    lam_u: np.ndarray

    def moved(self, step: _Point, alpha: float, beta: float) -> _Point:
        """Primal parts moved by alpha, multipliers by beta along step."""
        return _Point(self.y + alpha * step.y, self.s_l + alpha * step.s_l, self.s_u + alpha * step.s_u,
                      self.lam_l + beta * step.lam_l, self.lam_u + beta * step.lam_u)


class _Eval:
    """Values and derivatives at one point, in per-interval arrays."""

    def __init__(self, fns: StageFunctions, lay: _Layout, par: np.ndarray, pt: _Point) -> None:
        cost, self.grad, self.d, jac, hess = fns.full(pt.y[lay.idx], par, pt.lam_u - pt.lam_l)
        n, rows = self.d.shape
        self.f = float(cost.sum())
        self.jac = jac.reshape(n, WINDOW, rows).transpose(0, 2, 1)  # (N, rows, 3b)
        self.hess = hess.reshape(n, WINDOW, WINDOW)  # of f − Σ (λ_l − λ_u)·d


def _banded(n_full: int, blocks: np.ndarray) -> np.ndarray:
    """Upper banded storage (3b, n_full) of Σ_k window blocks (N, 3b, 3b)."""
    u = WINDOW - 1
    ab = np.zeros((WINDOW, n_full))
    n = blocks.shape[0]
    for a in range(WINDOW):
        for b in range(a, WINDOW):
            ab[u + a - b, b: b + NB * n: NB] += blocks[:, a, b]
    return ab


def _free_band(ab: np.ndarray, n_fixed: int) -> np.ndarray:
    """The band of the free variables: drop the fixed ones' rows and columns."""
    u = WINDOW - 1
    out = ab[:, n_fixed:].copy()
    for j in range(min(u, out.shape[1])):  # entries of column j in the rows of fixed variables
        out[: u - j, j] = 0.0
    return out


def _factorise(ab: np.ndarray, delta_last: float, floor: float = 0.0) -> tuple[np.ndarray | None, float]:
    """Banded Cholesky of ab + δ·I with the smallest δ >= floor of IPOPT's sequence that works."""
    delta = floor
    while delta <= DELTA_MAX:
        band = ab.copy()
        band[-1] += delta
        try:
            return cholesky_banded(band, lower=False, check_finite=False), delta
        except LinAlgError:
            delta = max(DELTA_MIN, delta_last / 3, floor) if delta == 0.0 else delta * 10
    return None, delta


def _to_boundary(v: np.ndarray, dv: np.ndarray, tau: float) -> float:
    """Largest step in (0, 1] keeping v + α·dv >= (1 − τ)·v (entries without a bound have dv = 0)."""
    ratio = float(np.divide(dv, v, out=np.zeros_like(dv), where=v != 0).min())
    return min(1.0, -tau / ratio) if ratio < 0 else 1.0


class _Newton:
    """The condensed Newton system at one point, solved for any complementarity target."""

    def __init__(self, lay: _Layout, ev: _Eval, pt: _Point, chol: np.ndarray,
                 residuals: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        """residuals: the violations r_l, r_u (lay.violation) and the dual residual at pt."""
        self.lay, self.ev, self.pt, self.chol = lay, ev, pt, chol
        self.r_l, self.r_u, self.r_d = residuals

    def step(self, rc_l: np.ndarray, rc_u: np.ndarray) -> _Point:
        """The step for complementarity residuals rc (s·λ − target) on each side."""
        lay, ev, pt = self.lay, self.ev, self.pt
        q = (np.where(lay.has_l, -(rc_l + pt.lam_l * self.r_l) / pt.s_l, 0.0)
             + np.where(lay.has_u, (rc_u + pt.lam_u * self.r_u) / pt.s_u, 0.0))
        rhs = -self.r_d + lay.scatter(np.einsum("kri,kr->ki", ev.jac, q))[lay.n_fixed:]
        dy = np.zeros(lay.n_full)
        dy[lay.n_fixed:] = cho_solve_banded((self.chol, False), rhs, check_finite=False)
        jdy = np.einsum("kri,ki->kr", ev.jac, dy[lay.idx])
        ds_l = np.where(lay.has_l, self.r_l + jdy, 0.0)
        ds_u = np.where(lay.has_u, self.r_u - jdy, 0.0)
        dl_l = np.where(lay.has_l, -(rc_l + pt.lam_l * ds_l) / pt.s_l, 0.0)
        dl_u = np.where(lay.has_u, -(rc_u + pt.lam_u * ds_u) / pt.s_u, 0.0)
        return _Point(dy, ds_l, ds_u, dl_l, dl_u)

    def max_steps(self, st: _Point, tau: float) -> tuple[float, float]:
        """Fraction-to-boundary step lengths of the primal (slacks) and dual (multipliers) parts."""
        pt = self.pt
        ap = min(_to_boundary(pt.s_l, st.s_l, tau), _to_boundary(pt.s_u, st.s_u, tau))
        ad = min(_to_boundary(pt.lam_l, st.lam_l, tau), _to_boundary(pt.lam_u, st.lam_u, tau))
        return ap, ad


def dual_residual(lay: _Layout, ev: _Eval, pt: _Point) -> np.ndarray:
    """∇f − Jᵀ(λ_l − λ_u) on the free variables."""
    return lay.scatter(ev.grad - np.einsum("kri,kr->ki", ev.jac, pt.lam_l - pt.lam_u))[lay.n_fixed:]


def _complementarity(lay: _Layout, pt: _Point) -> np.ndarray:
    return np.concatenate([(pt.s_l * pt.lam_l)[lay.has_l], (pt.s_u * pt.lam_u)[lay.has_u]])


def _start(fns: StageFunctions, lay: _Layout, par: np.ndarray, y0: np.ndarray, mu0: float) -> _Point:
    """Slacks at the constraint values pushed inside, multipliers on the central path of mu0."""
    d0 = fns.trial(y0[lay.idx], par)[1]
    s_l = np.where(lay.has_l, np.maximum(d0 - lay.lo, SLACK_FLOOR), 1.0)
    s_u = np.where(lay.has_u, np.maximum(lay.hi - d0, SLACK_FLOOR), 1.0)
    return _Point(y0.copy(), s_l, s_u, np.where(lay.has_l, mu0 / s_l, 0.0), np.where(lay.has_u, mu0 / s_u, 0.0))


def _safeguarded(lay: _Layout, pt: _Point, mu: float) -> _Point:
    """IPOPT's safeguard: multipliers within [μ/(κ·s), κ·μ/s] so that Σ = λ/s stays near μ/s²."""
    def clip(lam: np.ndarray, s: np.ndarray, has: np.ndarray) -> np.ndarray:
        return np.where(has, np.clip(lam, mu / (KAPPA_SIGMA * s), KAPPA_SIGMA * mu / s), 0.0)

    return _Point(pt.y, pt.s_l, pt.s_u, clip(pt.lam_l, pt.s_l, lay.has_l), clip(pt.lam_u, pt.s_u, lay.has_u))


def _barrier(lay: _Layout, f: float, s_l: np.ndarray, s_u: np.ndarray, mu: float) -> float:
    """The barrier objective f − μ·Σ log s over the bounds that exist."""
    return f - mu * float(np.log(s_l[lay.has_l]).sum() + np.log(s_u[lay.has_u]).sum())


class _Filter:
    """IPOPT's filter line search on (θ = ‖r_p‖₁, barrier objective φ_μ); its entries hold for one
    barrier parameter and are dropped when it changes."""

    def __init__(self) -> None:
        self.entries: list[tuple[float, float]] = []
        self.mu = math.nan
        self.theta_max: float | None = None

    def search(self, fns: StageFunctions, lay: _Layout, par: np.ndarray, nt: _Newton, st: _Point,
               alpha: float, mu: float) -> float | None:
        """The accepted primal step length along st from at most alpha, or None."""
        pt = nt.pt
        if mu != self.mu:
            self.entries, self.mu = [], mu
        phi0 = _barrier(lay, nt.ev.f, pt.s_l, pt.s_u, mu)
        theta0 = float(np.abs(nt.r_l).sum() + np.abs(nt.r_u).sum())
        if self.theta_max is None:
            self.theta_max = 1e4 * max(1.0, theta0)
        slope = float(np.dot(lay.scatter(nt.ev.grad), st.y)) - mu * float(
            (st.s_l[lay.has_l] / pt.s_l[lay.has_l]).sum() + (st.s_u[lay.has_u] / pt.s_u[lay.has_u]).sum())
        for _ in range(MAX_BACKTRACKS):
            s_l, s_u = pt.s_l + alpha * st.s_l, pt.s_u + alpha * st.s_u
            cost, d = fns.trial((pt.y + alpha * st.y)[lay.idx], par)
            phi = _barrier(lay, float(cost.sum()), s_l, s_u, mu)
            r_l, r_u = lay.violation(d, s_l, s_u)
            theta = float(np.abs(r_l).sum() + np.abs(r_u).sum())
            if (math.isfinite(phi) and math.isfinite(theta) and theta <= self.theta_max
                    and all(theta < th or phi < ph for th, ph in self.entries)):
                f_type = slope < 0 and (theta0 == 0 or math.log(alpha) + 2.3 * math.log(-slope)
                                        > 1.1 * math.log(theta0))  # α·(−slope)^2.3 > θ^1.1
                if f_type and phi <= phi0 + ARMIJO * alpha * slope:
                    return alpha
                if not f_type and (theta <= (1 - GAMMA_THETA) * theta0 or phi <= phi0 - GAMMA_F * theta0):
                    self.entries.append(((1 - GAMMA_THETA) * theta0, phi0 - GAMMA_F * theta0))
                    return alpha
            alpha *= 0.5
        return None


def _predictor_corrector(nt: _Newton, m: int, mu: float, tol: float, infeasible: bool
                         ) -> tuple[_Point, float, float, float]:
    """Mehrotra's step: the affine-scaling predictor sets the centring of the corrector (at least
    SIGMA_INFEASIBLE while the constraints are violated, so slacks do not reach their bounds
    before the constraints hold). Returns the step, its barrier target and its primal and dual
    fraction-to-boundary lengths."""
    lay, pt = nt.lay, nt.pt
    sl, su = pt.s_l * pt.lam_l, pt.s_u * pt.lam_u
    aff = nt.step(sl, su)
    ap, ad = nt.max_steps(aff, 1.0)
    mu_aff = float(_complementarity(lay, pt.moved(aff, ap, ad)).sum()) / max(m, 1)
    sigma = max(min(1.0, (mu_aff / mu) ** 3) if mu > 0 else 0.0, SIGMA_INFEASIBLE if infeasible else 0.0)
    target = max(sigma * mu, tol / 10)
    st = nt.step(sl + aff.s_l * aff.lam_l - target, su + aff.s_u * aff.lam_u - target)
    ap, ad = nt.max_steps(st, max(TAU_MIN, 1.0 - mu))
    return st, target, ap, ad


def solve(fns: StageFunctions, par: np.ndarray, y0: np.ndarray, lo: np.ndarray, hi: np.ndarray,
          max_iter: int = 200, tol: float = 1e-10, mu0: float = 1e-3, deadline: float = math.inf,
          on_iteration: Callable[[int, float], None] | None = None, verbose: bool = False) -> IpmResult:
    """Solve from y0 (full vector; its first 2·NB entries stay fixed) with bounds lo, hi (N, rows).

    Converged when the constraint residual is below 10·tol, the dual residual below 100·tol and
    every complementarity product below tol (all in the stage functions' scaled units)."""
    lay = _Layout.of(par.shape[0], lo, hi)
    pt = _start(fns, lay, par, y0, mu0)
    ev = _Eval(fns, lay, par, pt)
    filt = _Filter()
    delta = 0.0
    status, it, p_inf, d_inf, c_inf = "Maximum_Iterations_Exceeded", 0, math.inf, math.inf, math.inf
    for it in range(max_iter + 1):
        r_l, r_u = lay.violation(ev.d, pt.s_l, pt.s_u)
        r_d = dual_residual(lay, ev, pt)
        comp = _complementarity(lay, pt)
        mu = float(comp.mean()) if comp.size else 0.0
        p_inf = float(max(np.abs(r_l).max(), np.abs(r_u).max()))
        d_inf = float(np.abs(r_d).max())
        c_inf = float(comp.max()) if comp.size else 0.0
        if not all(map(math.isfinite, (ev.f, p_inf, d_inf, c_inf))):
            status = "Invalid_Number_Detected"
            break
        if mu > DIVERGING or np.abs(pt.y).max() > DIVERGING:
            status = "Diverging_Iterates"
            break
        if verbose:
            print(f"{it:4d}  f {ev.f:.8e}  pr {p_inf:.2e}  du {d_inf:.2e}  mu {mu:.2e}  δ {delta:.1e}")
        if on_iteration is not None:
            on_iteration(it, ev.f)
        if p_inf <= 10 * tol and d_inf <= 100 * tol and c_inf <= tol:
            status = "Solve_Succeeded"
            break
        if it == max_iter:
            break
        if time.perf_counter() > deadline:
            status = "Maximum_WallTime_Exceeded"
            break
        sig = np.where(lay.has_l, pt.lam_l / pt.s_l, 0.0) + np.where(lay.has_u, pt.lam_u / pt.s_u, 0.0)
        blocks = ev.hess + np.matmul(ev.jac.transpose(0, 2, 1), ev.jac * sig[:, :, None])
        ab = _free_band(_banded(lay.n_full, blocks), lay.n_fixed)
        floor = 0.0
        for _ in range(STEP_TRIES):  # a step far beyond the scaled unit: regularise towards gradient steps
            chol, delta = _factorise(ab, delta, floor)
            if chol is None:
                break
            nt = _Newton(lay, ev, pt, chol, (r_l, r_u, r_d))
            st, target, ap, ad = _predictor_corrector(nt, comp.size, mu, tol, p_inf > INFEASIBLE)
            if np.abs(st.y).max() <= STEP_MAX:
                break
            floor = max(10 * delta, DELTA_STEP)
        if chol is None:
            status = "Regularisation_Failed"
            break
        alpha = filt.search(fns, lay, par, nt, st, ap, target)
        if alpha is None:
            status = "Line_Search_Failed"
            break
        if verbose:
            print(f"      step {alpha:.2e} of {ap:.2e}, dual {ad:.2e}, barrier target {target:.1e}")
        pt = _safeguarded(lay, pt.moved(st, alpha, ad), target)
        ev = _Eval(fns, lay, par, pt)
    return IpmResult(pt.y, status == "Solve_Succeeded", status, it, ev.f, p_inf, d_inf, c_inf)
