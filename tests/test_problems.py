"""Every shipped problem plans, keeps every limit on the output grid, and says where and why it
departs from the demand; and the diagnosis before planning."""

from pathlib import Path

import numpy as np
import pytest

from htc_plan.checks.diagnose import diagnose, sustained_onset
from htc_plan.checks.verify import deviations, verify
from htc_plan.model.demand import Demand, seat_to_cabin
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem, load_problem
from htc_plan.optimal.planner import plan_optimal

PROBLEMS = sorted((Path(__file__).resolve().parents[1] / "problems").glob("*.toml"))
M = default_machine()


@pytest.mark.parametrize("path", PROBLEMS, ids=[p.stem for p in PROBLEMS])
def test_every_problem_plans_within_every_limit(path):
    problem = load_problem(path)
    plan = plan_optimal(problem)
    v = verify(plan, problem.machine)
    assert plan.solver.success, plan.solver.message
    assert v.violated == ()
    findings = diagnose(problem)
    devs = deviations(plan, v)
    if findings:  # an infeasible demand: the plan departs, and the report says where and why
        assert devs and all(d.limits for d in devs if max(d.max_error.values()) > 0.5)


def test_library_has_the_published_profiles():
    names = {p.stem for p in PROBLEMS}
    assert len(names) >= 12
    for path in PROBLEMS:
        text = path.read_text()
        assert text.startswith("#") and ("Source" in text or "source" in text or "paper" in text)


def test_seat_back_turns_body_loads_into_cabin_loads():
    """A pilot reclined by β at rest (cabin (0, 0, 1)) feels +Gx = sin β, Gz = cos β; so a body
    load (0, 0, G) needs the cabin load (−G sin β, 0, G cos β)."""
    b = np.radians(65)
    body = Demand(np.array([0.0, 1.0]), np.array([[0.0, 0.0, 10.0], [np.sin(b), 0.0, np.cos(b)]]))
    cabin = seat_to_cabin(body, 65.0).g
    assert np.allclose(cabin[0], [-10 * np.sin(np.radians(65)), 0.0, 10 * np.cos(np.radians(65))])
    assert np.allclose(cabin[1], [0.0, 0.0, 1.0])
    burton = load_problem(PROBLEMS[0].parent / "burton-sacm-65deg.toml")
    assert burton.demand.g[:, 0].min() == pytest.approx(-10 * np.sin(np.radians(65)))


def test_arm_cannot_start_fast_from_1g():
    """From 1 g at 6 g/s the arm that tracks |G| exactly needs more than 2.82 rad/s² (HTC-07's arm
    limit, paper Table 1); from the 1.4 g baseline it does not."""
    def problem(start):
        t = np.array([0.0, 2.0, 2.0 + (7 - start) / 6, 20.0])
        g = np.array([[0, 0, start], [0, 0, start], [0, 0, 7.0], [0, 0, 7.0]])
        return Problem("onset", M, Demand(t, g))

    kinds = [f.kind for f in diagnose(problem(1.0))]
    assert "arm-onset" in kinds
    finding = next(f for f in diagnose(problem(1.0)) if f.kind == "arm-onset")
    assert finding.worst > M.arm.max_acceleration and "baseline" in finding.advice
    assert "arm-onset" not in [f.kind for f in diagnose(problem(1.4))]
    # the sustained bound is 0 at 1 g (the radial term cannot grow) and grows with the level
    rates = sustained_onset(M, np.array([1.0, 1.4, 2.1, 6.0]))
    assert rates[0] == 0.0 and np.all(np.diff(rates) > 0)


def test_gz_reversal_needs_time_to_turn_the_cabin():
    """+2 Gz to −2 Gz (with 0.3 g of Gx) in 0.5 s: the cabin turns by about 160° between 90 % of
    each plateau; rest to rest under 8 rad/s² (pitch, paper Table 1) that takes 2·sqrt(θ/8)."""
    t = np.array([0.0, 3.0, 3.5, 8.0])
    g = np.array([[0.3, 0, 2.0], [0.3, 0, 2.0], [0.3, 0, -2.0], [0.3, 0, -2.0]])
    rev = [f for f in diagnose(Problem("rev", M, Demand(t, g))) if f.kind == "gz-reversal"]
    assert len(rev) == 1
    turn = 2 * np.arctan2(1.8, 0.3)  # between (0.3, 0, 1.8) and (0.3, 0, -1.8)
    assert rev[0].limit == pytest.approx(2 * np.sqrt(turn / 8), rel=0.02)
    assert rev[0].worst == pytest.approx(0.45, abs=0.01)
