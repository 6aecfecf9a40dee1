"""The limited planner's targets and the steps it takes as they are (planners/limited.py's module
docstring): whole turns into the range, the steps of the analytic motion followed where they keep
the limits, a stop that stays in range from every state, angle ranges that are one-sided or
absent (JointLimits: None = unbounded)."""

from dataclasses import replace

import numpy as np
import pytest

from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem
from htc_plan.planners.analytic import analytic_motion
from htc_plan.planners.limited import (
    angle_targets,
    arm_limits,
    arm_targets,
    plan_limited,
    solve_limited,
    spline_pieces,
    stops_inside,
    whole_turns,
)

M = default_machine()
PITCH_ACC, PITCH_JERK = M.pitch.max_acceleration, M.pitch.max_jerk  # HTC-07: 8 rad/s², 80 rad/s³


def gx_ramp(machine, sign: float = 1.0) -> Problem:
    """A slow Gx ramp to ±3 g (and Gz to 3 g) and back: the analytic pitch goes to ±0.82 rad and
    returns."""
    t = np.array([0.0, 1.0, 6.0, 8.0, 13.0, 15.0])
    g = np.array([[0, 0, 1.5], [0, 0, 1.5], [3, 0, 3], [3, 0, 3], [0, 0, 1.5], [0, 0, 1.5]]) * [sign, 1, 1]
    return Problem("gx ramp", machine, Demand(t, g))


def gentle() -> Problem:
    """A multi-axis demand within HTC-07's limits, ramps of 0.3 g/s at most."""
    t = np.array([0.0, 1.0, 3.0, 5.0, 6.0, 9.0])
    g = np.array([[0, 0, 1.4], [0, 0, 1.4], [0.5, 0.3, 2.0], [0.5, 0.3, 2.0], [0.0, 0.0, 1.6], [0, 0, 1.6]])
    return Problem("gentle", M, Demand(t, g))


def test_a_gimbal_without_an_angle_range_moves_as_one_whose_range_it_never_nears():
    """Roll and pitch without angle limits (None: a slip ring) are planned, and move exactly as
    within HTC-07's ±2π, which this demand's ±0.82 rad of pitch never nears."""
    free = replace(M, roll=replace(M.roll, min_angle=None, max_angle=None),
                   pitch=replace(M.pitch, min_angle=None, max_angle=None))
    ranged, unranged = plan_limited(gx_ramp(M)), plan_limited(gx_ramp(free))
    assert np.all(np.isfinite(unranged.joints))
    assert np.array_equal(unranged.joints, ranged.joints)


@pytest.mark.parametrize(("bounds", "sign"), [((None, 0.6), 1.0), ((-0.6, None), -1.0)], ids=["upper", "lower"])
def test_a_one_sided_range_is_kept_by_braking(bounds, sign):
    """A pitch range bounded on one side only (0.6 rad; the other None): the target passes the
    bound, and the joint brakes ahead of it and rests on it, never beyond, as with both bounds."""
    m = replace(M, pitch=replace(M.pitch, min_angle=bounds[0], max_angle=bounds[1]))
    planned = solve_limited(gx_ramp(m, sign))
    theta = planned.plan.column("theta")
    assert np.abs(analytic_motion(gx_ramp(m, sign)).column("theta")).max() > 0.8  # the target goes past
    assert np.all(np.isfinite(theta))
    assert (sign * theta).max() == pytest.approx(0.6, abs=1e-6)  # reaches the bound ...
    assert (sign * theta).max() <= 0.6  # ... and stays on its side
    assert (sign * theta).min() > -0.1  # the other way it is not held (the target stays above −0.07 rad)
    assert planned.plan.solver.extra["braking_steps"] > 0


def test_a_target_beyond_a_narrow_range_rests_on_the_bound_nearest_its_attitude():
    """A range narrower than a turn (±1 rad) and a roll target at 3.5 rad, the attitude −2.78 rad
    one turn down (roll acts on G through its sine and cosine only): the bound nearest that
    attitude is −1 rad (1.78 rad away), not +1 rad (2.5 rad from 3.5 rad). The target is taken
    one turn down and rests there."""
    angle = np.full(20, 3.5)
    assert np.all(whole_turns(angle, -1.0, 1.0) == -1)
    goal, easy = angle_targets(0.005 * np.arange(20), angle, -1.0, 1.0, 5.0, 80.0)
    assert np.all(goal[:, 0] == -1.0) and np.all(goal[:, 1:] == 0.0)  # at rest on the bound
    assert not easy.any()  # outside the range: no step of the target is taken as it is


def test_a_step_taken_as_it_is_always_ends_where_the_stop_stays_in_range():
    """angle_targets' contract: the joint takes a target's step as it is only where the
    time-optimal stop from its end stays in the range (there follow never needs to brake). The
    pitch target of the Gx ramp passes a bound of ±0.6 rad: every such step, also the ones just
    before the target leaves the range, ends where the stop (8 rad/s², 80 rad/s³) stays in it."""
    target = analytic_motion(gx_ramp(M))
    goal, easy = angle_targets(target.t, target.column("theta"), -0.6, 0.6, PITCH_ACC, PITCH_JERK)
    steps = np.flatnonzero(easy)
    assert steps.size > 1000
    assert all(stops_inside(tuple(goal[i + 1]), -0.6, 0.6, PITCH_ACC, PITCH_JERK) for i in steps)
    # and the ramp's steps up to the bound are taken where the stop fits: the target is followed
    assert easy[: np.flatnonzero(goal[:, 0] >= 0.6)[0] - 40].mean() > 0.9


def test_every_smooth_stretch_between_corners_is_followed_as_it_is(verification_problem):
    """The verification profile's pitch target has corners at every ramp's ends (paper, section 7;
    a jump of the exact plan's pitch there). Between corners it is a C² spline whose steps keep
    HTC-07's pitch limits (8 rad/s², 80 rad/s³): the joint takes them as they are on every such
    stretch, and on the whole of the last one, the final hold."""
    target = analytic_motion(verification_problem)
    t, theta = target.t, target.column("theta")
    goal, easy = angle_targets(t, theta, M.pitch.min_angle, M.pitch.max_angle, PITCH_ACC, PITCH_JERK)
    _, _, piece = spline_pieces(t, theta, PITCH_ACC)
    smooth = np.unique(piece[piece % 2 == 0])
    assert len(smooth) >= 5
    share = [easy[(piece[:-1] == p) & (piece[1:] == p)].mean() for p in smooth]
    assert min(share) > 0.3 and share[-1] == 1.0


def test_the_arm_takes_the_analytic_steps_where_they_keep_the_limits():
    """The analytic arm's steps change its speed by the step times an acceleration between the two
    ends' (6.8's Euler steps): on a gentle demand nearly every step keeps HTC-07's limits and is
    taken as it is, so that the limited arm is the analytic arm at 99 % of the samples and |G|
    follows the demand within 1e-3 g."""
    p = gentle()
    target = analytic_motion(p)
    radial, jerk = arm_limits(M, target.g_ref)
    _, easy = arm_targets(target, M.arm.max_speed, M.arm.max_acceleration, min(jerk, M.arm.max_jerk), radial)
    assert easy.mean() > 0.99
    plan = plan_limited(p)
    on_target = np.abs(plan.column("psi_d") - target.column("psi_d")) < 1e-12
    assert on_target.mean() > 0.99
    assert np.abs(np.linalg.norm(plan.g, axis=1) - np.linalg.norm(plan.g_ref, axis=1)).max() < 1e-3


def test_the_arm_targets_keep_the_top_speed_in_either_direction():
    """A 17 g demand asks for 4.56 rad/s, beyond HTC-07's 4.42 rad/s: the arm's targets hold the
    top speed. Turning the other way (the motion mirrored: ψ̇ and ψ̈ negated) they are the mirror
    image, the speed held at −4.42 rad/s with zero acceleration there, and the same steps are
    taken as they are."""
    t = np.array([0.0, 1.0, 3.0, 6.0])
    target = analytic_motion(Problem("17g", M, Demand(t, np.array([[0, 0, 1.4], [0, 0, 1.4], [0, 0, 17.0],
                                                                   [0, 0, 17.0]]))))
    assert target.column("psi_d").max() > M.arm.max_speed
    mirrored = replace(target, joints=target.joints * np.array([-1, -1, -1, 1, 1, 1, 1, 1, 1]))
    radial, jerk = arm_limits(M, target.g_ref)
    limits = (M.arm.max_speed, M.arm.max_acceleration, min(jerk, M.arm.max_jerk), radial)
    goal, easy = arm_targets(target, *limits)
    back, back_easy = arm_targets(mirrored, *limits)
    assert np.abs(back[:, 1]).max() <= M.arm.max_speed
    assert np.array_equal(back[:, 1:], -goal[:, 1:]) and np.array_equal(back_easy, easy)
    held = np.abs(mirrored.column("psi_d")) >= M.arm.max_speed
    assert held.any() and np.all(back[held, 1] == -M.arm.max_speed) and np.all(back[held, 2] == 0.0)


def test_the_limited_plan_reports_g_at_the_demands_cabin_point(short_problem):
    """A demand for the heart (0.3 m below the head, HTC-07's file): the limited plan says so,
    and its G is the forward kinematics at that point (rigid-body terms included), not at the
    gimbal centre."""
    from dataclasses import replace

    from htc_plan.model.plan import achieved_g
    from htc_plan.planners.limited import plan_limited

    heart = replace(short_problem, point="heart", point_m=(0.0, 0.0, -0.3))
    plan = plan_limited(heart)
    assert plan.point_m == (0.0, 0.0, -0.3)
    assert np.allclose(plan.g, achieved_g(plan.joints, heart.machine, (0.0, 0.0, -0.3)), atol=1e-12)
    assert not np.allclose(plan.g, achieved_g(plan.joints, heart.machine), atol=1e-3)
