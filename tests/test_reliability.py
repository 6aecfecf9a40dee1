"""Solver faults, interrupted runs, outputs that never lose data, and properties of every planner."""

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import levels, step_problem
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from oracle import judge_plan

from htc_plan.checks.verify import verify
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.plan import read_plan_csv
from htc_plan.model.problem import Problem
from htc_plan.optimal.planner import plan_optimal
from htc_plan.planners.analytic import plan_analytic
from htc_plan.planners.limited import plan_limited

ROOT = Path(__file__).resolve().parents[1]
M = default_machine()
STEP = Demand(np.array([0.0, 2.0, 3.0, 6.0]), np.array([[0, 0, 1.4], [0, 0, 1.4], [0, 0, 4.0], [0, 0, 4.0]]))


@pytest.mark.parametrize("case, status", [
    ("nan", "Invalid_Number_Detected"),
    ("infeasible", "Infeasible_Problem_Detected"),
    ("time", "Maximum_WallTime_Exceeded"),
    ("iterations", "Maximum_Iterations_Exceeded"),
])
def test_solver_faults_are_results_with_reasons(case, status):
    """A NaN in the problem's functions, a problem with no feasible point (a Gz range that excludes
    the 1.4 g start), a time limit and an iteration limit: each a result with a reason."""
    p = Problem("fault", M, STEP)
    if case == "nan":
        p = p.with_settings(weights=(float("nan"), 1.0, 1.0))
    elif case == "infeasible":
        p = replace(p, machine=replace(M, gz=replace(M.gz, min_g=2.0)))
    elif case == "time":
        p = p.with_settings(time_limit_s=0.001)  # a few iterations at most
    else:
        p = p.with_settings(max_iter=2)
    plan = plan_optimal(p)
    assert not plan.solver.success
    assert plan.solver.status == status and "did not converge" in plan.solver.message


def test_time_limit_on_the_command_line(tmp_path):
    problem = str(ROOT / "problems" / "paper-verification.toml")
    res = subprocess.run([sys.executable, "-m", "htc_plan.cli", "plan", problem, "--time-limit", "0.05",
                          "--out", str(tmp_path)], capture_output=True, text=True)
    assert res.returncode == 1 and "Traceback" not in res.stderr
    info = json.loads((tmp_path / "summary.json").read_text())
    assert info["success"] is False and "time limit of 0.05 s" in info["solver"]["message"]


def digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.mark.slow
def test_interrupted_run_leaves_the_earlier_output(tmp_path):
    """Ctrl-C in the middle of a solve: exit 130, the earlier plan untouched, no temporary files."""
    cli = [sys.executable, "-m", "htc_plan.cli", "plan"]
    first = [*cli, str(ROOT / "problems" / "paper-verification.toml"), "--method", "analytic", "--force"]
    assert subprocess.run([*first, "--out", str(tmp_path)], capture_output=True).returncode in (0, 1)
    before = digest(tmp_path)
    profile = ROOT / "benchmarks" / "profiles" / "ten-minute-sequence.toml"
    long_run = [*cli, str(profile), "--out", str(tmp_path), "--verbose"]
    proc = subprocess.Popen(long_run, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    for line in proc.stdout:  # the solver's iteration lines: interrupt in the middle of the solve
        if re.match(r"\s*2\s+f ", line):
            break
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "interrupted" in err
    assert digest(tmp_path) == before


def test_failed_plan_does_not_replace_a_good_one(tmp_path):
    demand = tmp_path / "step.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,1.4\n2,0,0,1.4\n3,0,0,4\n6,0,0,4\n")
    cli = [sys.executable, "-m", "htc_plan.cli", "plan", str(demand), "--out", str(tmp_path / "o")]
    assert subprocess.run(cli, capture_output=True).returncode == 0
    good = digest(tmp_path / "o")
    bad = subprocess.run([*cli, "--method", "optimal", "--max-iter", "1"], capture_output=True, text=True)
    assert bad.returncode == 1 and "kept the earlier successful plan" in bad.stderr
    assert "Traceback" not in bad.stderr
    assert {k: v for k, v in digest(tmp_path / "o").items() if k in good} == good
    assert (tmp_path / "o" / "summary.failed.json").exists()
    forced = subprocess.run([*cli, "--max-iter", "1", "--force"], capture_output=True)
    assert forced.returncode == 1 and digest(tmp_path / "o")["summary.json"] != good["summary.json"]


def test_plan_csv_round_trip(tmp_path):
    plan = plan_analytic(Problem("rt", M, STEP))
    path = tmp_path / "plan.csv"
    path.write_text(plan.to_csv_text())
    back = read_plan_csv(path)
    for a, b in ((plan.t, back.t), (plan.joints, back.joints), (plan.g, back.g), (plan.g_ref, back.g_ref)):
        assert np.allclose(a, b, rtol=0, atol=1e-12)


@pytest.mark.slow
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(levels(6, 4, (-2.0, 9.0)), levels(6, 4, (-2.0, 9.0)), st.floats(0.5, 30.0), st.floats(0.3, 2.0))
def test_no_plan_marked_successful_breaks_a_limit(start, level, onset, hold):
    """For random demands, feasible or not, every planner's success flag is honest: by verify, and
    by the independent checker that judges the angle columns alone (tests/oracle.py; the limited
    planner's plans in tests/test_oracle_limited.py)."""
    p = step_problem(start, level, onset, hold)
    for planner in (plan_analytic, plan_limited, plan_optimal):
        plan = planner(p)
        if plan.solver.success:
            assert verify(plan, M).ok, (planner.__name__, [c.name for c in verify(plan, M).violated])
            if planner is not plan_limited:
                assert judge_plan(plan) == [], (planner.__name__, [str(f) for f in judge_plan(plan)])


def test_a_later_successful_plan_clears_a_stale_failed_one(tmp_path):
    demand = tmp_path / "step.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,1.4\n2,0,0,1.4\n3,0,0,4\n6,0,0,4\n")
    cli = [sys.executable, "-m", "htc_plan.cli", "plan", str(demand), "--out", str(tmp_path / "o")]
    assert subprocess.run(cli, capture_output=True).returncode == 0
    assert subprocess.run([*cli, "--max-iter", "1"], capture_output=True).returncode == 1
    assert (tmp_path / "o" / "plan.failed.csv").exists()
    assert subprocess.run(cli, capture_output=True).returncode == 0
    assert not (tmp_path / "o" / "plan.failed.csv").exists() and not (tmp_path / "o" / "summary.failed.json").exists()


def test_quiet_wins_over_verbose(capsys):
    from htc_plan.cli import main

    problem = Path(__file__).resolve().parents[1] / "problems" / "gor-9g.toml"
    assert main(["plan", str(problem), "--quiet", "--verbose"]) == 0
    assert capsys.readouterr().out == ""
