"""The banded interior-point method on its own, on small window problems with known answers.

Each problem has block 1, window 3 and the first two variables fixed: y = (y0, y1, y2, ..., yN+1),
window k = (y_k, y_k+1, y_k+2), and its terms act on the window's last (free) entry v = z[2].
"""

import math

import casadi as ca
import numpy as np
import pytest

from htc_plan.model.status import SolverStatus
from htc_plan.optimal import ipm, linesearch, newton
from htc_plan.optimal.spline import Buffered, StageFunctions

ST = ipm.Structure(block=1, window=3, fixed=2)


def functions(n, cost, rows, npar=1):
    """WindowFunctions from casadi expressions cost(z, p) and rows(z, p) (a list)."""
    z, p = ca.SX.sym("z", 3), ca.SX.sym("p", npar)
    c, d = cost(z, p), ca.vertcat(*rows(z, p))
    y, s = ca.SX.sym("y", d.shape[0]), ca.SX.sym("s", d.shape[0])
    jac = ca.jacobian(d, z)
    block = ca.triu(ca.densify(ca.hessian(c + ca.dot(y, d), z)[0] + ca.mtimes(jac.T, ca.mtimes(ca.diag(s), jac))))
    full = ca.Function("f", [z, p, y, s], [c, ca.gradient(c, z), d, ca.vec(ca.densify(jac)), block.nz[:],
                                           ca.densify(ca.gradient(c + ca.dot(y, d), z))])
    return StageFunctions(Buffered(full, n), Buffered(ca.Function("t", [z, p], [c, d]), n))


def bounds(n, *pairs):
    lo = np.tile([a for a, _ in pairs], (n, 1)).astype(float)
    hi = np.tile([b for _, b in pairs], (n, 1)).astype(float)
    return lo, hi


def test_convex_qp_with_active_bounds():
    """min Σ (v − p)² subject to −1 <= v <= 1: the answer is p clipped into [−1, 1]."""
    n = 12
    p = np.linspace(-2.5, 2.5, n)[:, None]
    fns = functions(n, lambda z, q: (z[2] - q[0]) ** 2, lambda z, q: [z[2]])
    res = ipm.solve(fns, p, np.zeros(n + 2), *bounds(n, (-1.0, 1.0)), ST)
    assert res.status is SolverStatus.SUCCEEDED
    assert np.allclose(res.y[2:], np.clip(p[:, 0], -1, 1), atol=1e-7)
    assert res.objective == pytest.approx(float(np.sum((np.clip(p, -1, 1) - p) ** 2)), rel=1e-7)


def test_a_solve_started_at_a_nearby_problems_multipliers_takes_fewer_iterations():
    """duals: the same clipped QP with p moved by 0.01, started from the first solve's point and
    multipliers, converges to the same answer in fewer iterations than from its point alone (on
    the central path of mu0); the multipliers start at least DUAL_START_FLOOR, 0 without a bound."""
    from htc_plan.optimal import windows

    n = 12
    p = np.linspace(-2.5, 2.5, n)[:, None]
    fns = functions(n, lambda z, q: (z[2] - q[0]) ** 2, lambda z, q: [z[2]])
    lo, hi = bounds(n, (-1.0, 1.0))
    first = ipm.solve(fns, p, np.zeros(n + 2), lo, hi, ST)
    moved = p + 0.01
    cold = ipm.solve(fns, moved, first.y, lo, hi, ST)
    warm = ipm.solve(fns, moved, first.y, lo, hi, ST, duals=(first.point.lam_l, first.point.lam_u))
    for res in (cold, warm):
        assert res.status is SolverStatus.SUCCEEDED
        assert np.allclose(res.y[2:], np.clip(moved[:, 0], -1, 1), atol=1e-7)
    assert warm.iterations < cold.iterations, (warm.iterations, cold.iterations)
    lay = windows.Layout.of(n, lo, np.full_like(hi, np.inf), ST)
    zeros = np.zeros((n, 1))
    pt = windows.start_point(fns, lay, p, first.y, 1e-3, (zeros, zeros + 5.0))
    assert np.all(pt.lam_l == windows.DUAL_START_FLOOR) and np.all(pt.lam_u == 0.0)


def test_each_iterate_the_callback_sees_carries_the_objective_and_the_residuals_of_its_point():
    """The callback's Iterate: its iteration number, and the objective, primal and dual residuals
    of the point it reports; the last one is the point the solve ends at."""
    n = 12
    p = np.linspace(-2.5, 2.5, n)[:, None]
    fns = functions(n, lambda z, q: (z[2] - q[0]) ** 2, lambda z, q: [z[2]])
    seen = []
    res = ipm.solve(fns, p, np.zeros(n + 2), *bounds(n, (-1.0, 1.0)), ST, callback=seen.append)
    assert [it.iteration for it in seen] == list(range(res.iterations + 1))
    last = seen[-1]
    assert last.objective == res.objective and last.primal == res.primal_infeasibility
    assert last.dual == res.dual_infeasibility
    assert seen[0].objective == pytest.approx(float(np.sum(p**2)))  # from y = 0: Σ p²
    assert all(isinstance(x, float) for it in seen for x in (it.objective, it.primal, it.dual))


def test_non_convex_double_well_reaches_its_local_minimum():
    """min Σ (v² − 1)² from v = 0.2, where the Hessian is negative (−4 at v = 0): the method
    must regularise (the iterates report the δ it added), and it ends in the nearer minimum v = 1
    (sign kept), objective 0."""
    n = 5
    fns = functions(n, lambda z, q: (z[2] ** 2 - 1) ** 2, lambda z, q: [z[2]])
    seen = []
    res = ipm.solve(fns, np.zeros((n, 1)), np.full(n + 2, 0.2), *bounds(n, (-10.0, 10.0)), ST, callback=seen.append)
    assert res.status is SolverStatus.SUCCEEDED
    assert all(isinstance(it.delta, float) and it.delta >= 0 for it in seen) and max(it.delta for it in seen) > 0
    assert np.allclose(res.y[2:], 1.0, atol=1e-6) and res.objective < 1e-12


def test_a_row_with_equal_bounds_is_an_equality():
    """A locked joint: lo = hi. min Σ (v − 1)² subject to v = 0.3 ends at v = 0.3 (within the
    1e-8 bound relaxation), not in a failed line search."""
    n = 8
    fns = functions(n, lambda z, q: (z[2] - 1) ** 2, lambda z, q: [z[2], z[2] - z[1]])
    res = ipm.solve(fns, np.zeros((n, 1)), np.zeros(n + 2), *bounds(n, (0.3, 0.3), (-1.0, 1.0)), ST)
    assert res.status is SolverStatus.SUCCEEDED
    assert np.allclose(res.y[2:], 0.3, atol=1e-7)


def test_an_infeasible_problem_ends_with_a_status():
    """v >= 1 and v <= 0 at once: no point keeps both; the solve ends, unsuccessful, with the status
    that says so (its restoration finds the violation at a stationary point), no hang, no exception."""
    n = 4
    fns = functions(n, lambda z, q: z[2] ** 2, lambda z, q: [z[2], z[2]])
    res = ipm.solve(fns, np.zeros((n, 1)), np.zeros(n + 2), *bounds(n, (1.0, math.inf), (-math.inf, 0.0)), ST,
                    max_iter=300)
    assert res.status is SolverStatus.INFEASIBLE and not res.success
    assert res.primal_infeasibility > 0.1


def test_a_nan_from_the_functions_is_a_status():
    """log(v) evaluated at v < 0 gives NaN: the result says so."""
    n = 3
    fns = functions(n, lambda z, q: -ca.log(z[2]), lambda z, q: [z[2]])
    res = ipm.solve(fns, np.zeros((n, 1)), np.full(n + 2, -1.0), *bounds(n, (-5.0, 5.0)), ST)
    assert res.status is SolverStatus.INVALID_NUMBER and not res.success


def test_an_evaluation_error_is_a_status():
    """Stage functions that raise FloatingPointError (a failed compiled evaluation) end the solve
    with a status, not a traceback."""

    class Failing:
        def full(self, z, p, y):
            raise FloatingPointError("stage function evaluation failed")

        def trial(self, z, p):
            raise FloatingPointError("stage function evaluation failed")

    res = ipm.solve(Failing(), np.zeros((3, 1)), np.zeros(5), *bounds(3, (-1.0, 1.0)), ST)
    assert res.status is SolverStatus.INVALID_NUMBER
    # no residual was ever computed: every one is reported infinite (not zero, not missing)
    assert all(math.isinf(v) for v in (res.primal_infeasibility, res.dual_infeasibility, res.complementarity))


def _pseudo_huber(n):
    """min Σ sqrt(0.01 + (v − p)²), nearly |v − p|: from v − p = 0.3 a Newton step is −3 (−d·(ε² + d²)/ε²),
    capped at the method's longest step of 2, and whole steps overshoot from side to side."""
    return functions(n, lambda z, q: ca.sqrt(0.01 + (z[2] - q[0]) ** 2), lambda z, q: [z[2]])


def test_the_line_search_is_what_converges_a_far_start():
    n = 4
    p = np.zeros((n, 1))
    res = ipm.solve(_pseudo_huber(n), p, np.full(n + 2, 0.3), *bounds(n, (-100.0, 100.0)), ST)
    assert res.status is SolverStatus.SUCCEEDED and np.allclose(res.y[2:], 0.0, atol=1e-6)


def test_without_the_line_search_the_far_start_fails(monkeypatch):
    """The same problem with every step taken whole: Newton's iterates run away."""
    monkeypatch.setattr(linesearch.Filter, "search", lambda self, fns, lay, par, nt, st, alpha, mu: alpha)
    n = 4
    res = ipm.solve(_pseudo_huber(n), np.zeros((n, 1)), np.full(n + 2, 0.3), *bounds(n, (-100.0, 100.0)), ST,
                    max_iter=60)
    assert not res.success


def _large_qp(n):
    """The QP above with its cost multiplied by 1e10: multipliers 1e10 times larger."""
    return functions(n, lambda z, q: 1e10 * (z[2] - q[0]) ** 2, lambda z, q: [z[2]])


def test_termination_is_scaled_by_the_multipliers():
    """Converged, at the same point: the dual tolerance scales with the multipliers as IPOPT's."""
    n = 6
    p = np.linspace(-3, 3, n)[:, None]
    res = ipm.solve(_large_qp(n), p, np.zeros(n + 2), *bounds(n, (-1.0, 1.0)), ST)
    assert res.status is SolverStatus.SUCCEEDED
    assert np.allclose(res.y[2:], np.clip(p[:, 0], -1, 1), atol=1e-7)


def test_the_scaled_dual_test_is_what_ends_the_large_qp():
    """At multipliers near 1e10 the solve stops where the dual residual is within IPOPT's scaled
    100·tol·s (s = mean |λ| / S_MAX) but above the absolute 100·tol: the scaling ends it, at a
    point an absolute test would not accept (its residual is the multipliers' round-off)."""
    n, tol = 6, 1e-10
    res = ipm.solve(_large_qp(n), np.linspace(-3, 3, n)[:, None], np.zeros(n + 2), *bounds(n, (-1.0, 1.0)), ST,
                    tol=tol)
    assert res.success
    lam = np.concatenate([res.point.lam_l[res.point.lam_l > 0], res.point.lam_u[res.point.lam_u > 0]])
    scale = max(ipm.S_MAX, float(np.abs(lam).sum()) / (2 * n)) / ipm.S_MAX
    assert scale > 1e6
    assert 100 * tol < res.dual_infeasibility <= 100 * tol * scale


def test_a_structure_must_tile():
    with pytest.raises(ValueError):
        ipm.Structure(block=9, window=15, fixed=6)


def _point(s_l, lam_l, has_l):
    """A Point of one window with bounds on the lower side where has_l (the upper side unbounded)."""
    from htc_plan.optimal.windows import Point

    s_l, lam_l, has = (np.array([v], dtype=float) for v in (s_l, lam_l, has_l))
    return Point(np.zeros(3), np.where(has > 0, s_l, 1.0), np.ones_like(s_l), np.where(has > 0, lam_l, 0.0),
                 np.zeros_like(s_l)), has > 0


def test_the_safeguard_clips_only_multipliers_outside_its_band():
    """IPOPT's safeguard keeps λ within [μ/(κ·s), κ·μ/s]: a point with every product inside is
    returned as it is; one product below or above the band is clipped to its edge, the rest kept."""
    from htc_plan.optimal.windows import Layout

    mu, kappa = 1e-4, newton.KAPPA_SIGMA
    for products, clipped in (([1e-4, 3e-6, 2e-3], None), ([1e-4, 1e-16, 2e-3], 1), ([1e-4, 2e-3, 1e8], 2)):
        s = np.array([0.5, 2.0, 0.25])
        pt, has = _point(s, np.array(products) / s, [1, 1, 1])
        lay = Layout.of(1, np.where(has, 0.0, -np.inf), np.full((1, 3), np.inf), ipm.Structure(1, 3, 0))
        out = newton.safeguarded(lay, pt, mu)
        if clipped is None:
            assert out is pt
            continue
        edge = mu / (kappa * s[clipped]) if products[clipped] < mu else kappa * mu / s[clipped]
        expected = pt.lam_l.copy()
        expected[0, clipped] = edge
        assert np.array_equal(out.lam_l, expected)


def test_the_step_to_the_boundary_ignores_sides_without_a_bound():
    """Fraction-to-boundary lengths: a slack or multiplier that would cross zero limits the step to
    τ of the way; a side without a bound (λ = 0 and its step 0) does not limit it."""
    from htc_plan.optimal.windows import Layout, Point

    pt, has = _point([1.0, 0.5, 1.0], [2.0, 1.0, 0.0], [1, 1, 0])
    lay = Layout.of(1, np.where(has, 0.0, -np.inf), np.full((1, 3), np.inf), ipm.Structure(1, 3, 0))
    system = newton.NewtonSystem(lay, None, pt, None, (None, None, None))
    zero = np.zeros((1, 3))
    st = Point(np.zeros(3), np.array([[-2.0, 0.0, 0.0]]), zero, np.array([[0.0, -4.0, 0.0]]), zero)
    assert system.max_steps(st, 0.99) == (pytest.approx(0.99 * 0.5), pytest.approx(0.99 * 0.25))
    assert system.max_steps(Point(np.zeros(3), zero, zero, zero, zero), 0.99) == (1.0, 1.0)
