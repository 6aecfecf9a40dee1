"""The limited planner (ruckig): the paper's "largest achievable link accelerations"."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import levels, step_problem
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from htc_plan.checks.verify import verify
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem, load_problem
from htc_plan.planners.limited import plan_limited

M = default_machine()
PROBLEMS = sorted((Path(__file__).resolve().parents[1] / "problems").glob("*.toml"))
JOINT_LIMITS = ("arm.acceleration", "roll.acceleration", "pitch.acceleration", "arm.speed",
                "roll.angle", "pitch.angle")


def keeps_joint_limits(plan, machine):
    v = verify(plan, machine)
    return [c.name for c in v.violated if c.name in JOINT_LIMITS]


@pytest.mark.parametrize("path", PROBLEMS, ids=[p.stem for p in PROBLEMS])
def test_joint_limits_hold_on_every_shipped_problem(path):
    p = load_problem(path)
    assert keeps_joint_limits(plan_limited(p), p.machine) == []


def test_verification_profile_follows_closely_but_lags(verification_problem):
    """Pure Gz (paper, section 7): the joints stay in their limits; the arm keeps |G| within a
    few tenths of a g, the lag of acceleration-limited roll and pitch shows in Gx and Gy."""
    plan = plan_limited(verification_problem)
    v = verify(plan, M)
    assert keeps_joint_limits(plan, M) == []
    assert v.error("|g|").max < 0.5
    assert 0.01 < v.error("gx").max


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(levels(6, 4, (-2.0, 9.0)), levels(6, 4, (-2.0, 9.0)), st.floats(0.5, 40.0), st.floats(0.2, 3.0))
def test_joint_limits_hold_on_random_demands(start, level, onset, hold):
    """Derandomized: the same examples every run, so that CI does not depend on what a random
    search happens to find (the known counter-examples are the next test's)."""
    assert keeps_joint_limits(plan_limited(step_problem(start, level, onset, hold)), M) == []


def step_demand():
    t = np.array([0.0, 1.0, 1.2, 4.0])
    return Demand(t, np.array([[0, 0, 1.4], [0, 0, 1.4], [2.0, 1.0, 4.0], [2.0, 1.0, 4.0]]))


def test_constant_demand_sits_on_its_target():
    """Targets within round-off (1e-12) of the current state: no motion, no error."""
    p = Problem("flat", M, Demand(np.array([0.0, 3.0]), np.array([[0.5, 0.2, 2.0], [0.5, 0.2, 2.0]])))
    plan = plan_limited(p)
    assert np.abs(plan.g - plan.g_ref).max() < 1e-9


def test_locked_axis():
    """A joint with an acceleration limit of zero stays where it starts."""
    m = replace(M, roll=replace(M.roll, max_acceleration=0.0))
    plan = plan_limited(Problem("locked", m, step_demand()))
    assert np.all(plan.column("phi") == plan.column("phi")[0]) and np.all(plan.column("phi_dd") == 0)
    assert keeps_joint_limits(plan, m) == []


def test_beyond_ruckig_duration_cap_and_targets_outside_the_range():
    """A pitch limit so small that reaching the target takes longer than ruckig's duration cap
    (about 7.6e3 s), and a pitch range that excludes the target: no RuckigError escapes."""
    tiny = replace(M, pitch=replace(M.pitch, max_acceleration=1e-9, min_angle=-0.05, max_angle=0.05))
    plan = plan_limited(Problem("tiny", tiny, step_demand()))
    assert keeps_joint_limits(plan, tiny) == []
    assert plan.solver.status == "done" and plan.solver.extra["fallback_steps"] > 0


@pytest.mark.xfail(strict=True, reason="known defect: near the ±2π pitch range the jerk-limited motion cannot "
                   "stop where the analytic target does and runs past the bound")
@pytest.mark.parametrize(("start", "level"), [((0.0, 0.0, -0.25), (1.0, 0.0, 1.0)),
                                              ((0.0, 0.0, -1.0), (1.0, 2.0, 1.0))])
def test_limited_plan_leaves_the_pitch_range_near_the_bound(start, level):
    assert keeps_joint_limits(plan_limited(step_problem(start, level, 1.0, 1.0)), M) == []
