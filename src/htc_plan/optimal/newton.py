"""The Newton step of the interior-point method at one point: the condensed banded system
solved for a complementarity target, the fraction-to-boundary step lengths, Mehrotra's
predictor-corrector (free mode) and the step to one barrier parameter's central path (monotone
mode), the complementarity products, and IPOPT's safeguard of the multipliers. Scaled units of
the stage functions throughout."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bandsolve import solve as banded_solve
from .windows import Evaluation, Layout, Point

TAU_MIN = 0.99  # fraction-to-boundary
KAPPA_SIGMA = 1e10  # IPOPT's safeguard: products s·λ within [μ/κ, κ·μ]
SIGMA_INFEASIBLE = 0.1  # least centring while the constraints are violated


def _to_boundary(v: np.ndarray, dv: np.ndarray, tau: float) -> float:
    """Largest step in (0, 1] keeping v + α·dv >= (1 − τ)·v, for v > 0 where dv may be non-zero
    (slacks: 1 where there is no bound; multipliers: divided by `_nonzero`, see max_steps)."""
    ratio = float((dv / v).min())
    return min(1.0, -tau / ratio) if ratio < 0 else 1.0


def _nonzero(lam: np.ndarray, has: np.ndarray) -> np.ndarray:
    """Multipliers with 1 on a side without a bound, where λ and its step are 0 (Point's invariant):
    the divisor of _to_boundary, whose ratio is then 0 there."""
    return np.where(has, lam, 1.0)


class NewtonSystem:
    """The condensed Newton system at one point, solved for any complementarity target."""

    def __init__(self, lay: Layout, ev: Evaluation, pt: Point, chol: np.ndarray,
                 residuals: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        """residuals: the violations r_l, r_u (lay.violation) and the dual residual at pt."""
        self.lay, self.ev, self.pt, self.chol = lay, ev, pt, chol
        self.r_l, self.r_u, self.r_d = residuals
        self._lam: tuple[np.ndarray, np.ndarray] | None = None

    def step(self, rc_l: np.ndarray, rc_u: np.ndarray) -> Point:
        """The step for complementarity residuals rc (s·λ − target) on each side."""
        lay, ev, pt = self.lay, self.ev, self.pt
        q = (np.where(lay.has_l, -(rc_l + pt.lam_l * self.r_l) / pt.s_l, 0.0)
             + np.where(lay.has_u, (rc_u + pt.lam_u * self.r_u) / pt.s_u, 0.0))
        rhs = -self.r_d + lay.scatter(np.einsum("kri,kr->ki", ev.jac, q))[lay.n_fixed:]
        dy = np.zeros(lay.n_full)
        dy[lay.n_fixed:] = banded_solve(self.chol, rhs)
        jdy = np.einsum("kri,ki->kr", ev.jac, dy[lay.idx])
        ds_l = np.where(lay.has_l, self.r_l + jdy, 0.0)
        ds_u = np.where(lay.has_u, self.r_u - jdy, 0.0)
        # divided by s, not multiplied by 1/s: one rounding (a 1e10-scaled QP took 45 iterations, not 22)
        dl_l = np.where(lay.has_l, -(rc_l + pt.lam_l * ds_l) / pt.s_l, 0.0)
        dl_u = np.where(lay.has_u, -(rc_u + pt.lam_u * ds_u) / pt.s_u, 0.0)
        return Point(dy, ds_l, ds_u, dl_l, dl_u)

    def max_steps(self, st: Point, tau: float) -> tuple[float, float]:
        """Fraction-to-boundary step lengths of the primal (slacks) and dual (multipliers) parts."""
        pt = self.pt
        if self._lam is None:  # the multipliers as divisors, once for the predictor and corrector
            self._lam = (_nonzero(pt.lam_l, self.lay.has_l), _nonzero(pt.lam_u, self.lay.has_u))
        ap = min(_to_boundary(pt.s_l, st.s_l, tau), _to_boundary(pt.s_u, st.s_u, tau))
        ad = min(_to_boundary(self._lam[0], st.lam_l, tau), _to_boundary(self._lam[1], st.lam_u, tau))
        return ap, ad


def dual_residual(lay: Layout, ev: Evaluation) -> np.ndarray:
    """∇f − Jᵀ(λ_l − λ_u) on the free variables, at the point ev was evaluated at."""
    return lay.scatter(ev.lagrangian_grad)[lay.n_fixed:]


@dataclass(frozen=True)
class Complementarity:
    """The products s·λ of the bounds that exist (a side without a bound has λ = 0, product 0)."""

    mean: float
    largest: float

    @staticmethod
    def at(lay: Layout, pt: Point) -> Complementarity:
        if not lay.bounds:
            return Complementarity(0.0, 0.0)
        p_l, p_u = pt.s_l * pt.lam_l, pt.s_u * pt.lam_u
        return Complementarity(float(p_l.sum() + p_u.sum()) / lay.bounds, float(np.maximum(p_l, p_u).max()))

    @staticmethod
    def mean_after(lay: Layout, pt: Point, step: Point, alpha: float, beta: float) -> float:
        """The mean product at pt.moved(step, alpha, beta), without moving the rest of the point."""
        if not lay.bounds:
            return 0.0
        p_l = (pt.s_l + alpha * step.s_l) * (pt.lam_l + beta * step.lam_l)
        p_u = (pt.s_u + alpha * step.s_u) * (pt.lam_u + beta * step.lam_u)
        return float(p_l.sum() + p_u.sum()) / lay.bounds

    @staticmethod
    def off(lay: Layout, pt: Point, mu: float) -> float:
        """The largest |s·λ − μ| over the bounds that exist."""
        def side(has: np.ndarray, s: np.ndarray, lam: np.ndarray) -> float:
            return float(np.where(has, np.abs(s * lam - mu), 0.0).max())

        return max(side(lay.has_l, pt.s_l, pt.lam_l), side(lay.has_u, pt.s_u, pt.lam_u)) if lay.bounds else 0.0


def safeguarded(lay: Layout, pt: Point, mu: float) -> Point:
    """IPOPT's safeguard: multipliers within [μ/(κ·s), κ·μ/s] so that Σ = λ/s stays near μ/s².
    Where every product s·λ is inside [μ/κ, κ·μ] by more than round-off, clipping changes nothing
    and pt is returned as it is (the products are one multiplication, the bounds two divisions)."""
    def inside(lam: np.ndarray, s: np.ndarray, has: np.ndarray) -> bool:
        product = np.where(has, s * lam, mu)
        return bool(product.min() > mu / KAPPA_SIGMA * (1 + 1e-9) and product.max() < KAPPA_SIGMA * mu * (1 - 1e-9))

    def clip(lam: np.ndarray, s: np.ndarray, has: np.ndarray) -> np.ndarray:
        return np.where(has, np.clip(lam, mu / (KAPPA_SIGMA * s), KAPPA_SIGMA * mu / s), 0.0)

    if not lay.bounds or (inside(pt.lam_l, pt.s_l, lay.has_l) and inside(pt.lam_u, pt.s_u, lay.has_u)):
        return pt
    return Point(pt.y, pt.s_l, pt.s_u, clip(pt.lam_l, pt.s_l, lay.has_l), clip(pt.lam_u, pt.s_u, lay.has_u))



def predictor_corrector(nt: NewtonSystem, mu: float, tol: float, infeasible: bool
                         ) -> tuple[Point, float, float, float]:
    """Mehrotra's step: the affine-scaling predictor sets the centring of the corrector (at least
    SIGMA_INFEASIBLE while the constraints are violated, so slacks do not reach their bounds
    before the constraints hold). Returns the step, its barrier target and its primal and dual
    fraction-to-boundary lengths."""
    lay, pt = nt.lay, nt.pt
    sl, su = pt.s_l * pt.lam_l, pt.s_u * pt.lam_u
    aff = nt.step(sl, su)
    ap, ad = nt.max_steps(aff, 1.0)
    mu_aff = Complementarity.mean_after(lay, pt, aff, ap, ad)
    sigma = max(min(1.0, (mu_aff / mu) ** 3) if mu > 0 else 0.0, SIGMA_INFEASIBLE if infeasible else 0.0)
    target = max(sigma * mu, tol / 10)
    st = nt.step(sl + aff.s_l * aff.lam_l - target, su + aff.s_u * aff.lam_u - target)
    ap, ad = nt.max_steps(st, max(TAU_MIN, 1.0 - mu))
    return st, target, ap, ad


def centring_step(nt: NewtonSystem, mu: float) -> tuple[Point, float, float, float]:
    """The Newton step to the central path of the fixed barrier parameter mu (monotone mode), as
    predictor_corrector returns its step: the step, its target mu and its step lengths."""
    pt = nt.pt
    st = nt.step(pt.s_l * pt.lam_l - mu, pt.s_u * pt.lam_u - mu)
    ap, ad = nt.max_steps(st, max(TAU_MIN, 1.0 - mu))
    return st, mu, ap, ad
