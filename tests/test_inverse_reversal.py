"""The arm's march with its time reversal (model/inverse.py, the paper's section 6 steps 1-2) where
the forward pass joins the backward one, the step nearest a |G| that falls faster than the arm can
follow, and the angles made continuous: each sample one pass's exact state (ψ̇⁴ + ψ̈² = k, 6.9),
each step's mean acceleration between its ends' (verify's arm.consistency)."""

import numpy as np
import pytest

from htc_plan.checks.diagnose import diagnose
from htc_plan.checks.verify import verify
from htc_plan.model.demand import Demand
from htc_plan.model.inverse import continuous, nearest_step
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem
from htc_plan.planners.analytic import plan_analytic

M = default_machine()


def one_exact_motion(plan) -> None:  # noqa: ANN001
    """The plan's arm is one motion exact in |G|: between two samples the speed changes at a rate
    between the two accelerations (up to round-off), ψ̇⁴ + ψ̈² = k (6.9) at every sample, and G
    is the demand to round-off; verify finds the arm's columns consistent."""
    t, w, a = plan.t, plan.column("psi_d"), plan.column("psi_dd")
    rate = np.diff(w) / np.diff(t)
    slack = 1e-12 * (np.abs(rate) + np.abs(a[1:]) + np.abs(a[:-1]) + 1.0)
    assert np.all(rate >= np.minimum(a[1:], a[:-1]) - slack) and np.all(rate <= np.maximum(a[1:], a[:-1]) + slack)
    k = (np.sum(plan.g_ref**2, axis=1) - 1.0) * (M.gravity_m_per_s2 / M.arm_length_m) ** 2
    assert np.abs(w**4 + a**2 - k).max() < 1e-10 * k.max()
    assert np.abs(plan.g - plan.g_ref).max() < 1e-10
    assert not verify(plan, M).check("arm.consistency").violated


def test_a_sweep_through_zero_just_before_an_offset_stays_one_exact_motion():
    """Gx sweeps from −0.5 to +0.5 g in 2 s at Gz = 4 g (|G| passes a minimum at 2 s, the arm
    almost at rest in acceleration), and Gz's offset to 1.5 g at 1 g/s begins 50 ms after it: the
    backward pass slows the arm ahead of the offset, its acceleration changing sign by the
    minimum, and the forward pass joins it there, with ψ̈'s sign flipped at the join where the step
    needs it (|G| depends on ψ̈² only). A demand within HTC-07's limits, planned exactly."""
    t = np.array([0.0, 1.0, 2.05, 3.0, 4.55, 5.05])
    g = np.column_stack([np.interp(t, [0, 1, 3, 6], [-0.5, -0.5, 0.5, 0.5]), np.zeros_like(t),
                         np.interp(t, [0, 2.05, 4.55, 6], [4.0, 4.0, 1.5, 1.5])])
    p = Problem("sweep", M, Demand(t, g))
    assert not diagnose(p)
    plan = plan_analytic(p)
    one_exact_motion(plan)
    a = plan.column("psi_dd")
    assert a[(plan.t > 2.2) & (plan.t < 4.5)].max() < -0.05  # the arm slows through the offset


def test_a_spike_faster_than_the_arm_stays_one_exact_motion():
    """A pure Gz spike far beyond HTC-07's onset limit (4 -> 6 g in 10 ms, 100 ms at 6 g, -> 2 g in
    20 ms: 200 g/s, diagnose names it): the backward pass cannot meet the rise in reversed time
    and restarts there (a jump in its speed), and the forward pass, which follows the rise, joins
    it only after that restart, never across it: one motion, exact in |G|, consistent."""
    t = np.array([0.0, 0.25, 0.26, 0.36, 0.38, 0.58])
    p = Problem("spike", M, Demand(t, np.column_stack([0 * t, 0 * t, [4.0, 4.0, 6.0, 6.0, 2.0, 2.0]])))
    assert "gz" in [f.axis for f in diagnose(p)]
    one_exact_motion(plan_analytic(p))


@pytest.mark.parametrize("w", [2.693, 4.42], ids=["6g", "top-speed"])
def test_the_step_nearest_a_falling_g_minimises_the_arms_load(w):
    """Where |G| falls faster than the arm can follow, the step taken is the one that brings
    ψ̇⁴ + ψ̈² (6.9: |G|² − 1 in (g/d)² units) nearest the demand from above: the minimum over ψ̈ of
    (ψ̇ + ψ̈·dt)⁴ + ψ̈², up to 6.7's truncation (dt³ terms: a relative 4e-7 at the paper's 6 g speed
    2.693 rad/s, section 7, 3e-6 at HTC-07's top speed 4.42 rad/s; dt = 0.005 s, the paper's
    step). The minimum is found here by Newton's method on the untruncated derivative."""
    dt = 0.005
    acc = nearest_step(w, dt)
    x = acc
    for _ in range(30):
        x -= (4 * dt * (w + x * dt) ** 3 + 2 * x) / (12 * dt * dt * (w + x * dt) ** 2 + 2)
    assert acc < 0.0  # it slows the arm
    assert abs(acc - x) < 1e-5 * abs(x)

    def load(a: float) -> float:
        return (w + a * dt) ** 4 + a * a

    assert load(acc) - load(x) < 1e-9 * load(x)


def test_angles_are_moved_by_whole_turns_into_a_continuous_profile():
    """continuous() changes each angle by whole turns only (the same sine and cosine: the cabin's
    attitude is kept), removes the turn jumps, and starts within (−π, π], as far from HTC-07's
    ±2π as can be: from above π, from below −π and from several turns away."""
    for start in (1.5 * np.pi, -1.5 * np.pi, 4.6, -4.0, 7.5 * np.pi, 0.3):
        raw = start + np.array([0.0, 0.1, 0.2, 0.3]) + np.array([0, 2, -1, 0]) * 2 * np.pi
        out = continuous(raw)
        assert np.allclose(np.sin(out), np.sin(raw), atol=1e-12) and np.allclose(np.cos(out), np.cos(raw), atol=1e-12)
        assert np.allclose(np.diff(out), 0.1, atol=1e-12)
        assert -np.pi < out[0] <= np.pi


def test_the_pitch_of_an_upside_down_cabin_starts_within_half_a_turn():
    """Gz < 0 (the cabin upside down) takes pitch's second branch (model.md, steps 3-4):
    θ = β + π − arcsin(Gx/R'). Steady Gx = −0.5 g at Gz = −1 g: |G|² = 1.25, so Gx0 = 0.5 (Gz0 = 1,
    Gy0 = 0), φ = −atan2(1, 0.5) + arccos(0) = 0.464 rad, s = Gx0·sin φ + cos φ = 1.118, β = 0 and
    θ = π + arcsin(0.5/1.118) = 3.61 rad, beyond π: the plan holds the same attitude one turn down,
    −2.68 rad, within (−π, π], and G is the demand."""
    t = np.array([0.0, 2.0])
    plan = plan_analytic(Problem("upside down", M, Demand(t, np.array([[-0.5, 0.0, -1.0], [-0.5, 0.0, -1.0]]))))
    phi = -np.arctan2(1.0, 0.5) + np.arccos(0.0)
    s = 0.5 * np.sin(phi) + np.cos(phi)
    branch = np.pi - np.arcsin(-0.5 / s)
    assert branch == pytest.approx(3.61, abs=0.005)
    theta = plan.column("theta")
    assert np.ptp(theta) < 1e-12 and -np.pi < theta[0] <= np.pi
    assert theta[0] == pytest.approx(branch - 2 * np.pi, abs=1e-9)
    assert np.abs(plan.g - plan.g_ref).max() < 1e-10
