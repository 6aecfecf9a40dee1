"""Limit tables and departures: one binding rule for every limit (|G| >= 1 included), the peak as
the largest value reached, the HTML range of a one-sided limit, departures in time order with
their causes (a limit, the demand, or the machine's geometry near 1 g)."""

from dataclasses import replace

import numpy as np
import pytest

from htc_plan.checks.departures import departures, low_g_tangential
from htc_plan.checks.diagnose import diagnose
from htc_plan.checks.outcome import outcome
from htc_plan.checks.verify import BINDING_RTOL, verify
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.plan import JOINT_COLUMNS, make_plan
from htc_plan.model.problem import Problem
from htc_plan.optimal.planner import plan_optimal
from htc_plan.output.files import jsonable
from htc_plan.output.htmlpage import limits_table
from htc_plan.output.report import limit_table, summary
from htc_plan.planners.analytic import plan_analytic
from htc_plan.planners.limited import plan_limited

M = default_machine()


def arm_plan(psi_d: np.ndarray, psi_dd: np.ndarray, dt: float = 0.005):
    """Arm only (roll and pitch at 0): G from the arm's speed and acceleration."""
    n = len(psi_d)
    t = dt * np.arange(n)
    cols = {c: np.zeros(n) for c in JOINT_COLUMNS}
    cols["psi_d"], cols["psi_dd"] = psi_d, psi_dd
    cols["psi"] = np.concatenate([[0.0], np.cumsum(psi_d[:-1] * dt)])
    joints = np.column_stack([cols[c] for c in JOINT_COLUMNS])
    return make_plan(t, joints, np.tile([0.0, 0.0, 1.0], (n, 1)), M, "file")


def test_every_limit_binds_by_one_rule():
    """A 1.4 -> 6 g profile: each check binds exactly where its margin is within BINDING_RTOL of
    its nearer bound (at least BINDING_RTOL of its unit), |G| >= 1 included."""
    demand = Demand(np.array([0.0, 1.0, 3.0, 8.0]), np.array([[0, 0, 1.4], [0, 0, 1.4], [0, 0, 6.0], [0, 0, 6.0]]))
    plan = plan_limited(Problem("six", M, demand))
    for c in verify(plan, M).checks:
        if c.name.endswith(".consistency"):
            continue  # not a limit of the machine: a check that the columns describe one motion
        bound = c.high if c.high - c.nearest <= c.nearest - c.low else c.low
        tol = BINDING_RTOL * max(abs(bound), 1.0)
        assert c.binding_tolerance == pytest.approx(tol)
        assert c.binding == (not c.violated and c.margin <= tol), c.name


def test_g_magnitude_binds_only_where_the_demand_asks_for_less_than_1_g():
    """|G| >= 1 at rest costs nothing where the demand is 1 g (issue 25: "binding" means the limit
    holds the plan away from the demand); where the demand asks for 0.5 g, resting at 1 g binds."""
    rest = verify(arm_plan(np.zeros(100), np.zeros(100)), M).check("g.magnitude")
    assert not rest.binding and rest.margin == pytest.approx(0.0, abs=1e-12) and rest.binding_windows == ()
    low = arm_plan(np.zeros(100), np.zeros(100))
    ref = low.g_ref.copy()
    ref[40:60, 2] = 0.5
    asked = verify(replace(low, g_ref=ref), M).check("g.magnitude")
    assert asked.binding and asked.binding_windows == ((low.t[40], low.t[59]),)
    psi_d = np.sqrt(np.sqrt(3.0) * M.gravity_m_per_s2 / M.arm_length_m)  # radial sqrt(3) g: |G| = 2
    steady = verify(arm_plan(np.full(100, psi_d), np.zeros(100)), M).check("g.magnitude")
    assert not steady.binding and steady.margin == pytest.approx(1.0)


def test_g_magnitude_at_rest_is_not_called_binding_in_the_report(verification_problem):
    """The verification profile rests at 1 g before its onset: g.magnitude is not among the
    binding limits of its plan (it never holds the plan away from the demand)."""
    from htc_plan.planners.analytic import plan_analytic

    assert "g.magnitude" not in [c.name for c in verify(plan_analytic(verification_problem), M).binding]


def test_peak_is_the_largest_value_reached():
    """A 6 g profile: the gz range's peak is 6 g (its value nearest a limit is the 1.4 g start)."""
    demand = Demand(np.array([0.0, 1.0, 2.5, 6.0]), np.array([[0, 0, 1.4], [0, 0, 1.4], [0, 0, 6.0], [0, 0, 6.0]]))
    plan = plan_analytic(Problem("six", M, demand))
    gz = verify(plan, M).check("gz.range")
    assert gz.peak == pytest.approx(plan.g[:, 2].max()) and gz.peak > 5.9
    assert gz.nearest == pytest.approx(plan.g[:, 2].min()) and gz.margin == pytest.approx(plan.g[:, 2].min() + 3)
    assert "binding: within 1% of the bound" in limit_table(verify(plan, M))


def test_html_limits_show_a_one_sided_range():
    demand = Demand(np.array([0.0, 4.0]), np.array([[0, 0, 1.4], [0, 0, 1.4]]))
    problem = Problem("flat", M, demand)
    info = jsonable(summary(problem, outcome(plan_analytic(problem), M), 0.0))
    table = limits_table(info)
    assert "&gt;= 1 g" in table and ".. -" not in table and "inf" not in table


def test_departures_in_time_order_with_the_demand_as_cause():
    """12 g on Gx where the range is ±10 g, then a 0 g dip: two departures, each caused by the
    demand's own finding, in time order."""
    t = np.array([0.0, 2.0, 4.0, 8.0, 10.0, 12.0, 12.5, 14.5, 15.0, 17.0])
    g = np.array([[0, 0, 1.4], [0, 0, 1.4], [12, 0, 1.4], [12, 0, 1.4], [0, 0, 1.4], [0, 0, 1.4],
                  [0, 0, 0], [0, 0, 0], [0, 0, 1.4], [0, 0, 1.4]], dtype=float)
    problem = Problem("two", M, Demand(t, g))
    plan = plan_optimal(problem)
    findings = diagnose(problem)
    deps = departures(plan, verify(plan, M), M, findings)
    assert [d.start_s for d in deps] == sorted(d.start_s for d in deps) and len(deps) >= 2
    kinds = [{c.name for c in d.causes if c.kind == "demand"} for d in deps]
    assert any("range on gx" in k for k in kinds) and any("hypogravity on |g|" in k for k in kinds)
    assert "infeasible" in deps[0].cause_text()


def test_low_g_tangential_load_is_found_near_one_g_only():
    """The same arm acceleration (0.5 rad/s², 0.41 g of tangential load on the 8 m arm) from rest
    is the cause near 1 g, not at 3 g."""
    n = 40
    slow = arm_plan(np.linspace(0.0, 0.1, n), np.full(n, 0.5))
    cause = low_g_tangential(slow, M, np.ones(n, bool), 0.1)
    assert cause is not None and cause.kind == "geometry" and "d·ψ̈/g" in cause.detail
    psi_3g = np.sqrt(np.sqrt(8.0) * M.gravity_m_per_s2 / M.arm_length_m)
    fast = arm_plan(np.full(n, psi_3g), np.full(n, 0.5))
    assert low_g_tangential(fast, M, np.ones(n, bool), 0.1) is None
    assert low_g_tangential(slow, M, np.ones(n, bool), 5.0) is None  # too small to explain a 5 g error


def test_a_ramp_from_one_g_departs_for_the_geometry():
    """From rest at 1 g up a 0.05 g/s ramp (the Yajima session's start): the limited planner
    follows |G| exactly, and the cabin cannot turn fast enough to hide the arm's tangential load."""
    demand = Demand(np.array([0.0, 8.0, 10.0]), np.array([[0, 0, 1.0], [0, 0, 1.4], [0, 0, 1.4]]))
    problem = Problem("ramp", M, demand)
    plan = plan_limited(problem)
    deps = departures(plan, verify(plan, M), M, diagnose(problem))
    assert deps and deps[0].start_s < 1.0
    assert any(c.kind == "geometry" for c in deps[0].causes) and "near 1 g" in deps[0].cause_text()
