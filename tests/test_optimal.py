"""The optimal planner: the whole profile as one NLP (casadi), checked on the 200 Hz grid."""

import os

import numpy as np
from helpers import levels, step_problem
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from oracle import judge_plan

from htc_plan.checks.verify import verify
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem
from htc_plan.optimal.planner import control_grid, guess_from_plan, objective, plan_optimal, rollout

M = default_machine()


def problem_of(t, g, **settings_):
    p = Problem("test", M, Demand(np.asarray(t, float), np.asarray(g, float)))
    return p.with_settings(**settings_) if settings_ else p


def test_plateau_tracked_to_1e_6():
    """A constant demand well inside every limit (3 g with 1 g of Gx) is reachable exactly."""
    p = problem_of([0, 8], [[1.0, 0.5, 3.0], [1.0, 0.5, 3.0]])
    plan = plan_optimal(p)
    assert plan.solver.success
    assert np.abs(plan.g - plan.g_ref).max() < 1e-6
    assert verify(plan, M).ok


def test_onset_limited_by_the_machine():
    """A 1.4 -> 5 g onset at 20 g/s is faster than HTC-07's 14.5 g/s Gz limit (Table 1): the plan
    follows at the limit, keeps every limit on the 200 Hz grid, and lags the demand."""
    t = [0, 3, 3 + 3.6 / 20, 8]
    g = [[0, 0, 1.4], [0, 0, 1.4], [0, 0, 5.0], [0, 0, 5.0]]
    plan = plan_optimal(problem_of(t, g))
    v = verify(plan, M)
    assert plan.solver.success and v.ok
    assert v.error("gz").max > 0.1  # it cannot follow at 20 g/s
    assert np.abs(plan.g - plan.g_ref)[plan.t > 6.0].max() < 1e-3  # but settles on the plateau


def test_never_worse_than_a_feasible_warm_start():
    """Warm-started from a plan that keeps every limit (here: the optimum on a 4x coarser control
    grid), the optimum under the NLP's own objective is no worse than that start."""
    t = [0, 2, 2.5, 6, 6.8, 10]
    g = [[0, 0, 1.4], [0, 0, 1.4], [0.5, 0, 3.0], [0.5, 0, 3.0], [0, 0.5, 2.0], [0, 0.5, 2.0]]
    p = problem_of(t, g)
    warm = plan_optimal(p.with_settings(control_dt_s=0.2))
    assert warm.solver.success and verify(warm, M).ok
    grid = control_grid(p)
    x, u = guess_from_plan(M, grid, warm)
    start_score = objective(p, grid, rollout(x[0], u, grid.h), u)
    plan = plan_optimal(p, warm_start=warm)
    assert plan.solver.success and verify(plan, M).ok
    assert plan.solver.objective <= start_score + 1e-12


def test_hypogravity_gets_the_closest_feasible_plan():
    """0 g for 3 s (model.md: |G| >= 1 always): the plan keeps every limit, holds |G| near 1 g."""
    t = [0, 3, 3.5, 6.5, 7, 10]
    g = [[0, 0, 1.5], [0, 0, 1.5], [0, 0, 0], [0, 0, 0], [0, 0, 1.5], [0, 0, 1.5]]
    plan = plan_optimal(problem_of(t, g))
    assert plan.solver.success and verify(plan, M).ok
    low = (plan.t > 4.5) & (plan.t < 6.0)
    assert np.linalg.norm(plan.g[low], axis=1).max() < 1.05


def test_failure_is_a_result_with_a_reason():
    p = problem_of([0, 2, 3, 6], [[0, 0, 1.4], [0, 0, 1.4], [0, 0, 4.0], [0, 0, 4.0]], max_iter=1)
    plan = plan_optimal(p)
    assert not plan.solver.success
    assert "did not converge" in plan.solver.message and plan.solver.status != ""




EXAMPLES = int(os.environ.get("HTC_PLAN_EXAMPLES", 8))  # more for a local soak run


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(levels(4, 3, (-1.0, 7.0)), levels(4, 3, (-1.0, 7.0)), st.floats(0.5, 30.0), st.floats(0.5, 3.0))
def test_limits_hold_at_200_hz_on_random_demands(start, level, onset, hold):
    """Random demands, feasible or not (fast onsets, |G| < 1, Gz sign changes): a plan marked
    successful keeps every limit on the output grid, by verify and by the independent checker of
    its angle columns (tests/oracle.py)."""
    plan = plan_optimal(step_problem(start, level, onset, hold, first_hold=1.0))
    v = verify(plan, M)
    assert plan.solver.success, plan.solver.message
    assert v.ok, [c.name for c in v.violated]
    assert judge_plan(plan) == [], [str(f) for f in judge_plan(plan)]


def test_the_command_judges_the_optimal_plan_by_the_verification_that_chose_it(monkeypatch):
    """The optimal planner verifies the plan it keeps (to choose it) and hands that judgement on
    with it: the command's outcome is that verification, equal to verifying the plan afresh, on a
    plan that keeps its limits and on one that breaks one (exceeds-12gx without the re-solves
    with tightened limits: its Gx range broken between the solver's nodes)."""
    from conftest import PROBLEMS

    from htc_plan.model.problem import load_problem
    from htc_plan.optimal import planner
    from htc_plan.planning import solve

    solve_optimal = planner.solve_optimal
    for name, rounds, ok in (("paper-verification", planner.TIGHTEN_ROUNDS, True), ("exceeds-12gx", 0, False)):
        monkeypatch.setattr(planner, "TIGHTEN_ROUNDS", rounds)
        problem = load_problem(PROBLEMS / f"{name}.toml")
        solved = solve_optimal(problem)
        monkeypatch.setattr(planner, "solve_optimal", lambda *a, answer=solved: answer)  # the same answer, to compare
        run = solve(problem, "optimal", findings=())
        assert run.plan is solved.plan and run.solved is solved
        assert run.verification is solved.verification and run.verification.ok is ok, name
        assert repr(run.verification) == repr(verify(run.plan, problem.machine)), name  # NaN tolerances too


def test_each_named_warm_start_leads_to_a_plan_that_keeps_every_limit(short_problem):
    """The analytic, limited (ruckig) and quasi-static first guesses each start a solve that
    succeeds and keeps every limit on the 200 Hz grid, judged by the independent checker too."""
    from htc_plan.model.problem import WarmStart

    for start in WarmStart:
        plan = plan_optimal(short_problem.with_settings(warm_start=start))
        assert plan.solver.success, start
        assert verify(plan, M).ok and judge_plan(plan) == [], start
