"""The limited planner (ruckig): the paper's "largest achievable link accelerations"."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import levels, step_problem
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from htc_plan.checks.verify import second_difference, verify
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem, load_problem
from htc_plan.planners.braking import reach, run, stop_extent, stop_phases
from htc_plan.planners.limited import plan_limited, whole_turns

M = default_machine()
PROBLEMS = sorted((Path(__file__).resolve().parents[1] / "problems").glob("*.toml"))
JOINT_LIMITS = ("arm.acceleration", "roll.acceleration", "pitch.acceleration", "arm.speed",
                "roll.angle", "pitch.angle", "arm.jerk", "roll.jerk", "pitch.jerk",
                "arm.consistency", "roll.consistency", "pitch.consistency")
CHAINS = (("arm", "psi_dd"), ("roll", "phi_dd"), ("pitch", "theta_dd"))


def keeps_joint_limits(plan, machine):
    """The joint checks a plan breaks: limits, jerks, and its columns' agreement (consistency)."""
    v = verify(plan, machine)
    return [c.name for c in v.violated if c.name in JOINT_LIMITS]


def limit_flips(plan, machine):
    """Per joint, how often the acceleration jumps from one limit to the other (within 1 %)
    between two samples: chatter, which a jerk limit J forbids wherever 2·A > J·dt."""
    out = {}
    for joint, col in CHAINS:
        a, lim = plan.column(col), getattr(machine, joint).max_acceleration
        at = np.abs(a) >= 0.99 * lim
        out[joint] = int(np.sum(at[1:] & at[:-1] & (np.sign(a[1:]) != np.sign(a[:-1]))))
    return out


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


@pytest.mark.parametrize(("start", "level"), [((0.0, 0.0, -0.25), (1.0, 0.0, 1.0)),
                                              ((0.0, 0.0, -1.0), (1.0, 2.0, 1.0))])
def test_pitch_stays_in_range_near_the_bound(start, level):
    """Issue 14: from Gz = −1 (the cabin upside down, θ = ±π) the analytic pitch runs from −π
    below −2π (to −6.28 and −7.02 rad here). Roll and pitch act on G through their sine and
    cosine only, so the target taken one turn up, from +π, is the same motion inside ±2π."""
    plan = plan_limited(step_problem(start, level, 1.0, 1.0))
    assert keeps_joint_limits(plan, M) == []
    theta = plan.column("theta")
    assert theta.min() >= M.pitch.min_angle and theta.max() <= M.pitch.max_angle
    assert plan.column("theta")[0] == pytest.approx(np.pi)  # the equivalent start, one turn up


def narrow_pitch():
    """HTC-07 with a pitch range of ±0.6 rad, and a slow Gx ramp whose target pitch passes the
    bound, stays beyond it and comes back: the joint rests on the bound and leaves it again."""
    m = replace(M, pitch=replace(M.pitch, min_angle=-0.6, max_angle=0.6))
    t = np.array([0.0, 1.0, 6.0, 8.0, 13.0, 15.0])
    g = np.array([[0, 0, 1.5], [0, 0, 1.5], [3, 0, 3], [3, 0, 3], [0, 0, 1.5], [0, 0, 1.5]])
    return Problem("narrow", m, Demand(t, g))


def test_consistent_across_the_hand_overs_at_a_range_bound():
    """Where the joint rests on the bound (target beyond it) and the target comes back, the joint
    leaves the bound by ruckig, not by taking the target's rate at once (the old hand-over: a
    rate jump of 0.5 rad/s in one step, pitch.consistency broken, a second difference of 19
    rad/s²); it brakes ahead of the bound instead of running past it."""
    p = narrow_pitch()
    plan = plan_limited(p)
    assert keeps_joint_limits(plan, p.machine) == []
    assert plan.column("theta").max() == pytest.approx(0.6, abs=1e-6)  # it does reach the bound
    assert plan.solver.extra["braking_steps"] > 0
    assert np.abs(np.diff(plan.column("theta_d"))).max() < 8.0 * p.dt * 1.01  # no rate jump


def test_arm_keeps_its_top_speed_beyond_the_ceiling():
    """A 17 g demand, beyond the 16 g ceiling of the arm's top speed (4.42 rad/s): at 2.82 rad/s²
    and 12.26 rad/s³ the acceleration takes 0.23 s to ramp out, adding a²/(2J) = 0.32 rad/s, so
    the arm starts ramping it out before the top speed (the old plan reached 4.468 rad/s)."""
    t = np.array([0.0, 1.0, 3.0, 6.0])
    g = np.array([[0, 0, 1.4], [0, 0, 1.4], [0, 0, 17.0], [0, 0, 17.0]])
    plan = plan_limited(Problem("17g", M, Demand(t, g)))
    assert keeps_joint_limits(plan, M) == [] and not verify(plan, M).check("arm.speed").violated
    assert plan.column("psi_d").max() == pytest.approx(M.arm.max_speed, abs=1e-3)


def test_a_target_moves_by_whole_turns_into_the_range():
    """A target spanning less than the range minus a turn is moved whole; one spanning more
    changes turn where it leaves, and only there."""
    lo, hi = -2 * np.pi, 2 * np.pi
    down = np.linspace(-np.pi, -7.02, 50)
    assert np.all(whole_turns(down, lo, hi) == 1)
    spin = np.linspace(0.0, 5 * np.pi, 200)  # two and a half turns: more than the range
    turns = whole_turns(spin, lo, hi)
    shifted = spin + 2 * np.pi * turns
    assert np.all((shifted >= lo) & (shifted <= hi))
    assert np.count_nonzero(np.diff(turns)) == 1
    assert np.all(whole_turns(spin, -np.inf, np.inf) == 0)


@pytest.mark.parametrize("path", PROBLEMS, ids=[p.stem for p in PROBLEMS])
def test_no_chatter_between_the_acceleration_limits(path):
    """HTC-07's jerk limits (80 rad/s³: 0.4 rad/s² a step at 200 Hz) forbid a jump between ±5 or
    ±8 rad/s² from one sample to the next, in the column and in what the angles do."""
    p = load_problem(path)
    plan = plan_limited(p)
    assert limit_flips(plan, p.machine) == {"arm": 0, "roll": 0, "pitch": 0}
    for joint, col in CHAINS[1:]:
        felt = second_difference(plan.t, plan.column(col[:-3]))
        assert np.abs(felt).max() <= getattr(p.machine, joint).max_acceleration * (1 + 1e-6)


NO_JERK = replace(M, roll=replace(M.roll, max_jerk=None), pitch=replace(M.pitch, max_jerk=None))


@pytest.mark.parametrize("path", PROBLEMS[:6], ids=[p.stem for p in PROBLEMS[:6]])
def test_gimbals_without_jerk_limits_still_move_smoothly_and_consistently(path):
    """A machine file without roll and pitch jerk limits: the planner keeps a jerk limit of its
    own, so its columns agree (no roll/pitch.consistency failure, which every such plan had when
    ruckig ran second order) and the accelerations do not flip between their limits."""
    p = replace(load_problem(path), machine=NO_JERK)
    plan = plan_limited(p)
    assert keeps_joint_limits(plan, NO_JERK) == []
    assert limit_flips(plan, NO_JERK) == {"arm": 0, "roll": 0, "pitch": 0}


def test_stop_matches_ruckig_velocity_interface():
    """The braking profile against ruckig's own time-optimal stop (velocity interface, target
    rate and acceleration 0): same duration and states along it; its extent against sampling."""
    from ruckig import ControlInterface, InputParameter, Ruckig, Trajectory

    rng = np.random.default_rng(3)
    amax, jmax = 8.0, 80.0
    for _ in range(200):
        state = (rng.uniform(-1, 1), rng.uniform(-3, 3) * rng.choice([1.0, 1e-3]), rng.uniform(-amax, amax))
        inp = InputParameter(1)
        inp.control_interface = ControlInterface.Velocity
        inp.current_position, inp.current_velocity, inp.current_acceleration = [state[0]], [state[1]], [state[2]]
        inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [1e9], [amax], [jmax]
        traj = Trajectory(1)
        Ruckig(1).calculate(inp, traj)
        phases = stop_phases(state[1], state[2], amax, jmax)
        assert sum(d for _, d in phases) == pytest.approx(traj.duration, abs=1e-9)
        times = np.linspace(0.0, traj.duration, 50)
        ours = np.array([run(state, phases, x) for x in times])
        theirs = np.array([[c[0] for c in traj.at_time(x)] for x in times])
        assert np.allclose(ours, theirs, atol=1e-9)
        lo, hi = stop_extent(state, amax, jmax)
        dense = np.array([run(state, phases, x)[0] for x in np.linspace(0.0, traj.duration, 2001)])
        assert lo == pytest.approx(dense.min(), abs=1e-6) and hi == pytest.approx(dense.max(), abs=1e-6)
        assert reach(state[1], state[2], amax, jmax) >= max(hi - state[0], state[0] - lo)
