"""The analytic planner's arm states on the paper's verification profile (section 7), judged from
outside: the columns against each other, and G from the angle columns alone (tests/oracle.py).
Written for faults a mutation run and a hand-planted bug showed the other tests miss."""

import numpy as np
import pytest
from oracle import central, g_cabin, second

from htc_plan.checks.verify import verify
from htc_plan.planners.analytic import plan_analytic


@pytest.fixture(scope="module")
def plan(verification_problem):
    return plan_analytic(verification_problem)


def test_arm_acceleration_is_the_rate_of_its_speed(plan, htc07):
    """Between two samples the arm speed changes at a rate between the two accelerations (exactly:
    backward and forward differences both satisfy it), also where the reversal pass slows the arm
    ahead of the offset (there ψ̈ < 0 while |G| still holds at 6 g)."""
    t, w, a = plan.t, plan.column("psi_d"), plan.column("psi_dd")
    rate = np.diff(w) / np.diff(t)
    assert np.all(np.abs(rate - (a[1:] + a[:-1]) / 2) <= np.abs(np.diff(a)) / 2 + 1e-9)
    early = (t > 37.0) & (t < 38.58)  # before the offset begins at 38.58 s
    assert a[early].min() < -0.1
    assert not verify(plan, htc07).check("arm.consistency").violated


def test_g_from_the_angles_alone_is_the_demand(plan):
    """ψ, φ, θ differentiated by differences and turned into G by the checker's own rotations give
    the demand within 0.02 g per axis, away from the profile's corners (within 25 ms of one the
    exact plan's pitch jumps): the arm's acceleration that set the pitch compensation is the one
    its speed really has."""
    t, psi, phi, theta = plan.t, plan.column("psi"), plan.column("phi"), plan.column("theta")
    gs = g_cabin(psi[1:-1], central(t, psi), second(t, psi), phi[1:-1], theta[1:-1], 8.0, 9.81)
    kinks = t[1:-1][np.abs(second(t, plan.g_ref[:, 2])) > 1e-6]
    mid = t[1:-1]
    away = np.min(np.abs(mid[:, None] - kinks[None, :]), axis=1) > 0.025
    assert away.mean() > 0.95
    assert np.abs(gs - plan.g_ref[1:-1])[away].max() < 0.02


def test_elliptic_arm_from_rest_at_1_g(htc07):
    """The paper's elliptic method (6.10-6.12) where the demand holds 1 g first (k = 0, the arm at
    rest) and then rises to 3 g: the arm stands still, then settles at the steady 3 g speed,
    ((3² − 1)·(g/d)²)^¼ = 1.862 rad/s, within the 5-term series's 5e-3."""
    from htc_plan.model.demand import Demand
    from htc_plan.model.problem import Problem

    t = np.array([0.0, 1.0, 2.0, 6.0])
    d = Demand(t, np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 0, 3.0], [0, 0, 3.0]]))
    plan = plan_analytic(Problem("rest", htc07, d).with_settings(arm_offset="elliptic"))
    w = plan.column("psi_d")
    assert np.all(w[plan.t <= 1.0] == 0.0)
    assert w[-1] == pytest.approx((8.0 * (9.81 / 8.0) ** 2) ** 0.25, abs=5e-3)


def test_pitch_is_held_where_it_does_not_act(htc07):
    """Where the whole load is along Gy (s = Gy0 = 0 in eq 5.3) the pitch does not change G: the
    planner holds it (at 0 from the start) and G is the demand."""
    from htc_plan.model.demand import Demand
    from htc_plan.model.problem import Problem

    flat = plan_analytic(Problem("y", htc07, Demand(np.array([0.0, 2.0]), np.array([[0, 1.5, 0], [0, 1.5, 0.0]]))))
    assert np.all(flat.column("theta") == 0.0) and np.abs(flat.g - flat.g_ref).max() < 1e-9


def test_report_names_what_breaks(verification_problem):
    """The verification profile's exact plan breaks the pitch acceleration limit at the corners:
    unsuccessful (False, not merely falsy), the message names the limit, the time is measured.
    (Planned here, not by the module's fixture, so that a mutation run links this test to it.)"""
    plan = plan_analytic(verification_problem)
    assert plan.solver.success is False
    assert "breaks" in plan.solver.message and "pitch.acceleration" in plan.solver.message
    assert plan.solver.extra["steps"] == len(plan.t) and plan.solver.solve_s > 0.0


def test_the_elliptic_march_starts_at_the_papers_steady_speed():
    """The Jacobi-elliptic method (6.10) starts at ψ̇ = k^¼, the steady speed of the first
    demand: 1.104 rad/s at 1.41 g on HTC-07's 8 m arm (the paper's checkpoint, section 7)."""
    from htc_plan.model.inverse import arm_k
    from htc_plan.planners.analytic import arm_elliptic

    k = arm_k(np.array([[0.0, 0.0, 1.41], [0.0, 0.0, 1.41]]), 8.0, 9.81)
    w, _ = arm_elliptic(k, 0.005)
    assert w[0] == pytest.approx(1.104, abs=5e-4) and w[0] == pytest.approx(k[0] ** 0.25, rel=1e-15)
