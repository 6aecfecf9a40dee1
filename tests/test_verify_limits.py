"""verify's checks that a mutation run found untested (benchmarks/mutation.py): the arm's top
speed, the cabin limits one at a time, the consistency of a rate with its accelerations, units."""

from dataclasses import replace

import numpy as np
import pytest

from htc_plan.checks.verify import verify
from htc_plan.model.demand import Demand
from htc_plan.model.machine import CabinLimits, default_machine
from htc_plan.model.plan import make_plan
from htc_plan.model.problem import Problem
from htc_plan.planners.analytic import plan_analytic

M = default_machine()


@pytest.fixture(scope="module")
def beyond_16g():
    """The exact arm for 17 g: steady sqrt(sqrt(17² − 1)·g/d) = 4.56 rad/s, past HTC-07's 4.42."""
    t = np.array([0.0, 1.0, 3.0, 6.0])
    return plan_analytic(Problem("17g", M, Demand(t, np.array([[0, 0, 1.4], [0, 0, 1.4], [0, 0, 17.0], [0, 0, 17.0]]))))


def test_the_top_speed_is_checked(beyond_16g):
    c = verify(beyond_16g, M).check("arm.speed")
    assert c.violated and c.unit == "rad/s" and c.peak == pytest.approx(4.56, abs=0.01)
    assert c.windows and c.windows[0][0] > 1.0


@pytest.mark.parametrize("limits", [CabinLimits(max_rate=0.1), CabinLimits(max_coupled=0.1)], ids=["rate", "coupled"])
def test_each_cabin_limit_alone_is_checked(beyond_16g, limits):
    """A machine that limits only the cabin's rate, or only its cross-coupled acceleration: that
    check exists and, with the arm spinning at over 4 rad/s, breaks."""
    v = verify(beyond_16g, replace(M, cabin=limits))
    name = "cabin.rate" if limits.max_rate is not None else "cabin.coupled"
    assert [c.name for c in v.checks if c.name.startswith("cabin.")] == [name]
    assert v.check(name).violated
    assert v.check(name).unit == ("rad/s" if name == "cabin.rate" else "rad/s²")


def constant_jerk_plan(jerk: float, n: int = 200, dt: float = 0.005):
    """Pitch moving at a constant jerk (rad/s³), every column exact; arm and roll at rest at 1 g."""
    t = np.arange(n) * dt
    joints = np.zeros((n, 9))
    joints[:, 6], joints[:, 7], joints[:, 8] = jerk * t**3 / 6, jerk * t**2 / 2, jerk * t
    return t, joints


def test_a_rate_step_beyond_its_accelerations_is_inconsistent():
    """An exact motion at 40 rad/s³ passes; a step of its rate 0.25·dt·(Δθ̈ per step) beyond what
    the accelerations at the step's ends allow (|Δθ̈|/2, plus J·dt/4 for a kink) is found."""
    t, joints = constant_jerk_plan(40.0)
    ref = np.tile([0.0, 0.0, 1.0], (len(t), 1))
    exact = make_plan(t, joints, ref, M, "file")
    assert not verify(exact, M).check("pitch.consistency").violated
    dt, k = t[1] - t[0], 100
    joints[k:, 7] += 0.25 * dt  # Δrate/dt exceeds the mean acceleration by 0.25 rad/s² at step k
    c = verify(make_plan(t, joints, ref, M, "file"), M).check("pitch.consistency")
    assert c.violated and c.peak_time_s == pytest.approx(t[k])


def test_units_of_the_checks(beyond_16g):
    v = verify(beyond_16g, M)
    assert v.check("g.magnitude").unit == "g" and v.check("arm.jerk").unit == "rad/s³"
    assert v.check("gz.onset").unit == "g/s" and v.check("pitch.angle").unit == "rad"


def test_tracking_is_judged_at_the_plan_point(beyond_16g):
    """A plan for the heart (0.3 m below the gimbal centre): its tracking errors are those of G at
    that point (eq of model.md: G_r = G_C + (α×r + ω×(ω×r))/g), not at the centre."""
    from htc_plan.model.plan import achieved_g

    heart = replace(beyond_16g, point_m=(0.0, 0.0, -0.3))
    at_heart = achieved_g(heart.joints, M, heart.point_m)
    assert not np.allclose(at_heart, beyond_16g.g)
    err = verify(heart, M).error("gz")
    assert err.max == pytest.approx(np.abs(at_heart[:, 2] - heart.g_ref[:, 2]).max(), rel=1e-12)


def test_an_arm_without_a_top_speed_has_no_speed_bound():
    """A machine whose arm has no top speed: arm.speed is checked with no bound (it passes at any
    speed), and the rest of the checks are the same as with one."""
    m = default_machine()
    problem = Problem("fast", m, Demand(np.array([0.0, 5.0]), np.array([[0.0, 0.0, 1.4], [0.0, 0.0, 1.4]])))
    plan = plan_analytic(problem)
    free = replace(m, arm=replace(m.arm, max_speed=None))
    with_top, without = verify(plan, m), verify(plan, free)
    speed = next(c for c in without.checks if c.name == "arm.speed")
    assert speed.high == np.inf and speed.low == -np.inf and not speed.violated and not speed.binding
    assert [c.name for c in with_top.checks] == [c.name for c in without.checks]
