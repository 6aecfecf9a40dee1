"""The window structure shared by the interior-point method and its feasibility restoration:
where each stage's window of variables sits, the bounds that exist, points with their slacks and
multipliers, one evaluation of the stage functions, and the banded Newton matrix."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, lru_cache
from typing import Protocol

import numpy as np

from .bandsolve import NotPositiveDefinite, cholesky

SLACK_FLOOR = 1e-2  # initial slacks at least this far inside their bounds
DUAL_START_FLOOR = 1e-6  # a warm start's multipliers at least this (kept inside, off their bound 0)
DELTA_MIN, DELTA_MAX = 1e-8, 1e20  # Hessian regularisation
BOUND_RELAX = 1e-8  # IPOPT's bound_relax_factor


@dataclass(frozen=True)
class Structure:
    """Where the windows sit: window k is y[block·k : block·k + window]; the first `fixed` stay."""

    block: int
    window: int
    fixed: int

    def __post_init__(self) -> None:
        if self.block < 1 or self.window % self.block or self.fixed % self.block:
            raise ValueError(f"window {self.window} and fixed {self.fixed} must be multiples of block {self.block}")


class WindowFunctions(Protocol):
    """Evaluators over N windows Z (N, window) and parameters P (N, npar), numpy in and out:
    full(Z, P, Y, S) -> cost (N, 1), grad (N, window), d (N, rows), jac (N, rows·window, each a
    column-major rows × window block), upper (N, window·(window+1)/2: the upper triangle, column
    by column as `upper_pairs`, of the window's block of the condensed Newton matrix
    ∇²(cost + Σ Y·d) + Jᵀ·diag(S)·J), lagrangian grad (N, window: ∇(cost + Σ Y·d)); trial(Z, P)
    -> cost, d. Either may raise FloatingPointError."""

    def full(self, z: np.ndarray, p: np.ndarray, y: np.ndarray, s: np.ndarray) -> list[np.ndarray]: ...

    def trial(self, z: np.ndarray, p: np.ndarray) -> list[np.ndarray]: ...


@cache
def upper_pairs(window: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns (a <= b) of a window block's upper triangle, column by column: the order
    of the `upper` output (casadi's nonzeros of a dense upper triangle)."""
    a, b = zip(*[(a, b) for b in range(window) for a in range(b + 1)], strict=True)
    return np.array(a), np.array(b)


def upper(blocks: np.ndarray) -> np.ndarray:
    """The upper triangles (N, window·(window+1)/2) of window blocks (N, window, window)."""
    a, b = upper_pairs(blocks.shape[1])
    return blocks[:, a, b]


@dataclass(frozen=True)
class Layout:
    """Where the windows sit and which bounds exist (relaxed by BOUND_RELAX)."""

    idx: np.ndarray  # (N, window) window indices into y
    n_full: int
    n_fixed: int
    block: int
    has_l: np.ndarray  # (N, rows)
    has_u: np.ndarray
    lo: np.ndarray  # bounds with 0 where there is none
    hi: np.ndarray
    bounds: int  # the bounds that exist, on both sides

    @staticmethod
    def of(n: int, lo: np.ndarray, hi: np.ndarray, st: Structure) -> Layout:
        has_l, has_u = np.isfinite(lo), np.isfinite(hi)
        lo, hi = np.where(has_l, lo, 0.0), np.where(has_u, hi, 0.0)
        lo = np.where(has_l, lo - BOUND_RELAX * np.maximum(1.0, np.abs(lo)), 0.0)
        hi = np.where(has_u, hi + BOUND_RELAX * np.maximum(1.0, np.abs(hi)), 0.0)
        idx = st.block * np.arange(n)[:, None] + np.arange(st.window)[None, :]
        return Layout(idx, st.block * (n - 1) + st.window, st.fixed, st.block, has_l, has_u, lo, hi,
                      int(has_l.sum() + has_u.sum()))

    @property
    def window(self) -> int:
        return self.idx.shape[1]

    def scatter(self, per_window: np.ndarray) -> np.ndarray:
        """Σ_k of per-window vectors (N, window) placed at their windows: a full vector. Each
        entry's terms are summed by window position, as the strided sums beyond SCATTERED_UP_TO
        windows do (the same floats)."""
        n, b = per_window.shape[0], self.block
        if n <= SCATTERED_UP_TO:
            return np.bincount(self.idx.T.ravel(), weights=per_window.T.ravel(), minlength=self.n_full)
        out = np.zeros(self.n_full)
        for a in range(0, self.window, b):
            out[a: a + b * n].reshape(n, b)[:] += per_window[:, a: a + b]
        return out

    def free_band(self, upper_blocks: np.ndarray) -> np.ndarray:
        """The banded Newton matrix of the free variables (`banded`, then `free_band`) from the
        windows' upper triangles (N, window·(window+1)/2)."""
        return free_band(banded(self.n_full, upper_blocks, self.block), self.n_fixed)

    def violation(self, d: np.ndarray, s_l: np.ndarray, s_u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals of d − lo = s_l and hi − d = s_u (0 where there is no bound)."""
        return np.where(self.has_l, d - self.lo - s_l, 0.0), np.where(self.has_u, self.hi - d - s_u, 0.0)


@dataclass(frozen=True)
class Point:
    y: np.ndarray  # full variables
    s_l: np.ndarray  # (N, rows) slacks of the lower bounds (1 where there is none)
    s_u: np.ndarray
    lam_l: np.ndarray  # (N, rows) multipliers (0 where there is no bound)
    lam_u: np.ndarray

    def moved(self, step: Point, alpha: float, beta: float) -> Point:
        """Primal parts moved by alpha, multipliers by beta along step."""
        return Point(self.y + alpha * step.y, self.s_l + alpha * step.s_l, self.s_u + alpha * step.s_u,
                     self.lam_l + beta * step.lam_l, self.lam_u + beta * step.lam_u)


class Evaluation:
    """Values and derivatives at one point, in per-window arrays: f, grad, d, jac (N, rows,
    window), the upper triangles of the condensed Newton blocks (N, window·(window+1)/2) with the
    point's own weights Σ = λ_l/s_l + λ_u/s_u (0 on a side without a bound, whose λ is 0), and
    the Lagrangian's gradient ∇f − Jᵀ(λ_l − λ_u) (N, window)."""

    def __init__(self, fns: WindowFunctions, lay: Layout, par: np.ndarray, pt: Point) -> None:
        sig = pt.lam_l / pt.s_l + pt.lam_u / pt.s_u
        cost, self.grad, self.d, jac, self.upper, self.lagrangian_grad = fns.full(
            pt.y[lay.idx], par, pt.lam_u - pt.lam_l, sig)
        n, rows = self.d.shape
        self.f = float(cost.sum())
        self.jac = jac.reshape(n, lay.window, rows).transpose(0, 2, 1)  # (N, rows, window)


SCATTERED_UP_TO = 1000  # windows: up to this many, banded scatters the blocks in one call (faster
# below it: 3 against 65 µs over 20 windows; the strided sums over 12,000: 0.8 against 2.3 ms)


def banded(n_full: int, upper_blocks: np.ndarray, block: int) -> np.ndarray:
    """Upper banded storage (window, n_full) of Σ_k window blocks, given by their upper triangles
    (N, window·(window+1)/2, as `upper`), at stride block. Either way each entry's terms are
    summed in the same order (by triangle entry, then window), so the floats are the same."""
    n = upper_blocks.shape[0]
    w = int(round((math.sqrt(8 * upper_blocks.shape[1] + 1) - 1) / 2))
    if n <= SCATTERED_UP_TO:
        flat = _band_positions(n_full, n, w, block)
        return np.bincount(flat, weights=upper_blocks.T.ravel(), minlength=w * n_full).reshape(w, n_full)
    u = w - 1
    ab = np.zeros((w, n_full))
    for i, (a, b) in enumerate(zip(*upper_pairs(w), strict=True)):
        ab[u + a - b, b: b + block * n: block] += upper_blocks[:, i]
    return ab


@lru_cache(maxsize=16)
def _band_positions(n_full: int, n: int, w: int, block: int) -> np.ndarray:
    """The flat positions in the band (w, n_full) of each window's upper triangle entries, by
    entry then window (the order of upper_blocks.T)."""
    a, b = upper_pairs(w)
    flat = (((w - 1 + a - b) * n_full + b)[:, None] + block * np.arange(n)[None, :]).ravel()
    flat.setflags(write=False)
    return flat


def free_band(ab: np.ndarray, n_fixed: int) -> np.ndarray:
    """The band of the free variables: drop the fixed ones' rows and columns."""
    u = ab.shape[0] - 1
    out = ab[:, n_fixed:].copy()
    for j in range(min(u, out.shape[1])):  # entries of column j in the rows of fixed variables
        out[: u - j, j] = 0.0
    return out


def factorise(ab: np.ndarray, delta_last: float) -> tuple[np.ndarray | None, float]:
    """Banded Cholesky of ab + δ·I with the smallest δ of IPOPT's sequence that works; (None, δ)
    where none up to DELTA_MAX does. Only a matrix that is not positive definite is regularised:
    LAPACK's complaint of an illegal argument (a ValueError) is a bug and propagates."""
    delta = 0.0
    while delta <= DELTA_MAX:
        band = np.array(ab, order="F")  # LAPACK's order, factorised in place: one copy, not two
        band[-1] += delta
        try:
            return cholesky(band, overwrite=True), delta
        except NotPositiveDefinite:  # a NaN too where LAPACK tests for one (else it is in the factor)
            delta = max(DELTA_MIN, delta_last / 3) if delta == 0.0 else delta * 10
    return None, delta


def start_point(fns: WindowFunctions, lay: Layout, par: np.ndarray, y0: np.ndarray, mu0: float,
                duals: tuple[np.ndarray, np.ndarray] | None = None) -> Point:
    """Slacks at the constraint values pushed inside; multipliers on the central path of mu0, or
    duals (lower, upper; (N, rows) each, as a solve's point left them) where given, each at
    least DUAL_START_FLOOR: a warm start of a problem like the one they solved."""
    d0 = fns.trial(y0[lay.idx], par)[1]
    s_l = np.where(lay.has_l, np.maximum(d0 - lay.lo, SLACK_FLOOR), 1.0)
    s_u = np.where(lay.has_u, np.maximum(lay.hi - d0, SLACK_FLOOR), 1.0)
    if duals is None:
        return Point(y0.copy(), s_l, s_u, np.where(lay.has_l, mu0 / s_l, 0.0), np.where(lay.has_u, mu0 / s_u, 0.0))
    low, high = (np.maximum(d, DUAL_START_FLOOR) for d in duals)
    return Point(y0.copy(), s_l, s_u, np.where(lay.has_l, low, 0.0), np.where(lay.has_u, high, 0.0))
