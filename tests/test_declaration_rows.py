"""The declared optimal-control problem (optimal/declaration.py): the tracking term's weights per
axis, the jerk rows as the solvers see them, and the scale of a jerk without a machine limit."""

from dataclasses import replace

import numpy as np
import pytest

from htc_plan.model.kinematics import cabin_g
from htc_plan.model.machine import default_machine
from htc_plan.optimal import declaration
from htc_plan.optimal.vectors import Controls, Reference, State

M = default_machine()


def steady(n: int, h: float, error: tuple[float, float, float], weights: tuple[float, float, float]) -> dict:
    """The cost terms of n intervals of h s at a steady state (the arm at 2 rad/s, roll 0.3 rad,
    pitch 0.1 rad, no rates, no jerks) against a constant demand that differs from its G by error."""
    x = np.tile(State.pack(psi_d=2.0, psi_dd=0.0, phi=0.3, phi_d=0.0, phi_dd=0.0, theta=0.1, theta_d=0.0,
                           theta_dd=0.0), (n + 1, 1))
    g = np.array(cabin_g(2.0, 0.0, 0.3, 0.1, M.arm_length_m, M.gravity_m_per_s2)) - np.array(error)
    par = np.tile(Reference.pack(start=g, mid=g, end=g), (n, 1))
    k = declaration.data(M, h, declaration.Terms(weights=weights))
    return declaration.cost_terms(x, np.zeros((n, Controls.SIZE)), par, k)


def test_the_tracking_term_weighs_each_axis_by_its_own_weight():
    """The cost is h/6·(|e_k|² + 4·|e_mid|² + |e_k+1|²)_W with |e|²_W = Σ w_i·e_i² (the module's
    docstring): a steady error (0.1, 0.2, −0.3) g over 20 intervals of 0.05 s (1 s) with weights
    (1, 2, 3) costs 1·0.01 + 2·0.04 + 3·0.09 = 0.36 g²·s, and an error on Gy alone costs nothing
    where Gy's weight is 0."""
    costs = steady(20, 0.05, (0.1, 0.2, -0.3), (1.0, 2.0, 3.0))
    assert costs["tracking"] == pytest.approx(0.36, rel=1e-9)
    assert costs["regularisation"] == 0.0
    assert steady(20, 0.05, (0.0, 0.4, 0.0), (1.0, 0.0, 1.0))["tracking"] == pytest.approx(0.0, abs=1e-15)


def test_each_jerk_row_is_seen_in_units_of_its_jerk_limit():
    """The jerk rows carry the machine's jerk limits (HTC-07: arm 20, roll and pitch 80 rad/s³) and
    are divided by their controls' scale, those same limits: the solvers see each jerk row between
    −1 and 1 (times the margin), like the other scaled limit rows, so that one tolerance means the
    same share of every jerk limit."""
    k = declaration.data(M, 0.05, declaration.Terms())
    lo, hi = declaration.bounds(k, margin=1.0)
    names = declaration.declared().row_names
    physical = declaration.limits(M)
    for name, limit in (("arm.jerk", M.arm.max_jerk), ("roll.jerk", M.roll.max_jerk), ("pitch.jerk", M.pitch.max_jerk)):
        row = names.index(name)
        assert (lo[row], hi[row]) == (-1.0, 1.0), name
        assert physical[name] == (-limit, limit)
    x = np.zeros(State.SIZE)
    u = Controls.pack(psi_ddd=10.0, phi_ddd=-40.0, theta_ddd=20.0)
    values = np.asarray(declaration.declared().values(x, u, x, np.zeros(Reference.SIZE), k)).ravel()
    assert [values[names.index(n)] for n in ("arm.jerk", "roll.jerk", "pitch.jerk")] == pytest.approx([0.5, -0.5, 0.25])


def test_a_gimbal_without_a_jerk_limit_is_scaled_by_its_acceleration_limit():
    """Where the machine sets no jerk limit for roll and pitch, their controls are scaled by a jerk
    that reaches full acceleration in the same time for both (20 × the acceleration limit: 100
    rad/s³ for roll's 5 rad/s², 160 for pitch's 8), so that the regularisation prices a jerk
    that takes either gimbal to full acceleration in that time alike."""
    free = replace(M, roll=replace(M.roll, max_jerk=None), pitch=replace(M.pitch, max_jerk=None))
    scale = Controls.of(declaration.control_scale(free))
    assert scale.phi_ddd / M.roll.max_acceleration == pytest.approx(scale.theta_ddd / M.pitch.max_acceleration)
    assert (scale.phi_ddd, scale.theta_ddd) == pytest.approx((100.0, 160.0))
    assert Controls.of(declaration.control_scale(M)).theta_ddd == M.pitch.max_jerk  # with a limit: the limit
    h, n = 0.05, 10
    k = declaration.data(free, h, declaration.Terms())
    x = np.zeros((n + 1, State.SIZE))
    par = np.tile(Reference.pack(start=(0, 0, 1), mid=(0, 0, 1), end=(0, 0, 1)), (n, 1))
    roll = np.tile(Controls.pack(psi_ddd=0.0, phi_ddd=scale.phi_ddd, theta_ddd=0.0), (n, 1))
    pitch = np.tile(Controls.pack(psi_ddd=0.0, phi_ddd=0.0, theta_ddd=scale.theta_ddd), (n, 1))
    reg_roll = declaration.cost_terms(x, roll, par, k)["regularisation"]
    reg_pitch = declaration.cost_terms(x, pitch, par, k)["regularisation"]
    assert reg_roll == pytest.approx(reg_pitch) and reg_roll == pytest.approx(1e-4 * h * n)


def test_the_cone_tracking_error_splits_the_squared_error_into_magnitude_and_direction():
    """declaration.tracking_error: with no cone it is |G − ref|² itself (the exact split
    (|G| − |ref|)² + |G|·|ref|·2(1 − cos β)); with a 5° cone a G 20° off the demand pays the
    direction beyond the cone, |G|·|ref|·2(cos 5° − cos 20°), and one 2° off pays almost nothing
    of its direction (the smooth edge: at most ε = 0.1 of the cone's measure)."""
    import casadi as ca

    from htc_plan.optimal.declaration import Terms, data, tracking_error
    from htc_plan.optimal.vectors import Data

    def err(g, ref, cone):  # noqa: ANN001, ANN202
        c = Data.of(ca.DM(data(M, 0.05, Terms(cone_deg=cone))))
        return float(tracking_error(ca.DM(g), ca.DM(ref), c))

    def off(beta_deg, size):  # noqa: ANN001, ANN202
        b = np.radians(beta_deg)
        return [size * np.sin(b), 0.0, size * np.cos(b)]

    ref = [0.0, 0.0, 3.0]
    for g in ([0.4, -0.2, 2.5], off(20, 3.5), [0.0, 0.0, 4.0]):
        assert err(g, ref, 0.0) == pytest.approx(float(np.sum((np.array(g) - ref) ** 2)), rel=1e-7, abs=1e-7)
    v = 2 * (1 - np.cos(np.radians(5.0)))
    far = err(off(20, 3.5), ref, 5.0)
    assert far == pytest.approx(0.25 + 3.5 * 3.0 * (2 * (1 - np.cos(np.radians(20.0))) - v), rel=2e-3)
    near = err(off(2, 3.0), ref, 5.0)
    assert 0.0 <= near <= 0.1 * v * 9.0
