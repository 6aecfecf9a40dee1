"""The interior-point method's modes and exits that an ordinary solve does not show: the switch
to monotone mode, feasibility restoration that succeeds and that fails, and the Newton matrix's
regularisation, which must not hide a LAPACK error (problems built as in test_ipm.py)."""

import math
import time

import casadi as ca
import numpy as np
import pytest
from test_ipm import ST, bounds, functions

from htc_plan.model.status import SolverStatus
from htc_plan.optimal import bandsolve, ipm, restoration
from htc_plan.optimal.restoration import Restoration
from htc_plan.optimal.windows import Evaluation, Point, factorise


def _solve(fns, par, y0, lo_hi):
    """ipm.solve with its iterates, as the callback sees them."""
    iterates = []
    res = ipm.solve(fns, par, y0, *lo_hi, ST, callback=iterates.append)
    return res, iterates


def _modes_switch_once(res, iterates):
    """Free mode up to the iteration where it gave up, monotone mode after it."""
    k = res.monotone_from
    return k is not None and all(it.mode is ipm.Mode.FREE for it in iterates[: k + 1]) and all(
        it.mode is ipm.Mode.MONOTONE for it in iterates[k + 1:])


def test_free_mode_whose_line_search_fails_gives_way_to_monotone_mode():
    """min −Σ v subject to v³ − v <= 0 (and >= −10) from v = 0: the first step overshoots the
    row's bend at v = 1, and from there free mode's line search finds no step; monotone mode takes
    over from the same point (the next iterate is where the last one was) and converges to v = 1."""
    n = 4
    fns = functions(n, lambda z, q: -z[2], lambda z, q: [z[2] ** 3 - z[2]])
    res, iterates = _solve(fns, np.zeros((n, 1)), np.zeros(n + 2), bounds(n, (-10.0, 0.0)))
    assert res.status is SolverStatus.SUCCEEDED and np.allclose(res.y[2:], 1.0, atol=1e-7)
    assert _modes_switch_once(res, iterates) and res.monotone_from < ipm.FREE_PATIENCE
    k = res.monotone_from
    assert iterates[k + 1].objective == iterates[k].objective
    assert iterates[k + 1].mu == ipm.MONOTONE_SHARE  # the residuals beyond 1: μ fixed at its largest start
    assert res.restorations == ()
    # each barrier subproblem solved, μ goes down by IPOPT's rule (×0.2 or to μ^1.5, the smaller),
    # once or more within an iteration: 0.1 → 0.02 → 0.0028 → ...
    mus = [it.mu for it in iterates[k + 1:]]
    steps = [(a, b) for a, b in zip(mus, mus[1:], strict=False) if b != a]
    assert steps and all(b < a for a, b in steps)
    for a, b in steps:
        chain = [a]
        while chain[-1] > b * (1 + 1e-12):
            chain.append(max(1e-11, min(ipm.KAPPA_MU * chain[-1], chain[-1] ** ipm.THETA_MU)))
        assert chain[-1] == pytest.approx(b, rel=1e-12), (a, b, chain)
    assert steps[0] == (ipm.MONOTONE_SHARE, pytest.approx(0.02))


def test_free_mode_whose_barrier_parameter_wanders_off_gives_way_to_monotone_mode():
    """min Σ v subject to v_k² + v_k−1² = 1 from v = 0 (the two fixed variables 0 too): the answer
    alternates −1 and nearly 0, where the row's gradient 2·v nearly vanishes; Mehrotra's free
    barrier parameter wanders off (to about 10⁴), free mode's line search fails at iteration 30,
    and monotone mode then converges."""
    n = 4
    fns = functions(n, lambda z, q: z[2], lambda z, q: [z[2] ** 2 + z[1] ** 2])
    res, iterates = _solve(fns, np.zeros((n, 1)), np.zeros(n + 2), bounds(n, (1.0, 1.0)))
    assert res.status is SolverStatus.SUCCEEDED
    assert _modes_switch_once(res, iterates) and res.monotone_from == 30
    assert max(it.mu for it in iterates[: res.monotone_from]) > 1e3
    assert np.allclose(res.y[2::2], -1.0, atol=1e-7) and np.all(np.abs(res.y[3::2]) < 1e-3)


def test_free_mode_without_progress_gives_way_to_monotone_mode(monkeypatch):
    """Free mode whose every step is accepted but moves nothing (the clipped QP, its line search
    always accepting, its point never advanced): no 10 % progress of the scaled error, and after
    FREE_PATIENCE iterations without it, monotone mode from then on."""
    n = 12
    p = np.linspace(-2.5, 2.5, n)[:, None]
    fns = functions(n, lambda z, q: (z[2] - q[0]) ** 2, lambda z, q: [z[2]])
    monkeypatch.setattr(ipm, "_search", lambda pb, state, nt, st, ap, target: 1.0)
    monkeypatch.setattr(ipm, "_advance", lambda pb, state, res, st, steps, target: None)
    iterates = []
    res = ipm.solve(fns, p, np.zeros(n + 2), *bounds(n, (-1.0, 1.0)), ST, max_iter=ipm.FREE_PATIENCE + 5,
                    callback=iterates.append)
    assert res.status is SolverStatus.MAX_ITERATIONS
    assert _modes_switch_once(res, iterates) and res.monotone_from == ipm.FREE_PATIENCE


def test_a_restoration_that_succeeds_and_the_solve_goes_on_to_converge():
    """A pseudo-Huber cost pulling v towards p (−2.5 to 2.5) and the row 0.9 <= tanh(3·v) <= 0.95,
    from v = −0.7, where tanh is nearly flat: monotone mode's line search fails at a point still
    outside the rows; restoration (Gauss-Newton steps on their violation) finds one inside them,
    and from there the solve converges to the rows' solution."""
    n = 5
    p = np.linspace(-2.5, 2.5, n)[:, None]
    fns = functions(n, lambda z, q: ca.sqrt(0.01 + (z[2] - q[0]) ** 2), lambda z, q: [ca.tanh(3 * z[2])])
    res, iterates = _solve(fns, p, np.full(n + 2, -0.7), bounds(n, (0.9, 0.95)))
    assert res.status is SolverStatus.SUCCEEDED and res.detail == ""
    assert len(res.restorations) == 1
    restored = res.restorations[0]
    assert restored.succeeded and restored.status is None and restored.iterations > 0  # it started outside
    rows = np.tanh(3 * restored.point.y[2:])
    assert np.all((rows > 0.9) & (rows < 0.95))
    assert iterates[0].primal > 1.0 and res.monotone_from is not None
    v = np.arctanh(np.array([0.9, 0.95])) / 3
    assert np.allclose(res.y[2:], np.clip(p[:, 0], *v), atol=1e-6)


def test_a_restoration_keeps_the_solves_deadline(monkeypatch):
    """The problem of the restoration that succeeds, with a deadline that restoration sees pass
    (its clock jumps on; the main loop's does not): it ends with TIME_LIMIT before its first step,
    and so does the solve, with restoration's reason (a follower's cycle is not held up by it)."""
    from types import SimpleNamespace

    from htc_plan.optimal import restoration

    monkeypatch.setattr(restoration, "time", SimpleNamespace(perf_counter=lambda: math.inf))
    n = 5
    p = np.linspace(-2.5, 2.5, n)[:, None]
    fns = functions(n, lambda z, q: ca.sqrt(0.01 + (z[2] - q[0]) ** 2), lambda z, q: [ca.tanh(3 * z[2])])
    res = ipm.solve(fns, p, np.full(n + 2, -0.7), *bounds(n, (0.9, 0.95)), ST, deadline=1e300)
    assert res.status is SolverStatus.TIME_LIMIT and len(res.restorations) == 1
    assert res.restorations[0].iterations == 0 and res.detail == "restoration: the deadline passed after 0 steps"


def test_a_restoration_that_finds_no_feasible_point_ends_the_solve_with_its_reason():
    """v² <= −1 holds nowhere: restoration stops where the violation is stationary, and the solve
    ends with INFEASIBLE and restoration's reason, its last point still outside the row."""
    n = 4
    fns = functions(n, lambda z, q: z[2] ** 2, lambda z, q: [z[2] ** 2])
    res, _ = _solve(fns, np.zeros((n, 1)), np.full(n + 2, -5.0), bounds(n, (-math.inf, -1.0)))
    assert res.status is SolverStatus.INFEASIBLE and not res.success
    failed = res.restorations[-1]
    assert not failed.succeeded and failed.point is None and failed.status is SolverStatus.INFEASIBLE
    assert res.detail == failed.reason and "cannot all hold" in res.detail
    assert res.primal_infeasibility > 0.5


def test_factorise_regularises_an_indefinite_matrix_but_lets_an_illegal_argument_through(monkeypatch):
    """A matrix that is not positive definite (dpbtrf's info > 0) is regularised to the δ that
    works; dpbtrf's report of an illegal argument (info < 0, a bug in the call) is a ValueError
    that comes through at once, not a reason to try larger δ."""
    ab = np.array([[0.0, 1.0, 1.0], [-1.0, 4.0, 4.0]])  # its first leading minor is −1
    c, delta = factorise(ab, 0.0)
    shifted = ab.copy()
    shifted[-1] += delta
    assert delta > 1.0 and c is not None and np.array_equal(c, bandsolve.cholesky(shifted))

    calls = []

    class Illegal:
        @staticmethod
        def dpbtrf(band, lower, overwrite_ab):
            calls.append(band.copy())
            return band, -3

    monkeypatch.setattr(bandsolve, "lapack", lambda: Illegal)
    with pytest.raises(ValueError, match="illegal value") as raised:
        factorise(ab, 0.0)
    assert not isinstance(raised.value, bandsolve.NotPositiveDefinite)
    assert len(calls) == 1 and np.array_equal(calls[0], ab)


def _broken_row_problem():
    """min Σ v² subject to v >= 1 from v = 0 (every row broken at the start), n = 4."""
    n = 4
    return functions(n, lambda z, q: z[2] ** 2, lambda z, q: [z[2]]), np.zeros((n, 1)), np.zeros(n + 2), \
        bounds(n, (1.0, math.inf))


def test_steps_that_stall_with_the_rows_broken_end_in_a_restoration_from_the_current_point(monkeypatch):
    """Line searches that keep accepting steps shorter than STALL_STEP while the rows are broken:
    after STALL_ITERATIONS of them the solve asks restoration, from its current point and μ, to
    tell an infeasible problem apart, and ends with restoration's status and both reasons."""
    fns, par, y0, lo_hi = _broken_row_problem()
    monkeypatch.setattr(ipm, "_search", lambda pb, state, nt, st, ap, target: ipm.STALL_STEP / 10)
    asked = []

    restored = Restoration(iterations=2, status=SolverStatus.INFEASIBLE, reason="the rows cannot all hold here")

    def restore(fns_, lay, par_, pt, mu, deadline):
        asked.append((pt, mu, deadline, fns_, par_))
        return restored

    monkeypatch.setattr(restoration, "restore", restore)  # ipm imports it where it first needs it
    deadline = time.perf_counter() + 1000.0
    iterates = []
    res = ipm.solve(fns, par, y0, *lo_hi, ST, callback=iterates.append, deadline=deadline)
    assert len(asked) == 1 and isinstance(asked[0][0], Point) and asked[0][1] > 0
    assert asked[0][2] == deadline and res.restorations == (restored,)  # the solve's own deadline, and recorded
    assert asked[0][3] is fns and asked[0][4] is par  # the solve's own functions and stage parameters
    assert np.array_equal(asked[0][0].y, res.point.y)  # from where the stalled steps had got to
    assert res.status is SolverStatus.INFEASIBLE and len(iterates) == ipm.STALL_ITERATIONS
    assert res.detail.startswith(f"stalled: {ipm.STALL_ITERATIONS} steps in a row") and "cannot all hold" in res.detail


def test_a_stall_whose_restoration_gives_no_reason_ends_with_the_stall_alone(monkeypatch):
    """As above, restoration failing without a reason of its own: the solve's detail is the
    stall's, with nothing appended."""
    fns, par, y0, lo_hi = _broken_row_problem()
    monkeypatch.setattr(ipm, "_search", lambda pb, state, nt, st, ap, target: ipm.STALL_STEP / 10)
    monkeypatch.setattr(restoration, "restore", lambda *args: Restoration(iterations=1))
    res, _ = _solve(fns, par, y0, lo_hi)
    assert res.status is SolverStatus.LINE_SEARCH_FAILED
    stalled = f"stalled: {ipm.STALL_ITERATIONS} steps in a row shorter than {ipm.STALL_STEP:g} with the rows broken"
    assert res.detail == stalled


def test_a_monotone_line_search_that_never_finds_a_step_ends_after_the_last_restoration(monkeypatch):
    """Monotone mode whose line search fails every time, each restoration succeeding (at the same
    point): after MAX_RESTORATIONS restorations the next failure ends the solve LINE_SEARCH_FAILED
    with its reason, instead of restoring again."""
    fns, par, y0, lo_hi = _broken_row_problem()
    monkeypatch.setattr(ipm, "_search", lambda pb, state, nt, st, ap, target: None)

    def restore(fns_, lay, par_, pt, mu, deadline):
        return Restoration(iterations=1, point=pt, evaluation=Evaluation(fns_, lay, par_, pt))

    monkeypatch.setattr(restoration, "restore", restore)  # ipm imports it where it first needs it
    res, _ = _solve(fns, par, y0, lo_hi)
    assert res.status is SolverStatus.LINE_SEARCH_FAILED and len(res.restorations) == ipm.MAX_RESTORATIONS
    assert res.detail == f"no step after {ipm.MAX_RESTORATIONS} restorations"
