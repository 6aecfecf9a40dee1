"""What each limit costs: the multipliers' predictions against re-solves, signs, and --machine-limit."""

import json
from dataclasses import replace

import numpy as np
import pytest

import htc_plan
from htc_plan.cli import main
from htc_plan.model.variants import with_value
from htc_plan.optimal.sensitivity import Predictor, changed, sensitivities
from htc_plan.output.costs import sensitivity_text
from htc_plan.output.htmlpage import sensitivity_section
from htc_plan.planning import solve

SHORT_CSV = "t,gx,gy,gz\n0,0,0,1.4\n1,0,0,1.4\n2,0.5,0.2,2.5\n4,0.5,0.2,2.5\n6,0,0,1.6\n"  # = short_problem


def solved_of(problem, **settings):
    return solve(problem.with_settings(**settings) if settings else problem).solved


@pytest.fixture(scope="module")
def short_solved(short_problem):
    return solved_of(short_problem)


@pytest.fixture(scope="module")
def short_costs(short_solved):
    return sensitivities(short_solved, re_solve=True)


def test_the_binding_limit_is_found_and_its_multipliers_are_trusted(short_solved, short_costs):
    binding = {c.name for c in htc_plan.verify(short_solved.plan, short_solved.problem.machine).binding}
    assert binding and binding <= {s.limit for s in short_costs}
    assert all(s.multipliers == "banded" and s.predicted is not None for s in short_costs)


def test_predicted_matches_the_re_solve(short_costs):
    """The objective's change and the largest error after 10 % more of a binding limit, predicted
    from the multipliers, within a tenth of the change the re-solve finds."""
    for s in short_costs:
        gain = s.now.objective - s.resolved.objective
        assert gain > 1e-3 * s.now.objective, s.key  # binding: the re-solve gains something
        assert abs(s.predicted.objective - s.resolved.objective) <= 0.1 * gain, s.key
        moved = abs(s.now.max_error_g - s.resolved.max_error_g)
        assert abs(s.predicted.max_error_g - s.resolved.max_error_g) <= 0.1 * moved + 1e-5, s.key


def test_raising_a_binding_limit_never_raises_the_objective(short_costs):
    for s in short_costs:
        assert s.slope < 0 and s.predicted.objective <= s.now.objective
        assert s.resolved.objective <= s.now.objective * (1 + 1e-9) and s.resolved.success


def test_a_limit_that_does_not_bind_costs_nothing(short_solved):
    for s in sensitivities(short_solved, keys=["gx.onset", "arm.acceleration"], re_solve=True):
        assert abs(s.predicted.objective - s.now.objective) <= 1e-4 * s.now.objective, s.key
        assert abs(s.resolved.objective - s.now.objective) <= 1e-6 * s.now.objective, s.key
        assert abs(s.predicted.max_error_g - s.now.max_error_g) <= 1e-6, s.key


@pytest.mark.parametrize("solver", ["ipopt", "fatrop"])
def test_shooting_multipliers_agree_with_the_banded_ones(short_problem, short_solved, solver):
    """The same NLP's multipliers from two solvers (casadi's lam_g sign convention converted)."""
    other = sensitivities(solved_of(short_problem, solver=solver), keys=["pitch.jerk"])[0]
    banded = sensitivities(short_solved, keys=["pitch.jerk"])[0]
    assert other.multipliers == solver
    assert other.slope == pytest.approx(banded.slope, rel=1e-3)
    assert other.predicted.objective == pytest.approx(banded.predicted.objective, rel=1e-5)


def test_no_multipliers_to_trust_means_no_prediction(short_solved):
    fake = replace(short_solved, solution=replace(short_solved.solution, duals=None))
    s = sensitivities(fake, keys=["pitch.jerk"])[0]
    assert s.predicted is None and s.slope is None and "no multipliers" in s.multipliers


def test_the_lagrangian_change_of_a_bound_is_minus_its_multipliers(short_solved):
    """For a limit that enters only as a bound, ΔL = −Σ λ·Δbound exactly (scaled rows)."""
    pred = Predictor(short_solved)
    m = short_solved.problem.machine
    rows = [i for i, n in enumerate(pred.d.row_names) if n == "pitch.acceleration"]
    lam = (pred.lam_low[:, rows] + pred.lam_high[:, rows]).sum()
    bound = pred.optimum.hi[0, rows[0]]  # scaled: the margin (the row is divided by the limit)
    expected = -lam * bound * 0.1
    assert pred.lagrangian_change(with_value(m, "pitch.acceleration", 1.1 * m.pitch.max_acceleration)) == \
        pytest.approx(expected, rel=1e-9, abs=1e-15)


def test_a_range_bottom_is_lowered():
    assert changed(-3.0, "gz.min_g") == pytest.approx(-3.3) and changed(8.0, "pitch.acceleration") == 8.8


def test_the_text_and_the_page_name_every_record(short_costs):
    records = [s.as_dict() for s in short_costs]
    text = sensitivity_text(records)
    assert "raise pitch.jerk 80 → 88 rad/s³" in text and "predicted" in text
    page = sensitivity_section({"sensitivity": records})
    assert "id='sensitivity'" in page and "pitch.jerk" in page
    assert sensitivity_section({}) == ""
    assert "no machine limit binds" in sensitivity_text([])
    assert "not priced: g.magnitude (|G| >= 1 g" in sensitivity_text(records, binding=("g.magnitude", "pitch.jerk"))


@pytest.fixture()
def short_csv(tmp_path):
    path = tmp_path / "short.csv"
    path.write_text(SHORT_CSV)
    return str(path)


def test_plan_sensitivity_writes_the_ranked_records(short_csv, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["plan", short_csv, "--sensitivity", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "what each limit costs" in text and "raise pitch.jerk" in text
    assert text.index("what each limit costs") > text.index("g.magnitude")  # after the limit table
    info = json.loads((out / "summary.json").read_text())
    rec = info["sensitivity"][0]
    assert rec["key"] == "pitch.jerk" and rec["changed_value"] == pytest.approx(88.0)
    assert rec["resolved"]["objective"] < rec["now_objective"] and rec["predicted"] is not None
    assert info["machine_variant"] == {}


def test_machine_limit_changes_the_plan_and_is_recorded(short_csv, tmp_path, capsys):
    base, varied = tmp_path / "a", tmp_path / "b"
    assert main(["plan", short_csv, "--out", str(base), "--quiet"]) == 0
    assert main(["plan", short_csv, "--out", str(varied), "--machine-limit", "pitch.jerk=88",
                 "--machine-limit", "arm.acceleration=3"]) == 0
    assert "pitch.jerk=88" in capsys.readouterr().out
    a, b = (json.loads((d / "summary.json").read_text()) for d in (base, varied))
    assert b["machine_variant"] == {"pitch.jerk": 88.0, "arm.acceleration": 3.0}
    assert "pitch.jerk=88" in b["machine"]
    jerk = {d["name"]: d for d in b["limits"]}["pitch.jerk"]
    assert jerk["high"] == 88.0
    assert b["solver"]["objective"] < a["solver"]["objective"]
    # the re-solve of --sensitivity is this plan (arm.acceleration does not bind: it changes nothing)
    assert main(["plan", short_csv, "--sensitivity", "--out", str(tmp_path / "c"), "--quiet"]) == 0
    rec = json.loads((tmp_path / "c" / "summary.json").read_text())["sensitivity"][0]
    assert rec["key"] == "pitch.jerk"
    assert rec["resolved"]["objective"] == pytest.approx(b["solver"]["objective"], rel=1e-5)
    assert rec["now_objective"] == pytest.approx(a["solver"]["objective"], rel=1e-12)


@pytest.mark.parametrize("arg, says", [("pitch.accel=3", "KEY one of"),
                                       ("pitch.acceleration=-1", "must not be negative"),
                                       ("gz.max_g=0.5", "at-rest load"), ("pitch.jerk=fast", "must be a number")])
def test_a_bad_machine_limit_exits_2_with_one_line(short_csv, tmp_path, capsys, arg, says):
    assert main(["plan", short_csv, "--machine-limit", arg, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and says in err and "--machine-limit" in err
    assert not (tmp_path / "x" / "summary.json").exists()


def test_sensitivity_needs_the_optimal_planner(short_csv, capsys):
    assert main(["plan", short_csv, "--method", "limited", "--sensitivity"]) == 2
    assert "--sensitivity" in capsys.readouterr().err


def test_a_binding_g_range_names_its_side(short_problem):
    """A machine whose Gx range ends at 0.4 g under a 0.5 g demand: the top of the range binds
    (not its bottom), and 10 % more of it buys back part of the 0.1 g."""
    m = with_value(short_problem.machine, "gx.max_g", 0.4)
    costs = sensitivities(solved_of(replace(short_problem, machine=m)), re_solve=True)
    keys = [s.key for s in costs]
    assert "gx.max_g" in keys and "gx.min_g" not in keys
    s = costs[keys.index("gx.max_g")]
    assert s.changed_value == pytest.approx(0.44) and s.slope < 0
    assert s.now.max_error_g == pytest.approx(0.1, abs=0.01) and s.resolved.max_error_g == pytest.approx(0.06, abs=0.01)
    assert abs(s.predicted.objective - s.resolved.objective) <= 0.1 * (s.now.objective - s.resolved.objective)


def test_compare_takes_a_machine_limit_too(short_csv, tmp_path, capsys):
    assert main(["compare", short_csv, "--machine-limit", "pitch.jerk=88", "--out", str(tmp_path)]) == 0
    assert "machine: HTC-07 (pitch.jerk=88)" in capsys.readouterr().out
    info = json.loads((tmp_path / "optimal" / "summary.json").read_text())
    assert info["machine_variant"] == {"pitch.jerk": 88.0}


def test_the_hand_over_keeps_multipliers_of_the_same_rows(short_problem, short_solved):
    """IPOPT continuing on the spline NLP from the banded optimum (the hand-over path) hands back
    the same multipliers, row by row (its lam_g laid out interval by interval)."""
    from htc_plan.optimal.backends import Options, backend
    from htc_plan.optimal.planner import terms_of

    s = short_problem.settings
    b = backend(short_problem.machine, short_solved.grid, terms_of(short_problem),
                Options(s.solver, s.max_iter, s.tol, None, False))
    more = b.continue_with_ipopt(short_solved.task, short_solved.solution.y, short_solved.factors)
    d0, d1 = short_solved.solution.duals, more.duals
    assert more.converged and d1.source == "ipopt"
    signed = d0.high - d0.low
    assert np.abs((d1.high - d1.low) - signed).max() <= 1e-3 * np.abs(signed).max()
