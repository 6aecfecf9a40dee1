"""The banded solver: spline coordinates of the shooting NLP and the interior-point method on them."""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from htc_plan.checks.verify import verify
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem
from htc_plan.model.status import SolverStatus
from htc_plan.optimal import declaration, ipm, shooting, spline, windows
from htc_plan.optimal.grid import control_grid, rollout, stage_parameters
from htc_plan.optimal.planner import objective, plan_optimal, terms_of
from htc_plan.optimal.warmstart import initial_state

M = default_machine()
H = 0.05


def random_trajectory(n: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x0 = np.array([2.0, 0.3, 0.4, -0.2, 1.5, -0.3, 0.1, -2.0])
    u = rng.normal(size=(n, 3)) * np.array([5.0, 2.0, 3.0])
    return rollout(x0, u, H), u


def test_spline_coordinates_are_the_shooting_trajectories():
    """Node states and inputs of any piecewise-constant input go to coefficients and back exactly:
    the shooting equations hold identically in spline coordinates."""
    x, u = random_trajectory(40)
    c = spline.coefficients_from_states(M, x, H)
    xs, us = spline.states_and_inputs(M, c, H)
    assert np.allclose(xs, x, atol=1e-9) and np.allclose(us, u, atol=1e-7)


def test_both_forms_evaluate_the_one_declaration():
    """The spline form's cost and limit rows equal the shooting form's on the same trajectory, and
    their sum is the objective used to compare plans: both are generated from one declaration."""
    n = 30
    x, u = random_trajectory(n)
    t = np.linspace(0, n * H, 5)
    g = np.column_stack([np.linspace(0, 1, 5), np.linspace(0.5, -0.5, 5), np.linspace(1.5, 4, 5)])
    p = Problem("t", M, Demand(t, g)).with_settings(weights=(1.0, 2.0, 0.5), regularisation=1e-6)
    grid = control_grid(p)
    assert grid.n == n
    par = stage_parameters(p, grid)
    fns = spline.stage_functions(M, n, H, declaration.Terms((1.0, 2.0, 0.5), 1e-6))
    c = spline.coefficients_from_states(M, x, H).ravel()
    idx = spline.NB * np.arange(n)[:, None] + np.arange(spline.WINDOW)[None, :]
    cost, rows = fns.trial(c[idx], par)
    assert cost.sum() == pytest.approx(objective(p, grid, x, u), rel=1e-10)
    stage = shooting.stage_function(M, H, declaration.Terms((1.0, 2.0, 0.5), 1e-6))
    xs, us = declaration.state_scale(M), declaration.control_scale(M)
    for k in (0, 7, n - 1):
        z = np.concatenate([x[k] / xs, u[k] / us, x[k + 1] / xs])
        c_ms, g_ms = (np.asarray(v).ravel() for v in stage(z, par[k]))
        assert np.allclose(g_ms[:declaration.NX], 0.0, atol=1e-9)  # the shooting gap closes
        assert np.allclose(rows[k], g_ms[declaration.NX:], atol=1e-9)
        assert c_ms[0] == pytest.approx(cost[k, 0], rel=1e-10)


def test_every_row_is_a_named_limit_of_verify():
    """The declared rows carry the names verify gives the same limits, with the machine's bounds."""
    from htc_plan.model.plan import make_plan
    from htc_plan.optimal.grid import dense

    x, u = random_trajectory(10)
    grid = control_grid(Problem("t", M, Demand(np.array([0.0, 0.5]), np.tile([0.0, 0.0, 1.5], (2, 1)))))
    t = np.linspace(0, 0.5, 101)
    names = {c.name for c in verify(make_plan(t, dense(grid, x, u, t), np.zeros((101, 3)), M, "file"), M).checks}
    assert set(declaration.declared().row_names) <= names
    lim = declaration.limits(M)
    assert lim["pitch.acceleration"] == (-8.0, 8.0) and lim["gz.range"] == (-3.0, 16.0)  # Table 1, model.md
    assert lim["gz.onset"] == (-14.5, 14.5) and lim["arm.speed"] == (-4.42, 4.42)


def test_tightening_scales_one_limit_by_name():
    k = declaration.data(M, H, declaration.Terms((1.0, 1.0, 1.0), 1e-6))
    lo, hi = declaration.bounds(k, margin=1.0)
    factors = declaration.tightened({}, {"pitch.acceleration": 0.5})
    lo2, hi2 = declaration.bounds(k, factors, margin=1.0)
    row_names = declaration.declared().row_names
    changed = [n for n, a, b in zip(row_names, hi, hi2, strict=True) if a != b]
    assert changed == ["pitch.acceleration"]
    i = row_names.index("pitch.acceleration")
    assert hi2[i] == pytest.approx(hi[i] * 0.995 * 0.5)


def test_the_compiled_newton_block_is_the_hessian_plus_the_weighted_jacobian_product():
    """The stage function's Newton block output is ∇²(cost + y·rows) + Jᵀ·diag(s)·J of its window
    (upper triangle), and its last ∇(cost + y·rows): checked against the Hessian, gradient and
    Jacobian of the same declaration, formed by numpy."""
    rng = np.random.default_rng(3)
    full, _ = spline.stage_casadi()
    k = declaration.data(M, H, terms_of(multi_axis_problem()))
    z = ca.SX.sym("z", spline.WINDOW)
    p = ca.SX.sym("p", declaration.NPAR)
    y = ca.SX.sym("y", full.nnz_in(2))
    cost, rows = spline._stage_terms(z, p, ca.SX(ca.DM(k)), declaration.DEFAULT_FEATURES)
    hess = ca.Function("h", [z, p, y], [ca.hessian(cost + ca.dot(y, rows), z)[0], ca.jacobian(rows, z)])
    for _ in range(3):
        zv, pv = rng.normal(size=spline.WINDOW), rng.normal(size=declaration.NPAR)
        yv, sv = rng.normal(size=full.nnz_in(2)), rng.uniform(0, 5, size=full.nnz_in(2))
        out = full(zv, pv, yv, sv, k)
        h, j = (np.array(a) for a in hess(zv, pv, yv))
        expected = windows.upper((h + j.T @ np.diag(sv) @ j)[None])[0]
        assert np.allclose(np.array(out[4]).ravel(), expected, rtol=1e-12, atol=1e-9)
        assert np.allclose(np.array(out[3]).ravel(), j.ravel(order="F"), rtol=1e-12, atol=1e-12)
        grad = np.array(out[1]).ravel()  # the Lagrangian's gradient: the dual residual's per window
        assert np.allclose(np.array(out[5]).ravel(), grad + j.T @ yv, rtol=1e-12, atol=1e-9)


def test_banded_assembly_equals_dense():
    rng = np.random.default_rng(0)
    n, nb, w = 6, spline.NB, spline.WINDOW
    blocks = rng.normal(size=(n, w, w))
    blocks = blocks + blocks.transpose(0, 2, 1)
    n_full, fixed = nb * (n - 1) + w, spline.STRUCTURE.fixed
    dense = np.zeros((n_full, n_full))
    for k in range(n):
        dense[nb * k: nb * k + w, nb * k: nb * k + w] += blocks[k]
    ab = windows.free_band(windows.banded(n_full, windows.upper(blocks), nb), fixed)
    free = dense[fixed:, fixed:]
    rebuilt = np.zeros_like(free)
    for r in range(w):
        off = w - 1 - r
        for j in range(off, free.shape[0]):
            rebuilt[j - off, j] = ab[r, j]
    assert np.allclose(np.triu(rebuilt), np.triu(free))


@pytest.mark.parametrize("n", [7, windows.SCATTERED_UP_TO + 3])
def test_the_band_is_the_same_floats_scattered_at_once_or_summed_block_by_block(n, monkeypatch):
    """Up to SCATTERED_UP_TO windows the band and a full vector are scattered by one bincount,
    beyond by strided sums; each entry's terms are added in the same order either way (the same
    plans)."""
    rng = np.random.default_rng(n)
    w, nb = spline.WINDOW, spline.NB
    upper = rng.normal(size=(n, w * (w + 1) // 2)) * np.exp(rng.normal(scale=8.0, size=(n, w * (w + 1) // 2)))
    n_full = nb * (n - 1) + w
    lay = windows.Layout.of(n, np.full((n, 2), -1.0), np.full((n, 2), 1.0), spline.STRUCTURE)
    per_window = rng.normal(size=(n, w)) * np.exp(rng.normal(scale=8.0, size=(n, w)))
    first, scattered = windows.banded(n_full, upper, nb), lay.scatter(per_window)
    monkeypatch.setattr(windows, "SCATTERED_UP_TO", 0 if n <= windows.SCATTERED_UP_TO else 10 * n)
    assert np.array_equal(windows.banded(n_full, upper, nb), first)
    assert np.array_equal(lay.scatter(per_window), scattered)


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
    assert banded.solver.handovers == ()
    assert verify(banded, M).ok and verify(ipopt, M).ok
    assert banded.solver.objective == pytest.approx(ipopt.solver.objective, rel=1e-6)
    assert np.abs(banded.g - ipopt.g).max() < 1e-3


def test_solver_result_fields():
    """The method's own result: converged to its tolerance, strictly inside every bound."""
    p = multi_axis_problem()
    grid = control_grid(p)
    x0 = initial_state(p)
    x = np.tile(x0, (grid.n + 1, 1))
    fns = spline.stage_functions(M, grid.n, grid.h, declaration.Terms((1.0, 1.0, 1.0), 1e-6))
    lo, hi = declaration.bounds(declaration.data(M, grid.h, declaration.Terms((1.0, 1.0, 1.0), 1e-6)), margin=1.0)
    c0 = spline.coefficients_from_states(M, x, grid.h).ravel()
    par = stage_parameters(p, grid)
    res = ipm.solve(fns, par, c0, np.tile(lo, (grid.n, 1)), np.tile(hi, (grid.n, 1)), spline.STRUCTURE, tol=1e-10)
    assert res.success and res.status is SolverStatus.SUCCEEDED
    assert res.primal_infeasibility <= 1e-9 and res.dual_infeasibility <= 1e-8 and res.complementarity <= 1e-10
    assert np.allclose(res.y[:6], c0[:6])  # the initial state stays fixed
    short = ipm.solve(fns, par, c0, np.tile(lo, (grid.n, 1)), np.tile(hi, (grid.n, 1)), spline.STRUCTURE,
                      max_iter=2)
    assert not short.success and short.status is SolverStatus.MAX_ITERATIONS and short.iterations == 2


def test_a_banded_failure_goes_to_ipopt_and_is_recorded():
    plan = plan_optimal(multi_axis_problem(max_iter=1))
    assert not plan.solver.success and "did not converge" in plan.solver.message
    fallbacks = [str(h.reason) for h in plan.solver.handovers]  # one for each guess tried
    assert len(fallbacks) == len(plan.solver.extra["guesses_tried"]) and set(fallbacks) == {
        "Maximum_Iterations_Exceeded"}


def test_the_banded_methods_reason_reaches_the_solution_and_the_report(monkeypatch):
    """Where the interior-point method ends with a reason in words (a restoration's), the
    Solution carries it and the report's message says it after the status's own words."""
    from dataclasses import replace

    real_solve = ipm.solve

    def failing(*args, **kw):
        return replace(real_solve(*args, **{**kw, "max_iter": 1}), status=SolverStatus.INFEASIBLE,
                       detail="the rows cannot all hold")

    monkeypatch.setattr(ipm, "solve", failing)
    from htc_plan.optimal.backends import Banded, Options, Task

    problem = multi_axis_problem()
    grid, terms, s = control_grid(problem), terms_of(problem), problem.settings
    k = declaration.data(M, grid.h, terms)
    task = Task(grid, k, stage_parameters(problem, grid), initial_state(problem))
    banded = Banded(M, grid, terms, Options(s.solver, s.max_iter, s.tol, None, False))
    x = np.tile(initial_state(problem), (grid.n + 1, 1))
    sol = banded.solve(task, x, np.zeros((grid.n, 3)), {})
    assert sol.status is SolverStatus.INFEASIBLE and sol.detail == "the rows cannot all hold"
    assert SolverStatus.INFEASIBLE.failure(None, sol.detail).endswith("[the rows cannot all hold]")


def test_ipopt_continues_on_the_spline_nlp_and_the_handover_is_shown(monkeypatch, capsys, tmp_path):
    """When the banded method stops (here after 4 iterations), IPOPT goes on from its last point
    on the same spline NLP, reaches the banded optimum, and the text output says so."""
    from htc_plan.cli import main
    from htc_plan.optimal import backends

    reference = plan_optimal(multi_axis_problem())
    real_solve, real_continue = ipm.solve, backends.Banded.continue_with_ipopt
    stops, starts = [], []

    def short_solve(*args, **kw):
        res = real_solve(*args, **{**kw, "max_iter": 4})
        stops.append((args[2].copy(), res.y.copy()))
        return res

    def spy(self, task, y, factors, max_iter=None):
        starts.append(y.copy())
        return real_continue(self, task, y, factors, max_iter)

    monkeypatch.setattr(ipm, "solve", short_solve)
    monkeypatch.setattr(backends.Banded, "continue_with_ipopt", spy)
    plan = plan_optimal(multi_axis_problem())
    handovers = plan.solver.as_dict()["extra"]["handovers"]  # summary.json's spellings
    assert plan.solver.success and handovers and handovers[0]["reason"] == "Maximum_Iterations_Exceeded"
    assert handovers[0]["ipopt_status"] == "Solve_Succeeded"
    start, stopped = stops[0]
    assert np.array_equal(starts[0], stopped) and not np.allclose(stopped, start)  # from where it stopped
    assert plan.solver.objective == pytest.approx(reference.solver.objective, rel=1e-6)
    demand = tmp_path / "d.csv"
    p = multi_axis_problem()
    demand.write_text("t,gx,gy,gz\n" + "\n".join(f"{t},{g[0]},{g[1]},{g[2]}" for t, g in zip(p.demand.t, p.demand.g,
                                                                                            strict=True)))
    assert main(["plan", str(demand)]) == 0
    out = capsys.readouterr().out
    assert "the banded solver stopped (Maximum_Iterations_Exceeded) after" in out
    assert "IPOPT went on from its point for" in out and " banded + " in out


@pytest.mark.parametrize("h", [0.01, 0.05, 0.2, 0.5, 1.0])
def test_the_warm_start_tracker_is_stable_on_every_grid(h):
    """The tracker that takes a guess strictly inside the joint limits follows a smooth guess on
    any control grid the settings allow (it diverged on a 0.5 s grid with a 0.2 s time constant)."""
    n = int(round(60 / h))
    t = h * np.arange(n + 1)
    x = np.zeros((n + 1, 8))
    x[:, 0], x[:, 1] = 2.0 + 0.5 * np.sin(t / 5), 0.1 * np.cos(t / 5)
    x[:, 2], x[:, 3], x[:, 4] = 0.8 * np.sin(t / 7), 0.8 / 7 * np.cos(t / 7), -0.8 / 49 * np.sin(t / 7)
    x[:, 5], x[:, 6], x[:, 7] = 0.3 * np.cos(t / 3), -0.1 * np.sin(t / 3), -0.1 / 3 * np.cos(t / 3)
    xs, us = spline.states_and_inputs(M, spline.tracked_coefficients(M, x, h), h)
    assert np.all(np.isfinite(xs))
    assert np.abs(xs[:, [0, 2, 5]] - x[:, [0, 2, 5]]).max() < 0.05
    lim = declaration.limits(M)
    for col, name in ((1, "arm.acceleration"), (4, "roll.acceleration"), (7, "pitch.acceleration")):
        assert np.abs(xs[:, col]).max() <= lim[name][1]
    for col, name in enumerate(("arm.jerk", "roll.jerk", "pitch.jerk")):
        assert np.abs(us[:, col]).max() <= lim[name][1] * (1 + 1e-9)


def test_a_locked_joint_is_planned(tmp_path):
    """A machine whose pitch cannot accelerate (limit 0: rows with lo = hi) still gets a plan from
    the banded solver alone, with the pitch held where it started."""
    from htc_plan.model.problem import load_problem

    text = (Path(__file__).resolve().parents[1] / "src" / "htc_plan" / "machines" / "htc-07.toml").read_text()
    (tmp_path / "locked.toml").write_text(text.replace("max_acceleration_rad_per_s2 = 8.0",
                                                       "max_acceleration_rad_per_s2 = 0.0"))
    (tmp_path / "p.toml").write_text('machine = "locked.toml"\n[demand]\nstart_g = [0.0, 0.0, 1.4]\n'
                                     "[[demand.gz]]\nlevel_g = 3.0\nonset_g_per_s = 1.0\nhold_s = 5.0\n")
    p = load_problem(tmp_path / "p.toml")
    assert p.machine.pitch.max_acceleration == 0.0
    plan = plan_optimal(p)
    assert plan.solver.success and plan.solver.handovers == ()
    assert verify(plan, p.machine).ok
    assert np.ptp(plan.column("theta")) < 1e-9


def test_the_default_declaration_is_declared_once():
    """declared() and declared(DEFAULT_FEATURES) are one declaration (declaring costs ~6 ms of
    every optimal plan; an lru_cache alone keys a call without arguments apart)."""
    assert declaration.declared() is declaration.declared(declaration.DEFAULT_FEATURES)
    assert declaration.declared(declaration.Features(cabin_limits=True)) is declaration.declared(
        declaration.Features(cabin_limits=True))


def test_the_banded_solve_runs_with_one_blas_thread(monkeypatch):
    """numpy's BLAS is held to one thread while the banded method iterates (its idle threads would
    spin beside the evaluation threads) and given back after (buffered._blas: the libraries
    loaded when the first limit was made)."""
    from threadpoolctl import threadpool_info

    from htc_plan.optimal.buffered import _blas

    def blas_threads() -> dict[str, int]:
        return {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

    seen: list[dict[str, int]] = []
    solve = ipm.solve

    def watched(*args, **kwargs):
        seen.append(blas_threads())
        return solve(*args, **kwargs)

    monkeypatch.setattr(ipm, "solve", watched)
    before = blas_threads()
    plan_optimal(multi_axis_problem())
    held = [lib.filepath for lib in _blas().lib_controllers if lib.user_api == "blas"]
    assert seen and held and all(n[path] == 1 for n in seen for path in held)
    assert {k: v for k, v in blas_threads().items() if k in before} == before
