"""Jerk-limited gimbals: accelerations as states, jerks as controls (issue: plans a drive can follow)."""

import numpy as np
import pytest
from ruckig import InputParameter, Result, Ruckig, Trajectory
from scipy.integrate import solve_ivp

from htc_plan.checks.verify import verify
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem
from htc_plan.optimal import declaration, spline
from htc_plan.optimal.declaration import integrate
from htc_plan.optimal.grid import control_grid, dense, rollout
from htc_plan.optimal.planner import plan_optimal

M = default_machine()


def test_htc07_jerk_limits_and_their_checks():
    """The machine file's jerk limits (our choice, reasoned in htc-07.toml) are named checks of verify."""
    assert (M.arm.max_jerk, M.roll.max_jerk, M.pitch.max_jerk) == (20.0, 80.0, 80.0)
    p = Problem("t", M, Demand(np.array([0.0, 2.0]), np.tile([0.0, 0.0, 1.4], (2, 1))))
    plan = plan_optimal(p)
    names = {c.name: c for c in verify(plan, M).checks}
    for joint in ("arm", "roll", "pitch"):
        c = names[f"{joint}.jerk"]
        assert c.unit == "rad/s³" and c.high == getattr(M, joint).max_jerk and not c.violated


def test_a_joint_without_a_jerk_limit_is_unlimited(tmp_path):
    from htc_plan.model.machine import load_machine

    text = (declaration.__file__.rsplit("/optimal/", 1)[0] + "/machines/htc-07.toml")
    body = open(text).read().replace("max_jerk_rad_per_s3 = 80.0\n", "", 1)  # the roll's
    (tmp_path / "m.toml").write_text(body)
    m = load_machine(tmp_path / "m.toml")
    assert m.roll.max_jerk is None and m.pitch.max_jerk == 80.0
    assert declaration.limits(m)["roll.jerk"] == (-np.inf, np.inf)
    p = Problem("t", m, Demand(np.array([0.0, 2.0]), np.tile([0.0, 0.0, 1.4], (2, 1))))
    assert "roll.jerk" not in {c.name for c in verify(plan_optimal(p), m).checks}


def test_exact_integration_of_the_chains():
    """The three-integrator chains integrated in closed form equal a fine numerical integration."""
    rng = np.random.default_rng(5)
    h, n = 0.05, 40
    x0 = np.array([1.5, 0.2, 0.3, -0.1, 0.5, -0.2, 0.3, -1.0])
    u = rng.normal(size=(n, 3)) * np.array([10.0, 40.0, 40.0])
    x = rollout(x0, u, h)

    def rhs(t, s):
        j = u[min(int(t / h), n - 1)]
        return [s[1], j[0], s[3], s[4], j[1], s[6], s[7], j[2]]

    for k in (1, 17, n):
        sol = solve_ivp(rhs, (0, k * h), x0, rtol=1e-12, atol=1e-12, max_step=h / 20)
        assert np.allclose(sol.y[:, -1], x[k], atol=1e-8)


def test_the_rollout_is_one_interval_stepped_after_another():
    """The vectorised rollout (running sums of each level's increments) equals stepping
    declaration.integrate node by node, over a long grid, up to round-off."""
    rng = np.random.default_rng(6)
    h, n = 0.05, 12_000
    x0 = np.array([1.5, 0.2, 0.3, -0.1, 0.5, -0.2, 0.3, -1.0])
    u = rng.normal(size=(n, 3)) * np.array([1.0, 4.0, 4.0])
    stepped = [x0]
    for k in range(n):
        stepped.append(np.array(integrate(stepped[-1], u[k], h)))
    stepped = np.array(stepped)
    x = rollout(x0, u, h)
    assert np.allclose(x, stepped, rtol=1e-9, atol=1e-9 * np.abs(stepped).max(axis=0))
    assert np.array_equal(x[0], x0)


def test_a_plan_is_continuous_and_its_columns_agree():
    """Accelerations continuous (no step larger than jerk limit × dt); angle, rate and acceleration
    columns agree with each other to the integration's exactness."""
    rng = np.random.default_rng(2)
    h, n = 0.05, 30
    x0 = np.array([2.0, 0.0, 0.2, 0.0, 0.0, -0.3, 0.0, 0.0])
    u = rng.uniform(-1, 1, size=(n, 3)) * np.array([20.0, 80.0, 80.0])
    x = rollout(x0, u, h)
    p = Problem("t", M, Demand(np.array([0.0, n * h]), np.tile([0.0, 0.0, 1.4], (2, 1))))
    grid = control_grid(p)
    t = np.linspace(0, n * h, 3001)
    j = dense(grid, x, u, t)
    dt = t[1] - t[0]
    for a_col, lim in ((2, 20.0), (5, 80.0), (8, 80.0)):
        assert np.abs(np.diff(j[:, a_col])).max() <= lim * dt * (1 + 1e-9)
    for p_col in (3, 6):  # angle -> rate -> acceleration by central differences
        rate = np.gradient(j[:, p_col], dt)
        acc = np.gradient(j[:, p_col + 1], dt)
        assert np.abs(rate - j[:, p_col + 1])[1:-1].max() < 1e-3
        assert np.abs(acc - j[:, p_col + 2])[1:-1].max() < 80.0 * dt  # a jerk step: half a sample of it


def test_spline_coefficients_are_the_jerk_trajectories():
    """Node states of any piecewise-constant jerks go to spline coefficients and back exactly."""
    rng = np.random.default_rng(9)
    h, n = 0.05, 25
    u = rng.normal(size=(n, 3)) * np.array([10.0, 40.0, 40.0])
    x = rollout(np.array([1.0, 0.1, 0.2, 0.1, -0.5, 0.1, -0.2, 0.4]), u, h)
    xs, us = spline.states_and_inputs(M, spline.coefficients_from_states(M, x, h), h)
    assert np.allclose(xs, x, atol=1e-9) and np.allclose(us, u, atol=1e-6)


def _ruckig_time(a_max: float, j_max: float, distance: float) -> float:
    otg = Ruckig(1)
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [distance]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [1e3], [a_max], [j_max]
    traj = Trajectory(1)
    assert otg.calculate(inp, traj) == Result.Working
    return traj.duration


def test_a_jerk_limited_joint_takes_the_time_the_limits_allow():
    """The warm-start tracker drives pitch, from rest, to a new angle at rest no faster than the
    time-optimal motion under its acceleration and jerk limits (ruckig's answer)."""
    h, n = 0.01, 400
    x = np.zeros((n + 1, 8))
    x[:, 0] = 2.0
    x[1:, 5] = 0.5  # a step of the pitch target by 0.5 rad
    xs, us = spline.states_and_inputs(M, spline.tracked_coefficients(M, x, h), h)
    t_min = _ruckig_time(M.pitch.max_acceleration, M.pitch.max_jerk, 0.5)
    arrived = np.flatnonzero(np.abs(xs[:, 5] - 0.5) < 1e-3)
    assert arrived.size and arrived[0] * h >= t_min - h
    assert np.abs(us[:, 2]).max() <= M.pitch.max_jerk


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_demands_plan_smooth_and_keep_the_jerk_limits(seed):
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 2.0, 6)]))
    g = np.column_stack([rng.uniform(-1, 1, 7), rng.uniform(-0.5, 0.5, 7), rng.uniform(1.4, 4.0, 7)])
    plan = plan_optimal(Problem("r", M, Demand(t, g)))
    v = verify(plan, M)
    assert plan.solver.success and v.ok
    dt = np.diff(plan.t)
    for col, lim in (("psi_dd", 20.0), ("phi_dd", 80.0), ("theta_dd", 80.0)):
        assert np.abs(np.diff(plan.column(col)) / dt).max() <= lim * (1 + 1e-6)


def _ruckig_rise(a_max: float, j_max: float, distance: float) -> float:
    """10 % to 90 % rise time of ruckig's time-optimal rest-to-rest motion under the limits."""
    otg, inp, traj = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.current_position, inp.target_position = [0.0], [distance]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [1e3], [a_max], [j_max]
    assert otg.calculate(inp, traj) == Result.Working
    ts = np.linspace(0, traj.duration, 4001)
    pos = np.array([traj.at_time(t)[0][0] for t in ts])
    return float(ts[np.argmax(pos >= 0.9 * distance)] - ts[np.argmax(pos >= 0.1 * distance)])


def test_a_step_in_direction_takes_pitch_the_time_its_limits_allow():
    """A step of G's direction at constant |G| (2 g from along the body to 30° towards the chest)
    is a pure pitch rotation by 30°. The optimal plan makes it using both the acceleration and
    the jerk limit (binding), with a 10-90 % rise time within 10 % of ruckig's time-optimal
    motion under the same limits: as fast as the limits allow, and no faster."""
    theta = np.arctan2(1.0, np.sqrt(3))
    t = np.array([0, 2.0, 2.001, 6.0])
    g = np.array([[0, 0, 2.0], [0, 0, 2.0], [1.0, 0, np.sqrt(3)], [1.0, 0, np.sqrt(3)]])
    plan = plan_optimal(Problem("step", M, Demand(t, g)))
    v = verify(plan, M)
    assert plan.solver.success and v.ok
    assert v.check("pitch.jerk").binding and v.check("pitch.acceleration").binding
    th = plan.column("theta")
    assert th[-1] == pytest.approx(theta, abs=1e-6)
    rise = plan.t[np.argmax(th >= 0.9 * theta)] - plan.t[np.argmax(th >= 0.1 * theta)]
    assert rise == pytest.approx(_ruckig_rise(M.pitch.max_acceleration, M.pitch.max_jerk, theta), rel=0.1)


def test_the_limited_planner_keeps_the_jerk_limits(verification_problem):
    """ruckig takes the jerk limits natively: the limited plan keeps every joint's jerk."""
    from htc_plan.planners.limited import plan_limited

    v = verify(plan_limited(verification_problem), M)
    for joint in ("arm", "roll", "pitch"):
        assert not v.check(f"{joint}.jerk").violated
