"""The package's Python API and the one planner protocol."""

import json
from pathlib import Path

import pytest

import htc_plan
from htc_plan.checks.verify import verify
from htc_plan.model.plan import Plan
from htc_plan.model.problem import PLANNERS, Method, Solver, WarmStart
from htc_plan.planners.base import Hooks, Planned
from htc_plan.planning import planner

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_example(tmp_path):
    problem = htc_plan.load_problem(ROOT / "problems" / "paper-verification.toml")
    plan = htc_plan.plan(problem)
    result = htc_plan.judge(plan, problem)
    assert result.success and result.code == 0 and result.verification.ok
    assert htc_plan.write_outputs(tmp_path, problem, result) == ""
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["exit_code"] == 0 and summary["method"] == "optimal"
    assert (tmp_path / "plan.csv").read_text().startswith("t,psi,psi_d,psi_dd")


def test_the_readme_python_api_runs_as_written(tmp_path, monkeypatch):
    """The README's Python API block, run as printed (its output folder moved to tmp_path)."""
    readme = (ROOT / "README.md").read_text()
    block = readme.split("## Python API", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    assert "htc_plan.solve(" in block and "htc_plan.configured(" in block
    monkeypatch.chdir(ROOT)
    space: dict[str, object] = {}
    exec(compile(block.replace('"out/verification"', repr(str(tmp_path))), "README.md", "exec"), space)
    assert space["problem"].settings.cone_deg == 10 and space["plan"].method is Method.LIMITED
    assert json.loads((tmp_path / "summary.json").read_text())["exit_code"] == space["result"].code == 0
    with pytest.raises(htc_plan.ProblemError) as error:
        htc_plan.configured(space["problem"], {"cone_deg": -1})
    assert error.value.key == "cone_deg"


@pytest.mark.parametrize("method", PLANNERS)
def test_every_planner_takes_the_same_call(method, short_problem):
    seen = []
    hooks = Hooks(on_iteration=lambda k, f: seen.append(k))
    planned = planner(method)(short_problem.with_settings(method=method), hooks)
    plan = planned.plan
    assert isinstance(planned, Planned) and isinstance(plan, Plan) and plan.method is method
    assert repr(planned.verification) == repr(verify(plan, short_problem.machine))  # the planner's is the plan's own
    assert len(plan.t) == len(short_problem.demand.grid(short_problem.rate_hz))
    assert (method is Method.OPTIMAL) == bool(seen)  # only the optimal planner iterates


def test_settings_are_enums_with_the_file_spellings():
    problem = htc_plan.load_problem(ROOT / "problems" / "paper-verification.toml")
    s = problem.with_settings(solver="ipopt", warm_start="quasi-static").settings
    assert s.solver is Solver.IPOPT and s.warm_start is WarmStart.QUASI_STATIC
    assert s.as_dict()["warm_start"] == "quasi-static" and json.dumps(s.as_dict())
    with pytest.raises(ValueError):
        problem.with_settings(solver="simplex")
