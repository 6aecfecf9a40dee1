"""The limited planner's limits as its docstring states them (the onset-derived arm jerk and
acceleration, the gimbal jerks, consistent fallback steps): written for faults the other tests
missed (issue 14, and the survivors of benchmarks/mutation.py)."""

from dataclasses import replace

import numpy as np
import pytest

from htc_plan.checks.verify import verify
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem
from htc_plan.planners.analytic import plan_analytic
from htc_plan.planners.limited import plan_limited


@pytest.mark.parametrize("own_jerk", [20.0, None], ids=["htc-07", "no-arm-jerk-limit"])
def test_arm_jerk_keeps_the_tangential_onset(verification_problem, own_jerk):
    """The tangential load changes at d·jerk/g (eq 5.1), and the pitch compensation turns it into
    Gx and Gz: the arm's jerk is held to min(Lx, Lz)·g/d = 10·9.81/8 = 12.26 rad/s³, below
    HTC-07's own 20 rad/s³ and with no arm jerk limit at all; the onset of 3 g/s to 6 g makes it
    bind."""
    m = verification_problem.machine
    m = replace(m, arm=replace(m.arm, max_jerk=own_jerk))
    plan = plan_limited(replace(verification_problem, machine=m))
    jerk = np.abs(np.diff(plan.column("psi_dd")) / np.diff(plan.t))
    bound = min(m.gx.max_onset, m.gz.max_onset) * m.gravity_m_per_s2 / m.arm_length_m
    assert jerk.max() <= bound * (1 + 1e-9)
    assert jerk.max() > 0.99 * bound


def test_arm_acceleration_keeps_the_radial_onset():
    """Eq 5.1: the radial load changes at 2·d·ψ̇·ψ̈/g; the planner holds it to the onset limit of
    the axis carrying the load (Gz, 14.5 g/s) by |ψ̈| <= L·g/(2·d·|ψ̇|). A 3 -> 12 g onset at
    14 g/s needs more at 3.8 rad/s, so the limit binds; it is set from the speed at the start of
    each 5 ms step, which the step's acceleration raises by under 0.5 %."""
    m = default_machine()
    t = np.array([0.0, 2.0, 2.0 + 9.0 / 14.0, 6.0])
    plan = plan_limited(Problem("radial", m, Demand(t, np.array([[0, 0, 3.0], [0, 0, 3.0], [0, 0, 12.0],
                                                                    [0, 0, 12.0]]))))
    radial = 2 * m.arm_length_m * np.abs(plan.column("psi_d") * plan.column("psi_dd")) / m.gravity_m_per_s2
    assert radial.max() <= m.gz.max_onset * 1.01
    assert radial.max() > m.gz.max_onset * 0.99


def test_starts_on_the_target_and_reports_its_steps():
    """A demand that moves from t = 0: the plan starts at rest on the analytic target's first roll
    and pitch (not a later sample's), its report counts the output steps, its method is 'limited'."""
    t = np.array([0.0, 1.0, 3.0])
    p = Problem("moving", default_machine(), Demand(t, np.array([[0.5, 0.3, 1.4], [1.0, 0.5, 2.5], [1.0, 0.5, 2.5]])))
    plan, target = plan_limited(p), plan_analytic(p)
    assert plan.joints[0, 3] == target.joints[0, 3] and plan.joints[0, 6] == target.joints[0, 6]
    assert target.joints[1, 3] != target.joints[0, 3]
    assert plan.method == "limited" and plan.solver.extra["steps"] == len(plan.t) - 1


def test_gimbal_jerks_keep_their_limits(verification_problem):
    """Roll and pitch follow the target only where its steps keep the jerk limits (80 rad/s³): on
    the verification profile they bind and hold."""
    plan = plan_limited(verification_problem)
    m = default_machine()
    for col, joint in (("phi_dd", m.roll), ("theta_dd", m.pitch)):
        jerk = np.abs(np.diff(plan.column(col)) / np.diff(plan.t))
        assert joint.max_jerk * 0.99 < jerk.max() <= joint.max_jerk * (1 + 1e-9)


def test_a_fallback_step_keeps_its_states_consistent():
    """Where ruckig declines (a pitch limit so small that the motion outlasts its duration cap), the
    fallback's bang step still moves rate by acceleration·dt and angle by its integral: verify's
    consistency check holds."""
    m = default_machine()
    tiny = replace(m, pitch=replace(m.pitch, max_acceleration=1e-9, min_angle=-0.05, max_angle=0.05))
    t = np.array([0.0, 1.0, 1.2, 4.0])
    d = Demand(t, np.array([[0, 0, 1.4], [0, 0, 1.4], [2.0, 1.0, 4.0], [2.0, 1.0, 4.0]]))
    plan = plan_limited(Problem("tiny", tiny, d))
    assert plan.solver.extra["fallback_steps"] > 0
    assert not verify(plan, tiny).check("pitch.consistency").violated


def test_arm_speed_holds_on_a_demand_beyond_the_ceiling():
    """A 17 g demand asks for 4.56 rad/s: the arm stops at HTC-07's 4.42 rad/s (once it reached
    4.468 rad/s there)."""
    m = default_machine()
    t = np.array([0.0, 1.0, 3.0, 6.0])
    plan = plan_limited(Problem("17g", m, Demand(t, np.array([[0, 0, 1.4], [0, 0, 1.4], [0, 0, 17.0], [0, 0, 17.0]]))))
    assert np.abs(plan.column("psi_d")).max() <= m.arm.max_speed * (1 + 1e-9)


def test_the_fallback_step_turns_the_acceleration_at_the_jerk_limit_toward_its_aim():
    """Where ruckig declines, one step of constant jerk toward the aim's rate: from rest toward
    1 rad/s the wanted acceleration is the limit 2 rad/s², reached no faster than the jerk
    limit allows: after 0.01 s at 10 rad/s³ the acceleration is 0.1 rad/s²."""
    from htc_plan.planners.limited import _fallback

    p, v, a = _fallback((0.0, 0.0, 0.0), [0.0, 1.0, 0.0], 2.0, 10.0, 0.01)
    assert a == pytest.approx(0.1, rel=1e-12) and v == pytest.approx(10.0 * 0.01**2 / 2, rel=1e-12)
    assert p == pytest.approx(10.0 * 0.01**3 / 6, rel=1e-12)
