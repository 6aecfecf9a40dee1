"""The one table of planner settings: the problem file, the command line, --vs and the Python API
check a value by the same rule and say it in the same words."""

from __future__ import annotations

import pytest

from htc_plan.cli import main
from htc_plan.model.errors import ProblemError
from htc_plan.model.problem import PlannerSettings, load_problem, variation
from htc_plan.model.settings import SETTINGS, form

FILE = """name = "s"
[demand]
start_g = [0.0, 0.0, 1.4]
[[demand.gz]]
level_g = 1.4
hold_s = 1.0
[planner]
{line}
"""
# (key, a value a file may hold, a value it may not) for every setting
CASES = [("method", '"limited"', '"magic"'), ("arm_offset", '"elliptic"', '"series"'),
         ("control_dt_s", "0.1", "0.001"), ("weights", "[1.0, 0.0, 2.0]", "[0.0, 0.0, 0.0]"),
         ("regularisation", "0.5", "2.0"), ("solver", '"ipopt"', '"snopt"'), ("warm_start", '"limited"', '"zero"'),
         ("max_iter", "20", "2.5"), ("tol", "1e-6", "0.0"), ("time_limit_s", "3.0", "-1.0"),
         ("rate_weight", "1.0", "-1.0"), ("coupled_weight", "0.1", "1e7"), ("cone_deg", "10.0", "46.0")]


def test_every_setting_is_in_the_table_and_its_default_keeps_its_own_rule():
    assert [c[0] for c in CASES] == list(SETTINGS)
    defaults = PlannerSettings()
    for key, s in SETTINGS.items():
        value = getattr(defaults, key)
        assert s.check(None if value is None else s.default, 200.0, "t") == (value if value is None or
                                                                                s.kind != "weights" else value)


@pytest.mark.parametrize("key, good, bad", CASES, ids=[c[0] for c in CASES])
def test_a_file_and_the_api_read_a_setting_by_its_rule(key, good, bad, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(FILE.format(line=f"{key} = {good}"))
    problem = load_problem(path)
    assert str(getattr(problem.settings, key)) != "" and problem.settings != PlannerSettings()
    path.write_text(FILE.format(line=f"{key} = {bad}"))
    with pytest.raises(ProblemError) as file_error:
        load_problem(path)
    assert file_error.value.key == f"planner.{key}" and file_error.value.rule == SETTINGS[key].rule(200.0)
    import tomllib

    value = tomllib.loads(f"x = {bad}")["x"]
    with pytest.raises(ProblemError) as api_error:
        problem.configured({key: value})
    assert api_error.value.rule == file_error.value.rule and api_error.value.key == key


def test_the_command_line_checks_by_the_same_rule(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(FILE.format(line=""))
    for flag, value, key in (("--control-dt", "0.001", "control_dt_s"), ("--max-iter", "0", "max_iter"),
                             ("--time-limit", "-3", "time_limit_s"), ("--max-iter", "many", "max_iter")):
        assert main(["plan", str(path), flag, value]) == 2
        err = capsys.readouterr().err
        assert err == f"htc-plan: command line: {flag} = {value}: {SETTINGS[key].rule(200.0)}\n"


def test_text_is_parsed_only_where_it_is_text(tmp_path):
    """The command line's "0.1" is a number; a file's "0.1" (a TOML string) is not."""
    s = SETTINGS["cone_deg"]
    assert s.check("10", 200.0, "command line", text=True) == 10.0
    with pytest.raises(ProblemError):
        s.check("10", 200.0, "f.toml")
    assert SETTINGS["weights"].check("1,0,2", 200.0, "command line", text=True) == (1.0, 0.0, 2.0)
    with pytest.raises(ProblemError):
        SETTINGS["weights"].check("1,0,2", 200.0, "f.toml")
    with pytest.raises(ProblemError):
        SETTINGS["max_iter"].check(True, 200.0, "f.toml")


def test_the_range_of_the_control_step_follows_the_output_rate():
    s = SETTINGS["control_dt_s"]
    assert s.bounds(100.0) == (0.01, 10.0) and "the output step 0.01 s" in s.rule(100.0)
    assert s.check(0.01, 100.0, "f") == 0.01
    with pytest.raises(ProblemError):
        s.check(0.005, 100.0, "f")


def test_vs_changes_only_the_settings_marked_for_it(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(FILE.format(line=""))
    problem = load_problem(path)
    assert variation(problem, "cone_deg=10").settings.cone_deg == 10.0
    with pytest.raises(ProblemError, match="the key must be one of control_dt_s, regularisation"):
        variation(problem, "max_iter=3")
    with pytest.raises(ProblemError, match="from 0 to 45 °"):
        variation(problem, "cone_deg=90")


def test_the_form_lists_every_setting_with_its_rule():
    rows = form(50.0)
    assert [r["key"] for r in rows] == list(SETTINGS)
    by = {r["key"]: r for r in rows}
    assert by["control_dt_s"]["low"] == 0.02 and by["solver"]["choices"] == ["banded", "ipopt", "fatrop"]
    assert by["max_iter"]["flag"] == "--max-iter" and by["max_iter"]["optimal_only"]
    assert all(r["rule"].startswith("must be") for r in rows)
