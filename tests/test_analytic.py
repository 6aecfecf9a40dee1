"""The paper's analytic inverse kinematics (section 6) on the section-7 verification profile."""

import numpy as np
import pytest
from helpers import levels, step_problem
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from htc_plan.checks.diagnose import diagnose
from htc_plan.checks.verify import verify
from htc_plan.model.demand import Segment, demand_from_segments
from htc_plan.model.inverse import onset_step, roll_angle
from htc_plan.model.kinematics import cabin_g
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem
from htc_plan.planners.analytic import analytic_motion, plan_analytic


@pytest.fixture(scope="module")
def plan(verification_problem):
    return plan_analytic(verification_problem)


def at(plan, t_s, column):
    return plan.column(column)[np.searchsorted(plan.t, t_s)]


def test_checkpoints(plan):
    """Paper, section 7 (and model.md): ψ̇ ≈ 1.104 rad/s at 1.41 g and ≈ 2.693 rad/s at 6 g."""
    assert at(plan, 15.0, "psi_d") == pytest.approx(1.104, abs=0.002)   # 1.41 g baseline hold
    assert at(plan, 30.0, "psi_d") == pytest.approx(2.693, abs=0.002)   # 6 g plateau


def test_reversal_tracks_the_whole_profile(plan):
    """The default offset method is exact in |G|; roll and pitch then give Gx, Gy, Gz exactly (to
    round-off: every sample is one pass's exact state, where it slows ahead of the offset too)."""
    assert np.abs(plan.g - plan.g_ref).max() < 1e-9


def test_elliptic_tracks_outside_the_offset(verification_problem):
    """The paper's Jacobi-elliptic method (6.10-6.12): exact up to its 5-term series outside the
    offset (38.58-40.11 s in our file), overshooting |G| in and after the offset."""
    p = plan_analytic(verification_problem.with_settings(arm_offset="elliptic"))
    outside = (p.t < 38.5) | (p.t > 42.0)
    err = np.abs(np.linalg.norm(p.g, axis=1) - np.linalg.norm(p.g_ref, axis=1))
    assert err[outside].max() < 0.05  # the 5-term series of 6.11 is coarse near sn's peak
    assert err[~outside].max() > 0.1  # no real C1 in the offset: the arm lags, |G| overshoots
    assert at(p, 15.0, "psi_d") == pytest.approx(1.104, abs=0.003)


def test_corners_break_the_angular_acceleration_limits(plan, htc07):
    """Exact tracking of a corner needs an unbounded pitch acceleration (model.md, section 7)."""
    v = verify(plan, htc07)
    assert v.check("pitch.acceleration").violated
    assert abs(v.check("pitch.acceleration").peak) > 100 * htc07.pitch.max_acceleration
    assert not v.check("arm.acceleration").violated


def test_printed_root_6_18_has_the_wrong_sign():
    """model.md: with Gx0 = 1 and Gy = 0.5 the root printed in 6.18 gives 65.7°, making Gy = −0.5;
    the right root is 24.3°, which ours returns."""
    gx0, gy = 1.0, 0.5
    printed = np.arctan((gx0 + gy * np.sqrt(1 - gy**2 + gx0**2)) / (1 - gy**2))
    assert np.degrees(printed) == pytest.approx(65.7, abs=0.05)
    assert gx0 * np.cos(printed) - np.sin(printed) == pytest.approx(-0.5, abs=1e-9)
    ours = roll_angle(np.array([gy]), np.array([gx0]))[0]
    assert np.degrees(ours) == pytest.approx(24.3, abs=0.05)
    assert gx0 * np.cos(ours) - np.sin(ours) == pytest.approx(0.5, abs=1e-12)


def test_pitch_compensation_for_pure_gz(plan, htc07):
    """End of section 6: θ_C = arctan(a_t / sqrt(a_n² + 1)) (in g) cancels the Gx of the
    tangential acceleration; sign as in 5.1 (Gy0 = −a_t)."""
    d, g = htc07.arm_length_m, htc07.gravity_m_per_s2
    a_t = -d * plan.column("psi_dd") / g
    a_n = d * plan.column("psi_d") ** 2 / g
    assert np.allclose(plan.column("theta"), np.arctan(a_t / np.sqrt(a_n**2 + 1)), atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(levels(3, 2, (1.2, 6.0)), levels(3, 2, (1.2, 6.0)), st.floats(0.3, 4.0), st.floats(1.0, 4.0))
def test_inverse_then_forward_returns_the_demand(start, level, onset, hold):
    """Random feasible demands (|G| >= 1 throughout, from a 3 s hold so that an offset can begin
    early): forward kinematics of the inverse returns the demand, to round-off (6.2 is solved
    untruncated and each sample is an exact state of the forward or the backward pass, at the
    samples where the plan changes pass too)."""
    p = plan_analytic(step_problem(start, level, onset, hold, first_hold=3.0))
    achieved = np.column_stack(cabin_g(p.column("psi_d"), p.column("psi_dd"), p.column("phi"),
                                       p.column("theta"), 8.0, 9.81))
    assert np.abs(achieved - p.g_ref).max() < 1e-9


def test_onset_step_solves_6_2_untruncated():
    """6.7 keeps (ψ̇ + ψ̈·dt)⁴ to second order in dt (paper, section 6), so its root 6.8 misses k by
    the dt³ and dt⁴ terms; the polished root meets it to round-off. ψ̇ = 2.693 rad/s is the paper's
    6 g speed (section 7), k that of 7 g on HTC-07's 8 m arm (arm_k), dt = 0.005 s the paper's step."""
    w, dt = 2.693, 0.005
    k = (7.0**2 - 1.0) * (9.81 / 8.0) ** 2
    a2 = 1 + 6 * w**2 * dt**2
    printed = (-2 * w**3 * dt + np.sqrt(-2 * w**6 * dt**2 - w**4 + a2 * k)) / a2
    acc = onset_step(w, k, dt)
    assert abs((w + printed * dt) ** 4 + printed**2 - k) > 5e-5  # 4·ψ̇·ψ̈³·dt³ ≈ 1e-4 (ψ̈ ≈ 4.2)
    assert abs((w + acc * dt) ** 4 + acc**2 - k) < 1e-12 * k
    assert acc == pytest.approx(printed, rel=1e-5)


def two_ramps(start, first, second, onsets, holds):  # noqa: ANN001
    """Each axis holds its start 3 s, ramps to first, holds, ramps to second, holds (g, g/s, s)."""
    axes = {a: [Segment(start[i], None, 3.0), Segment(first[i], onsets[0], holds[0]),
                Segment(second[i], onsets[1], holds[1])] for i, a in enumerate(("gx", "gy", "gz"))}
    return Problem("two ramps", default_machine(), demand_from_segments("two ramps", start, axes))


@settings(max_examples=40, deadline=None)
@given(levels(3, 2, (1.2, 9.0)), levels(3, 2, (1.2, 9.0)), levels(3, 2, (1.2, 9.0)),
       st.tuples(st.floats(0.3, 6.0), st.floats(0.3, 6.0)), st.tuples(st.floats(0.5, 3.0), st.floats(0.5, 3.0)))
def test_plans_of_feasible_demands_are_consistent(start, first, second, onsets, holds):
    """Issue 14: each joint's rate agrees with its angle and its acceleration with its rate (verify's
    consistency checks), also where the arm changes from the forward to the backward pass (an
    offset, or a plateau between ramps), on random demands that diagnose finds feasible."""
    p = two_ramps(start, first, second, onsets, holds)
    assume(not diagnose(p))
    v = verify(plan_analytic(p), p.machine)
    for joint in ("arm", "roll", "pitch"):
        assert not v.check(f"{joint}.consistency").violated, (joint, v.check(f"{joint}.consistency").peak)


@pytest.mark.parametrize("gz", [(2.0, 7.0, 2.0), (7.0, 2.0, 7.0)])
def test_slow_ramps_are_consistent_and_exact(gz):
    """Pure Gz at 0.5 g/s (two_ramps, 2 s holds): where the arm follows |G| almost quasi-statically
    both passes differ by their difference convention only, and the plan once zig-zagged between
    them at the ends of the ramps (arm.consistency broken by up to 1e-4 rad/s). Now consistent, and
    ψ̇⁴ + ψ̈² = k (6.9) at every sample."""
    p = two_ramps((0, 0, gz[0]), (0, 0, gz[1]), (0, 0, gz[2]), (0.5, 0.5), (2.0, 2.0))
    plan = plan_analytic(p)
    assert not verify(plan, p.machine).check("arm.consistency").violated
    w, a = plan.column("psi_d"), plan.column("psi_dd")
    k = (np.sum(plan.g_ref**2, axis=1) - 1.0) * (9.81 / 8.0) ** 2
    assert np.abs(w**4 + a**2 - k).max() < 1e-9 * k.max()
    assert np.abs(plan.g - plan.g_ref).max() < 1e-9


def test_a_dip_in_g_faster_than_the_arm_stays_one_motion():
    """Found by the 10,000-demand stress run (benchmarks/stress.py, wide, seed 14, demand 1421):
    while |G| rises slowly (Gy at 0.58 g/s), a fast Gx onset through 0 (12.5 g/s, beyond HTC-07's
    10 g/s) makes |G|² fall by 0.006 g² in one 5 ms sample, less than any step from the arm's
    state can reach (6.8 has no real root), and no join to the backward pass is consistent. The
    arm once jumped onto it (arm.consistency broken by 1.2e-4 rad/s); now it takes the step
    nearest |G| and |G| stays above the demand there, by 2e-4 g (< 1e-3 g), one motion throughout."""
    start = (-0.1015, 0.2722, 2.1344)
    axes = {"gx": [Segment(-0.1015, None, 1.1411), Segment(0.8586, 12.54, 0.5)],
            "gy": [Segment(0.2722, None, 0.6733), Segment(1.2, 0.5813, 0.0)],
            "gz": [Segment(2.1344, None, 1.2674), Segment(2.0, 0.417, 0.0)]}
    p = Problem("dip", default_machine(), demand_from_segments("dip", start, axes))
    assert [f.axis for f in diagnose(p)] == ["gx"]  # the onset: the demand is infeasible there
    plan = plan_analytic(p)
    v = verify(plan, p.machine)
    for joint in ("arm", "roll", "pitch"):
        assert not v.check(f"{joint}.consistency").violated
    excess = np.linalg.norm(plan.g, axis=1) - np.linalg.norm(plan.g_ref, axis=1)
    assert excess.min() > -1e-9 and 1e-5 < excess.max() < 1e-3
    assert np.abs(excess[plan.t < 1.1]).max() < 1e-9  # exact before the dip


def test_the_plan_the_other_planners_start_from_is_the_same_motion(verification_problem):
    """analytic_motion (the optimal planner's warm start, the limited planner's targets) leaves out
    only the report that verifies the plan."""
    judged, bare = plan_analytic(verification_problem), analytic_motion(verification_problem)
    assert bare.solver is None and judged.solver is not None and not judged.solver.success
    assert np.array_equal(bare.joints, judged.joints) and np.array_equal(bare.g, judged.g)


def _wide_demand(rng: np.random.Generator, index: int) -> Problem:
    """A multi-axis demand of ramps and holds, levels within and beyond HTC-07's ranges."""
    start = (float(rng.uniform(-1, 1)), float(rng.uniform(-0.5, 0.5)), float(rng.uniform(1.0, 3.0)))
    spans = {"gx": (-12.0, 12.0), "gy": (-7.0, 7.0), "gz": (-4.0, 18.0)}
    axes = {axis: [Segment(start[i], None, float(rng.uniform(0.5, 2.0)))]
            + [Segment(float(rng.uniform(*spans[axis])), float(rng.uniform(0.3, 15.0)), float(rng.uniform(0.0, 3.0)))
               for _ in range(int(rng.integers(1, 4)))]
            for i, axis in enumerate(("gx", "gy", "gz"))}
    return Problem(f"wide-{index}", default_machine(), demand_from_segments(f"wide-{index}", start, axes))


def test_repeated_steps_are_copied_as_marched(monkeypatch):
    """The arm's march copies a step where its inputs repeat (a plateau reached); both passes
    must give the same floats as marching every sample, on the shipped problems and on 60
    multi-axis demands (offsets with and without restarts, joins, demands beyond the ranges),
    and most of the shipped problems' steps are copied, not marched (their plateaus)."""
    from conftest import PROBLEMS

    from htc_plan.model import inverse
    from htc_plan.model.problem import load_problem

    marched_steps = {False: 0, True: 0}
    skipping = [False]

    def counted(w: float, k: float, dt: float) -> float | None:
        marched_steps[skipping[0]] += 1
        return onset_step(w, k, dt)

    monkeypatch.setattr(inverse, "onset_step", counted)
    rng = np.random.default_rng(15)
    shipped = [load_problem(f) for f in sorted(PROBLEMS.glob("*.toml"))]
    for p in shipped + [_wide_demand(rng, i) for i in range(60)]:
        g = p.demand.sample(p.demand.grid(p.rate_hz))
        k = inverse.arm_k(g, p.machine.arm_length_m, p.machine.gravity_m_per_s2)
        skipping[0] = False
        marched = inverse._reversal(k, p.dt, skip_repeats=False)
        skipping[0] = True
        skipped = inverse._reversal(k, p.dt)
        assert np.array_equal(marched[0], skipped[0]) and np.array_equal(marched[1], skipped[1]), p.name
        if p is shipped[-1]:
            assert marched_steps[True] < 0.4 * marched_steps[False]  # the copies were taken
