"""How the text output reports a planner's run: iterations that add up and name their parts,
fatrop's status in words, no iterations for a marching planner, optimal-only options refused for
another planner, and a compare table that fits 100 columns."""

import subprocess
import sys

import numpy as np
import pytest

from htc_plan.checks.outcome import outcome
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem
from htc_plan.model.status import SolverStatus
from htc_plan.optimal.planner import plan_optimal
from htc_plan.output.files import jsonable
from htc_plan.output.htmlpage import page
from htc_plan.output.report import WIDTH, compare_table, solver_text, summary
from htc_plan.planners.analytic import plan_analytic

M = default_machine()
STEP = Demand(np.array([0.0, 1.0, 2.0, 5.0]), np.array([[0, 0, 1.4], [0, 0, 1.4], [0, 0, 3.5], [0, 0, 3.5]]))


@pytest.mark.parametrize("stats, max_iter, status", [
    ({"return_status": 0, "success": True, "iter_count": 20}, 100, SolverStatus.SUCCEEDED),
    ({"return_status": 1, "success": False, "iter_count": 4}, 3, SolverStatus.MAX_ITERATIONS),
    ({"return_status": 1, "success": False, "iter_count": 2}, 100, SolverStatus.LINE_SEARCH_FAILED),
    ({"return_status": "Maximum_Iterations_Exceeded", "success": False, "iter_count": 3}, 3,
     SolverStatus.MAX_ITERATIONS),
])
def test_fatrop_and_ipopt_statuses_in_words(stats, max_iter, status):
    """fatrop returns 1 both at its iteration limit and when its line search fails (it has no
    restoration phase): told apart by the iteration count."""
    assert SolverStatus.of(stats, max_iter) is status


def test_iterations_add_up_over_guesses_and_handovers():
    """--max-iter 3: the banded solve stops, IPOPT goes on, a second guess is tried; the total is
    the sum of the parts, each named in the text."""
    plan = plan_optimal(Problem("step", M, STEP).with_settings(max_iter=3))
    s = plan.solver
    attempts = s.attempts
    assert len(attempts) >= 2 and attempts[0].label == "analytic guess"
    assert s.iterations == sum(a.iterations + (a.handover.ipopt_iterations if a.handover else 0) for a in attempts)
    text = solver_text(plan)
    assert f"{s.iterations} iterations (" in text and "quasi-static guess" in text
    if s.handovers:
        assert "IPOPT went on" in text
    extra = s.as_dict()["extra"]  # summary.json's spellings, as before the report was typed
    assert [a["attempt"] for a in extra["attempts"]] == [a.label for a in attempts]
    assert extra["fallbacks_to_ipopt"] == [str(h.reason) for h in s.handovers]


def test_a_marching_planner_reports_no_iterations():
    problem = Problem("step", M, STEP)
    plan = plan_analytic(problem)
    assert plan.solver.iterations == 0 and plan.solver.extra["steps"] == len(plan.t)
    assert "iteration" not in solver_text(plan)
    info = jsonable(summary(problem, outcome(plan, M), 0.0))
    assert "iterations" not in page(info, {})


@pytest.mark.parametrize("option", [["--solver", "ipopt"], ["--max-iter", "5"], ["--warm-start", "analytic"],
                                    ["--control-dt", "0.1"], ["--time-limit", "3"]])
def test_optimal_options_with_another_method_are_a_usage_error(tmp_path, option):
    demand = tmp_path / "d.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,1.4\n4,0,0,1.4\n")
    res = subprocess.run([sys.executable, "-m", "htc_plan.cli", "plan", str(demand), "--method", "analytic",
                          *option, "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.count("\n") == 1 and option[0] in res.stderr and "optimal planner" in res.stderr
    assert not (tmp_path / "o" / "plan.csv").exists()


def test_compare_table_fits_100_columns():
    limits = [f"{j}.{q}" for j in ("arm", "roll", "pitch") for q in ("acceleration", "jerk", "speed")]
    row = {"tracking": {a: {"rms": 1.23456e-15, "max": 0.123456} for a in ("gx", "gy", "gz", "|g|")},
           "coupled_peak": 21.6543, "run_time_s": 12.3456, "violated": limits, "binding": limits}
    rows = [dict(row, method=m) for m in ("analytic", "limited", "optimal", "optimal coupled_weight=0.1")]
    text = compare_table(rows)
    assert max(len(line) for line in text.splitlines()) <= WIDTH
    assert "optimal coupled_weight=0.1" in text and all(name in text for name in limits)
