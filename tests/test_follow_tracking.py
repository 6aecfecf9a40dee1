"""The follower's tracking horizon: its preview carried past its end, its arm kept turning one
way, and tracking measured against what the machine can give."""

from __future__ import annotations

import numpy as np
import pytest

from htc_plan.follow import Follower, FollowSettings
from htc_plan.follow.horizon import ONSET_FACTORS, within_reach
from htc_plan.follow.replay import errors, replay
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem
from htc_plan.optimal.warmstart import quasi_static
from htc_plan.planning import solve

M = default_machine()
TOP = M.arm.max_speed * (1 - 1e-6)  # the arm's top speed as the declared bounds keep it (declaration.MARGIN)


def ramp_preview(f: Follower, known_s: float, start_g: float, slope: float) -> np.ndarray:
    """Gx ramped from start_g at slope (g/s) at the horizon's nodes up to known_s, held after (as
    a replay gives it), with Gz at 1 g."""
    tau = np.minimum(f.track.times, known_s)
    return np.column_stack([start_g + slope * tau, np.zeros_like(tau), np.ones_like(tau)])


def test_a_previewed_trend_is_carried_past_the_preview_until_it_has_moved_its_share_then_held():
    """1 s of preview of Gx falling at 0.5 g/s from 2 g: carried 0.3 g per second of preview past
    the preview's end, i.e. 0.6 s more to 1.2 g, then held; what is previewed is kept as it is."""
    f = Follower(M, FollowSettings(preview_s=1.0))
    times = f.track.times
    preview = ramp_preview(f, 1.0, 2.0, -0.5)
    g = f._carried(preview)
    known = times <= 1.0 + 1e-9
    np.testing.assert_array_equal(g[known], preview[known])
    expected = 2.0 - 0.5 * np.minimum(times, 1.6)
    np.testing.assert_allclose(g[:, 0], expected, atol=1e-12)
    np.testing.assert_array_equal(g[:, 1:], preview[:, 1:])
    assert times[-1] > 1.6 + 0.2  # the held part is there to see


def test_a_preview_is_read_up_to_preview_s_only_and_a_flat_one_or_a_zero_share_is_held():
    f = Follower(M, FollowSettings(preview_s=1.0))
    times = f.track.times
    preview = ramp_preview(f, 1.0, 2.0, -0.5)
    later = preview.copy()
    later[times > 1.0 + 1e-9] = np.nan  # whatever a caller sends past the preview is not read
    np.testing.assert_array_equal(f._carried(later), f._carried(preview))
    flat = ramp_preview(f, 1.0, 2.0, 0.0)
    np.testing.assert_array_equal(f._carried(flat), flat)
    held = Follower(M, FollowSettings(preview_s=1.0, preview_trend_g_per_s=0.0))
    np.testing.assert_array_equal(held._carried(preview), preview)


def test_twice_the_preview_carries_the_trend_twice_as_far():
    """Gx falling at 1 g/s from 4 g: carried 0.3 g past 1 s of preview, 0.6 g past 2 s."""
    for preview_s in (1.0, 2.0):
        f = Follower(M, FollowSettings(preview_s=preview_s))
        g = f._carried(ramp_preview(f, preview_s, 4.0, -1.0))
        assert g[-1, 0] == pytest.approx(4.0 - preview_s - 0.3 * preview_s), preview_s


def return_to_one_g() -> Problem:
    """Gx from 2 g down to 0 at soyuz-ballistic-reentry's 0.1333 g/s with Gz at 1 g, then 5 s at
    1 g: near 1 g the arm's speed goes as the square root of the horizontal G, so its last
    seconds need notice."""
    t = np.array([0.0, 1.0, 1.0 + 2.0 / 0.1333, 6.0 + 2.0 / 0.1333])
    g = np.array([[2.0, 0.0, 1.0], [2.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    return Problem("return", M, Demand(t, g))


@pytest.mark.slow
def test_a_return_to_one_g_is_tracked_within_the_goal_with_1_s_of_preview_and_not_when_it_is_held():
    """The issue's goal (within 1.5 times the offline optimum's largest error, with 1 s of
    preview) on the return to 1 g: met with the trend carried (1.10 when written), missed with
    the preview held after its end (1.78)."""
    p = return_to_one_g()
    offline = errors(solve(p, "optimal").plan, p)["max_error_g"]
    carried = replay(p, FollowSettings(preview_s=1.0, deadline_s=1.0))
    held = replay(p, FollowSettings(preview_s=1.0, deadline_s=1.0, preview_trend_g_per_s=0.0))
    assert errors(carried.plan, p)["max_error_g"] <= 1.5 * offline
    assert errors(held.plan, p)["max_error_g"] > 1.5 * offline


def test_a_demand_is_brought_within_the_machines_ranges_and_top_g_by_its_share():
    g = np.array([[12.0, 0.0, 1.0], [0.0, 0.0, 1.4], [0.0, -20.0, 30.0]])
    inside = within_reach(g, M, 1.0)
    assert inside[0, 0] == pytest.approx(M.axes[0].max_g) and inside[0, 2] == 1.0
    np.testing.assert_array_equal(inside[1], g[1])
    assert np.linalg.norm(inside[2]) == pytest.approx(M.max_g_magnitude)
    np.testing.assert_allclose(within_reach(g, M, 0.98)[0, 0], 0.98 * M.axes[0].max_g)


def test_tracking_within_the_ranges_differs_only_where_the_demand_leaves_them(short_problem):
    """A plan of a demand inside every range: the two measures agree; one of 12 Gx (HTC-07's range
    ends at 10 g): measured against the demand brought within the range, the error of a plan that
    keeps it is the plan's own shortfall, 2 g less than against the demand."""
    plan = solve(short_problem, "optimal").plan
    e = errors(plan, short_problem)
    assert e["max_error_in_range_g"] == e["max_error_g"] and e["rms_error_in_range_g"] == e["rms_error_g"]
    t = np.array([0.0, 1.0, 12.0, 20.0])
    g = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [12.0, 0.0, 1.0], [12.0, 0.0, 1.0]])
    beyond = Problem("beyond", M, Demand(t, g))
    plan = solve(beyond, "optimal").plan
    e = errors(plan, beyond)
    assert e["max_error_g"] > 2.0
    assert e["max_error_in_range_g"] < e["max_error_g"] - 1.5


def test_the_arm_is_kept_turning_the_way_it_turns_so_a_swing_is_no_way_out():
    """From a steady 1.5 g, Gz previewed to rise at 0.5 g/s: a warm start in which the arm brakes
    through zero and reverses (a swing: its tangential load stands in for the spin's) stays a
    swing, 5 times the cost, when the horizon may reverse the arm; held to its sign, the solve
    leaves it for the steady spin. The held sign is the arm's own, positive from rest."""
    f = Follower(M, FollowSettings(preview_s=0.5))
    hz, times = f.track, f.track.times
    g = np.column_stack([np.zeros_like(times), np.zeros_like(times), 1.5 + 0.5 * np.minimum(times, 0.8)])
    x0 = quasi_static(M, g[:1])[0]
    guess = quasi_static(M, g[::2])
    guess[:, 0] = x0[0] * np.cos(np.linspace(0.0, 0.9 * np.pi, hz.grid.n + 1))
    guess[:, 1] = np.gradient(guess[:, 0], hz.h)
    free = hz.solve(x0, g, guess, ONSET_FACTORS, max_iter=100)
    f.x = x0
    one_way = hz.solve(x0, g, guess, ONSET_FACTORS, at_end=f._one_way(), end_from=0, max_iter=100)
    assert free.converged and one_way.converged
    assert free.x[:, 0].min() < -1.0
    assert one_way.x[:, 0].min() >= x0[0] - 1e-6
    assert one_way.objective < 0.5 * free.objective
    assert f._one_way() == (("arm.speed", 0.0, TOP),)
    f.x = -x0
    assert f._one_way() == (("arm.speed", -TOP, 0.0),)
    for speed in (0.0, 0.01, -0.01):  # a hair either side of rest: the way it turned holds
        f.x = np.zeros(8)
        f.x[0] = speed
        assert f._one_way() == (("arm.speed", -TOP, 0.0),)
    f.x = x0
    assert f._one_way() == (("arm.speed", 0.0, TOP),)
    assert Follower(M, FollowSettings())._one_way() == (("arm.speed", 0.0, TOP),)  # from rest


def test_the_report_names_the_error_within_the_ranges_only_where_the_demand_leaves_them():
    from htc_plan.follow.cli import _in_range

    inside = {"max_error_g": 0.05, "max_error_in_range_g": 0.05}
    beyond = {"max_error_g": 2.2, "max_error_in_range_g": 0.2}
    assert _in_range(inside) == ""
    assert _in_range(beyond) == " (within the machine's G ranges: largest 0.200 g)"


def test_the_extremes_of_constant_jerk_steps_are_their_exact_peaks():
    """extremes against the motion sampled 4,001 times a step (optimal.grid.dense, the exact
    polynomials), on random steps: never inside the samples' range, never more than a sample's
    spacing outside it."""
    from htc_plan.follow.motion import Path, extremes
    from htc_plan.optimal.grid import Grid, dense

    rng = np.random.default_rng(26)
    for k in range(300):
        x, u = rng.normal(size=(1, 8)), rng.normal(size=(1, 3)) * 20
        u[0, k % 3] = 0.0 if k % 4 == 0 else u[0, k % 3]  # a jerk of zero: a parabola or a line
        h = rng.uniform(0.01, 0.06)
        lo, hi = extremes(x, u, h)
        joints = dense(Grid(0.0, h, 1), Path(x[0], u, h).nodes, u, np.linspace(0.0, h, 4001))
        sampled = joints[:, [1, 3, 6]]  # ψ̇, φ, θ
        assert np.all(lo[0] <= sampled.min(axis=0) + 1e-12) and np.all(hi[0] >= sampled.max(axis=0) - 1e-12)
        np.testing.assert_allclose(lo[0], sampled.min(axis=0), atol=1e-8)
        np.testing.assert_allclose(hi[0], sampled.max(axis=0), atol=1e-8)


def test_a_step_whose_pitch_peaks_past_its_range_between_its_checked_points_is_refused():
    """Pitch 2π − 8e-4 rad rising at 0.1125 rad/s and braking at 7.5 rad/s² (HTC-07's limit is 8):
    at the start, midpoint and end of a 20 ms cycle it is inside HTC-07's ±2π, and every declared
    row there holds; at its peak (15 ms in) it is 4.4e-5 rad past it. A milliradian lower it is
    kept."""
    from htc_plan.follow.motion import ranges_hold, step
    from htc_plan.optimal.vectors import Reference

    f = Follower(M, FollowSettings())
    x = np.zeros(8)
    x[0] = 1.104  # a steady 1.41 g spin
    x[5:8] = [2 * np.pi - 8e-4, 0.1125, -7.5]
    u, dt, g = np.zeros(3), f.settings.dt, np.array([0.0, 0.0, 1.41])
    assert all(step(x, u, tau)[5] <= 2 * np.pi for tau in (0.0, dt / 2, dt))
    assert step(x, u, 0.015)[5] > 2 * np.pi + 4e-5
    x1 = step(x, u, dt)
    rows = np.asarray(f.rows.values(x, u, x1, Reference.pack(start=g, mid=g, end=g), f.k_step), dtype=float).ravel()
    assert np.all(rows >= f.lo) and np.all(rows <= f.hi)  # the sampled rows alone would take it
    assert not ranges_hold(x, u, dt, M)
    assert not f._step_keeps_limits(x, x1, u)
    x[5] -= 1e-3
    assert ranges_hold(x, u, dt, M)
    assert f._step_keeps_limits(x, step(x, u, dt), u)


def test_the_stops_row_check_refuses_a_peak_past_a_range_between_its_sub_steps():
    """A stop's step of 0.4 s checked on its 8 sub-steps of 50 ms: pitch 2π − 5e-3 rad rising at
    0.28125 rad/s and braking at 7.5 rad/s² peaks 37.5 ms in, 2.7e-4 rad past HTC-07's 2π, while
    the start, midpoint and end of that sub-step are inside. Refused; a milliradian lower, kept."""
    from htc_plan.follow.horizon import RowCheck
    from htc_plan.follow.motion import Path, step

    x = np.zeros(8)
    x[0] = 1.104  # a steady 1.41 g spin
    x[5:8] = [2 * np.pi - 5e-3, 0.28125, -7.5]
    u = np.zeros((1, 3))
    check = RowCheck(M, 0.4, 1)
    assert all(step(x, u[0], tau)[5] <= 2 * np.pi for tau in (0.0, 0.025, 0.05))
    assert step(x, u[0], 0.0375)[5] > 2 * np.pi + 2.5e-4
    assert not check.holds(Path(x, u, 0.4))
    x[5] -= 1e-3
    assert check.holds(Path(x, u, 0.4))


def test_a_warm_start_that_brakes_the_arm_toward_rest_under_a_held_command_is_left_for_steady_states():
    """A held 1.41 g (steady arm speed 1.104 rad/s, paper section 6): the last solution braking
    the arm at 1.2 rad/s² from 1.1 rad/s (through rest 0.92 s on and up again: a bounce) is left
    for the command's steady states; one spinning the arm up from 0.5 rad/s, one easing down
    from above the steady speed, and one slowing toward rest without speeding up again (a
    command that falls to 1 g past the preview) are kept."""
    from htc_plan.follow.motion import Path

    f = Follower(M, FollowSettings())
    g = np.tile([0.0, 0.0, 1.41], (len(f.track.times), 1))
    steady = quasi_static(M, g[::2])
    assert steady[0, 0] == pytest.approx(1.104, abs=1e-3)
    n, h = f.track.grid.n, f.track.h

    def warm(speed: float, acceleration: float, jerk: float = 0.0) -> np.ndarray:
        x0 = steady[0].copy()
        x0[0:2] = speed, acceleration
        f.plan = Path(x0, np.tile([jerk, 0.0, 0.0], (n + 5, 1)), h)
        return f._guess(g)

    np.testing.assert_array_equal(warm(1.1, -1.2), steady)
    np.testing.assert_array_equal(warm(1.1, -1.8, 2.4), steady)  # down to 0.43 rad/s and up again, never reversed
    assert not np.array_equal(warm(0.5, 1.0), steady)
    assert not np.array_equal(warm(2.0, -0.4), steady)  # 2.0 - 0.4 × 2 s = 1.2 rad/s at the end
    assert not np.array_equal(warm(1.1, -0.5), steady)  # down to 0.1 rad/s at the horizon's end


def test_each_tracking_solve_holds_the_arm_one_way_round_and_its_steady_start_turns_that_way(monkeypatch):
    """Follower.step hands its tracking solve the one-way bound from the first interval on; an arm
    turning the negative way is warm-started from steady states turning that way too."""
    from htc_plan.follow.horizon import Horizon

    f = Follower(M, FollowSettings())
    seen = []
    solve = Horizon.solve

    def spy(self, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        if self is f.track:
            seen.append((kwargs.get("at_end"), kwargs.get("end_from")))
        return solve(self, *args, **kwargs)

    monkeypatch.setattr(Horizon, "solve", spy)
    f.step(0.0, (0.0, 0.0, 1.4))
    assert seen == [((("arm.speed", 0.0, TOP),), 0)]
    g = np.tile([0.0, 0.0, 1.41], (len(f.track.times), 1))
    f.x = -quasi_static(M, g[:1])[0]
    f._one_way()
    assert np.all(f._steady(g)[:, 0] < -1.0)


def test_a_follower_makes_its_first_tracking_solve_before_its_first_cycle(monkeypatch):
    """The first solve of a horizon in a process builds what later ones reuse; cut short at the
    first cycle's time share it kicked soyuz-ballistic-reentry's start at rest by 0.0047 g
    (against 0.0021 g over the rest of the replay). The follower makes one tracking solve from
    its start state while it is made, held one way round as every later one."""
    from htc_plan.follow.horizon import Horizon

    seen = []
    solve = Horizon.solve

    def spy(self, x0, g, guess, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        seen.append((self.n, np.array(x0), kwargs.get("at_end"), kwargs.get("end_from")))
        return solve(self, x0, g, guess, *args, **kwargs)

    monkeypatch.setattr(Horizon, "solve", spy)
    f = Follower(M, FollowSettings(preview_s=1.0))
    tracking = [s for s in seen if s[0] == f.track.n]
    assert len(tracking) == 1
    n, x0, at_end, end_from = tracking[0]
    np.testing.assert_array_equal(x0, f.x)
    assert at_end == (("arm.speed", 0.0, TOP),) and end_from == 0


def test_at_rest_a_command_that_rest_meets_is_met_by_staying_and_one_it_does_not_is_followed():
    """At rest under 1 g (with 1 s of it previewed) the follower stays exactly at rest: a solve
    from rest, cut short, kicked soyuz-ballistic-reentry's 5 s at rest by up to 0.05 g. A command
    more than HOLD_G (1e-3 g) away from rest's is followed from the next cycle."""
    from htc_plan.follow.follower import HOLD_G

    f = Follower(M, FollowSettings(preview_s=1.0, deadline_s=1.0))  # a generous deadline: no cycle late
    rest = np.tile([0.0, 0.0, 1.0], (len(f.track.times), 1))
    for _ in range(50):
        sp = f.step(f.t, rest[0], rest)
        assert sp.status == "tracking" and not np.any(sp.joints) and sp.g == (0.0, 0.0, 1.0)
    near = rest + [HOLD_G / 2, 0.0, 0.0]
    assert not np.any(f.step(f.t, near[0], near).joints)
    away = rest + [2 * HOLD_G, 0.0, 0.0]
    sp = f.step(f.t, away[0], away)
    assert sp.status == "tracking" and np.any(sp.joints)


class Clock:
    """A perf_counter that reads `tick` s later at each reading: a machine on which each iteration
    of a solve, and each of the follower's readings, takes that long."""

    def __init__(self, tick: float) -> None:
        self.now, self.tick = 0.0, tick

    def perf_counter(self) -> float:
        self.now += self.tick
        return self.now


def test_a_spin_up_from_rest_seen_in_the_preview_does_not_kick_and_its_motion_does_not_hang_on_time(monkeypatch):
    """3 s at rest under 1 g, then Gx rising at 0.1333 g/s (soyuz-ballistic-reentry's onset), with
    1 s of preview: the largest G error over the first 6 s stays under 0.005 g (measured 0.0015;
    soyuz's offline optimum's largest error is 0.0016 g). On the 20 ms cycle of a machine whose
    every solver iteration takes 0.5 ms (a clock that moves on 0.5 ms at each reading), the motion
    is the motion on a generous deadline, bit for bit: each tracking solve runs to its tolerance or
    its iteration limit, the cycle's time a guard (TRACK_SHARE) it does not reach. Cut short at a
    tenth of the cycle, as before, 9 of the 351 tracking solves here stopped at four iterations
    and the motion differed; on the real cycle 81 % of them stopped after one, and the spin-up
    kicked by 0.008 g on a 20 ms cycle and by 0.035 g on a 13 ms one (CI, on a slower machine,
    failed on it). Compared up to the demand's end: the stop after it searches for sooner stops
    on its own time guard (STOP_SHARE), which this clock comes within a few readings of."""
    import types

    from htc_plan.follow import follower
    from htc_plan.optimal import ipm, restoration

    t = np.array([0.0, 3.0, 9.0])
    g = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.8, 0.0, 1.0]])
    p = Problem("spin-up", M, Demand(t, g))
    generous = replay(p, FollowSettings(preview_s=1.0, deadline_s=1.0))
    early = generous.plan.t <= 6.0
    err = np.linalg.norm(generous.plan.g - generous.plan.g_ref, axis=1)[early]
    assert err.max() < 0.005
    clock = types.SimpleNamespace(perf_counter=Clock(5e-4).perf_counter)
    for module in (follower, ipm, restoration):
        monkeypatch.setattr(module, "time", clock)
    timed = replay(p, FollowSettings(preview_s=1.0))
    assert timed.follower.counts.fallbacks == 0
    np.testing.assert_array_equal(timed.plan.joints[timed.plan.t <= t[-1]],
                                  generous.plan.joints[generous.plan.t <= t[-1]])
