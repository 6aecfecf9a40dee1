"""The verdict in words at the end of plan, check, compare and verify, in summary.json and in
the HTML banner: what the exit code means for this problem."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from htc_plan.checks.diagnose import diagnose
from htc_plan.checks.outcome import outcome
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem
from htc_plan.output.htmlpage import page
from htc_plan.output.verdict import demand_verdict, plan_verdict
from htc_plan.planners.analytic import plan_analytic

ROOT = Path(__file__).resolve().parents[1]
M = default_machine()


def run(*args):
    return subprocess.run([sys.executable, "-m", "htc_plan.cli", *args], capture_output=True, text=True)


def demand_csv(path: Path, rows: str) -> str:
    path.write_text("t,gx,gy,gz\n" + rows)
    return str(path)


def test_plan_verdict_names_the_infeasible_demand_and_what_the_plan_holds(tmp_path):
    """12 g on Gx where the range is ±10 g: exit 1 because of the demand, and the plan holds at
    most 10 g there (in the text, summary.json and the HTML banner)."""
    demand = demand_csv(tmp_path / "gx.csv", "0,0,0,1.4\n2,0,0,1.4\n4,12,0,1.4\n7,12,0,1.4\n9,0,0,1.4\n10,0,0,1.4\n")
    res = run("plan", demand, "--out", str(tmp_path / "o"))
    assert res.returncode == 1, res.stderr
    info = json.loads((tmp_path / "o" / "summary.json").read_text())
    verdict = info["verdict"]
    assert verdict.startswith("exit 1: the demand asks for 12 g on gx, the machine's range is ±10 g, during ")
    held = float(verdict.split("the plan holds ")[1].split(" g")[0])
    assert 9.0 < held <= 10.0 + 1e-6 and "the plan itself keeps every limit" in verdict
    assert " ".join(res.stdout.split()).endswith(" ".join(verdict.split()))  # the text ends with it (wrapped)
    html = page(info, {})
    assert "id='verdict'" in html and "Exit 1: the demand asks for 12 g on gx" in html


def test_plan_verdict_names_the_worst_broken_limit_first():
    demand = Demand(np.array([0.0, 1.0, 1.5, 4.0]), np.array([[0, 0, 1.4], [0, 0, 1.4], [0, 0, 5.0], [0, 0, 5.0]]))
    problem = Problem("fast", M, demand)
    result = outcome(plan_analytic(problem), M, diagnose(problem))
    verdict = plan_verdict(result, M)
    assert result.code == 1 and verdict.startswith("exit 1: ")
    excess = {c.name: -c.margin / max(abs(c.high), 1.0) for c in result.verification.violated}
    worst = max(excess, key=excess.get)
    named = [part.split(" (")[0].removeprefix("the plan breaks ") for part in verdict.split("; ")
             if "the plan breaks" in part]
    assert named[0] == worst


def test_success_and_check_verdicts():
    demand = Demand(np.array([0.0, 4.0]), np.array([[0, 0, 1.4], [0, 0, 1.4]]))
    problem = Problem("flat", M, demand)
    result = outcome(plan_analytic(problem), M, diagnose(problem))
    assert result.code == 0 and plan_verdict(result, M).startswith("exit 0: the plan keeps every limit of HTC-07")
    assert demand_verdict((), M).startswith("exit 0: nothing in the demand is infeasible")


def test_check_compare_and_verify_end_with_their_verdict(tmp_path):
    low = demand_csv(tmp_path / "zero.csv", "0,0,0,1\n2,0,0,0\n4,0,0,0\n")
    res = run("check", low)
    assert res.returncode == 1 and "exit 1: the demand asks for |G| down to 0 g" in res.stdout
    step = demand_csv(tmp_path / "step.csv", "0,0,0,1.4\n2,0,0,1.4\n2.5,0,0,3\n5,0,0,3\n")
    res = run("compare", step, "--out", str(tmp_path / "c"))
    verdict = json.loads((tmp_path / "c" / "compare.json").read_text())["verdict"]
    assert verdict.startswith(f"exit {res.returncode} (the optimal plan's): ")
    res = run("verify", str(tmp_path / "c" / "analytic" / "plan.csv"), "--problem", step)
    assert res.returncode == 1 and "exit 1: the plan breaks " in res.stdout
