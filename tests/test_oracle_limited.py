"""The limited planner's plans judged by the independent checker (tests/oracle.py) from their angle
columns alone. Issue 14: its hand-overs between following the target and ruckig once left the
states inconsistent, the columns within the limits and the angles not."""

from helpers import levels, step_problem
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from oracle import judge_plan

from htc_plan.planners.limited import plan_limited

JOINT_LIMITS = ("arm.acceleration", "roll.acceleration", "pitch.acceleration", "arm.speed", "roll.angle",
                "pitch.angle")


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(levels(6, 4, (-2.0, 9.0)), levels(6, 4, (-2.0, 9.0)), st.floats(0.5, 40.0), st.floats(0.2, 3.0))
def test_joint_limits_hold_in_the_angles(start, level, onset, hold):
    """Its docstring: joint accelerations, arm speed and angle ranges always hold, successful
    plan or not; judged here from the angles, not from the acceleration columns."""
    found = [f for f in judge_plan(plan_limited(step_problem(start, level, onset, hold)))
             if f.name in JOINT_LIMITS]
    assert found == [], [str(f) for f in found]


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(levels(6, 4, (-2.0, 9.0)), levels(6, 4, (-2.0, 9.0)), st.floats(0.5, 30.0), st.floats(0.3, 2.0))
def test_no_limited_plan_marked_successful_breaks_a_limit(start, level, onset, hold):
    plan = plan_limited(step_problem(start, level, onset, hold))
    if plan.solver.success:
        assert judge_plan(plan) == [], [str(f) for f in judge_plan(plan)]
