"""The banded solver: spline coordinates of the shooting NLP and the interior-point method on them."""

import numpy as np
import pytest

from htc_plan.checks.verify import verify
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem
from htc_plan.optimal import ipm, shooting, spline
from htc_plan.optimal.planner import control_grid, initial_state, objective, parameters, plan_optimal, rollout

M = default_machine()
H = 0.05


def random_trajectory(n: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x0 = np.array([2.0, 0.3, 0.4, -0.2, -0.3, 0.1])
    u = rng.normal(size=(n, 3)) * np.array([5.0, 2.0, 3.0])
    return rollout(x0, u, H), u


def test_spline_coordinates_are_the_shooting_trajectories():
    """Node states and inputs of any piecewise-constant input go to coefficients and back exactly:
    the shooting equations hold identically in spline coordinates."""
    x, u = random_trajectory(40)
    c = spline.coefficients_from_states(M, x, H)
    xs, us = spline.states_and_inputs(M, c, H)
    assert np.allclose(xs, x, atol=1e-9) and np.allclose(us, u, atol=1e-7)


def test_stage_terms_equal_the_shooting_nlp():
    """Cost and limit rows of the spline stages equal the shooting NLP's on the same trajectory."""
    n = 30
    x, u = random_trajectory(n)
    t = np.linspace(0, n * H, 5)
    g = np.column_stack([np.linspace(0, 1, 5), np.linspace(0.5, -0.5, 5), np.linspace(1.5, 4, 5)])
    p = Problem("t", M, Demand(t, g))
    grid = control_grid(p)
    assert grid.n == n
    par = parameters(p, grid)
    fns = spline.stage_functions(M, n, H, (1.0, 2.0, 0.5), 1e-6)
    c = spline.coefficients_from_states(M, x, H).ravel()
    idx = spline.NB * np.arange(n)[:, None] + np.arange(spline.WINDOW)[None, :]
    cost, rows = fns.trial(c[idx], spline.stage_parameters(par))
    p2 = p.with_settings(weights=(1.0, 2.0, 0.5))
    assert cost.sum() == pytest.approx(objective(p2, grid, x, u), rel=1e-10)
    stage, _ = shooting.stage_functions(M, H, (1.0, 2.0, 0.5), 1e-6)
    sc = shooting.scales(M)
    for k in (0, 7, n - 1):
        z = np.concatenate([x[k] / sc.x, u[k] / sc.u, x[k + 1] / sc.x])
        g_ms = np.asarray(stage(z, par[k])[1]).ravel()
        assert np.allclose(rows[k, :6], g_ms[6:12], atol=1e-9)  # onset rates at both ends
        if k + 1 < n:
            g_next = np.asarray(stage(np.concatenate([x[k + 1] / sc.x, u[k + 1] / sc.u, x[k + 2] / sc.x]),
                                      par[k + 1])[1]).ravel()
            assert np.allclose(rows[k, 6:9], g_next[12:15], atol=1e-9)  # G range at node k+1


def test_banded_assembly_equals_dense():
    rng = np.random.default_rng(0)
    n, nb, w = 6, spline.NB, spline.WINDOW
    blocks = rng.normal(size=(n, w, w))
    blocks = blocks + blocks.transpose(0, 2, 1)
    n_full = nb * (n + 2)
    dense = np.zeros((n_full, n_full))
    for k in range(n):
        dense[nb * k: nb * k + w, nb * k: nb * k + w] += blocks[k]
    ab = ipm._free_band(ipm._banded(n_full, blocks), 2 * nb)
    free = dense[2 * nb:, 2 * nb:]
    rebuilt = np.zeros_like(free)
    for r in range(w):
        off = w - 1 - r
        for j in range(off, free.shape[0]):
            rebuilt[j - off, j] = ab[r, j]
    assert np.allclose(np.triu(rebuilt), np.triu(free))


def multi_axis_problem(**settings_) -> Problem:
    t = [0, 2, 2.6, 6, 6.8, 10]
    g = [[0, 0, 1.4], [0, 0, 1.4], [0.8, 0.3, 3.5], [0.8, 0.3, 3.5], [-0.3, -0.6, 2.0], [-0.3, -0.6, 2.0]]
    p = Problem("t", M, Demand(np.array(t, float), np.array(g, float)))
    return p.with_settings(**settings_) if settings_ else p


def test_banded_and_ipopt_reach_the_same_optimum():
    """Two different methods on the same NLP (here with binding onset and acceleration limits)."""
    banded = plan_optimal(multi_axis_problem(solver="banded"))
    ipopt = plan_optimal(multi_axis_problem(solver="ipopt"))
    assert banded.solver.success and ipopt.solver.success
    assert banded.solver.extra["fallbacks_to_ipopt"] == []
    assert verify(banded, M).ok and verify(ipopt, M).ok
    assert banded.solver.objective == pytest.approx(ipopt.solver.objective, rel=1e-6)
    assert np.abs(banded.g - ipopt.g).max() < 1e-3


def test_solver_result_fields():
    """The method's own result: converged to its tolerance, strictly inside every bound."""
    p = multi_axis_problem()
    grid = control_grid(p)
    x0 = initial_state(p)
    x = np.tile(x0, (grid.n + 1, 1))
    fns = spline.stage_functions(M, grid.n, grid.h, (1.0, 1.0, 1.0), 1e-6)
    lo, hi = spline.row_bounds(M, np.ones(12), 1.0)
    c0 = spline.coefficients_from_states(M, x, grid.h).ravel()
    res = ipm.solve(fns, spline.stage_parameters(parameters(p, grid)), c0, np.tile(lo, (grid.n, 1)),
                    np.tile(hi, (grid.n, 1)), tol=1e-10)
    assert res.success and res.status == "Solve_Succeeded"
    assert res.primal_infeasibility <= 1e-9 and res.dual_infeasibility <= 1e-8 and res.complementarity <= 1e-10
    assert np.allclose(res.y[:6], c0[:6])  # the initial state stays fixed
    short = ipm.solve(fns, spline.stage_parameters(parameters(p, grid)), c0, np.tile(lo, (grid.n, 1)),
                      np.tile(hi, (grid.n, 1)), max_iter=2)
    assert not short.success and short.status == "Maximum_Iterations_Exceeded" and short.iterations == 2


def test_a_banded_failure_goes_to_ipopt_and_is_recorded():
    plan = plan_optimal(multi_axis_problem(max_iter=1))
    assert not plan.solver.success and "did not converge" in plan.solver.message
    fallbacks = plan.solver.extra["fallbacks_to_ipopt"]  # one for each guess tried
    assert len(fallbacks) == len(plan.solver.extra["guesses_tried"]) and set(fallbacks) == {
        "Maximum_Iterations_Exceeded"}
