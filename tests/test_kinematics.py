"""Forward kinematics 5.1-5.3 (the paper, section 5) against identities and the full 3-D route."""

import casadi as ca
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from htc_plan.model.kinematics import cabin_g, cabin_g_rate, g_magnitude_squared, steady_roll

D, G = 8.0, 9.81  # HTC-07 arm length and g (paper, section 3 and section 7)
angle = st.floats(-2 * np.pi, 2 * np.pi)
speed = st.floats(-4.5, 4.5)
accel = st.floats(-3.0, 3.0)


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def l_xr(phi):  # eq 4.4
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])


def l_yp(theta):  # eq 4.5
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])


def cabin_to_earth(psi, phi, theta):
    """model.md: the printed 4.7 equals L_zr(90°)ᵀ·L_z0(−ψ)·L_xr(φ)·L_yp(θ) (factors of 4.3-4.5)."""
    l_zr90 = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]])  # eq 4.3
    l_z0 = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])  # eq 4.3
    return l_zr90.T @ l_z0 @ l_xr(phi) @ l_yp(theta)


def printed_4_7(psi, phi, theta):
    """Eq 4.7 as printed in the paper."""
    sp, cp, sf, cf, st_, ct = np.sin(psi), np.cos(psi), np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    return np.array([
        [sp * ct + cp * sf * st_, cp * cf, -sp * st_ + cp * sf * ct],
        [-cp * ct + sp * sf * st_, sp * cf, cp * st_ + sp * sf * ct],
        [cf * st_, -sf, cf * ct],
    ])


@given(speed, accel, angle, angle)
def test_magnitude_identity(psi_d, psi_dd, phi, theta):
    """The rotation of 5.3 preserves length: |G|² = Gx0² + Gy0² + 1 (model.md)."""
    gx, gy, gz = cabin_g(psi_d, psi_dd, phi, theta, D, G)
    assert np.isclose(gx**2 + gy**2 + gz**2, g_magnitude_squared(psi_d, psi_dd, D, G), rtol=1e-12)


@given(angle, angle, angle)
def test_printed_4_7_is_the_product(psi, phi, theta):
    assert np.allclose(printed_4_7(psi, phi, theta), cabin_to_earth(psi, phi, theta), atol=1e-12)


@settings(max_examples=200)
@given(angle, speed, accel, angle, angle)
def test_full_3d_route(psi, psi_d, psi_dd, phi, theta):
    """Specific force of the circling gimbal centre plus gravity, rotated into the cabin, is 5.3."""
    arm = cabin_to_earth(psi, 0.0, 0.0)
    x_a, y_a = arm[:, 0], arm[:, 1]  # direction of travel; gimbal centre -> hub
    position = lambda p: -D * cabin_to_earth(p, 0.0, 0.0)[:, 1]  # noqa: E731
    h = 1e-4  # position'' by central differences in ψ, then a = p'·ψ̈ + p''·ψ̇²
    dp = (position(psi + h) - position(psi - h)) / (2 * h)
    ddp = (position(psi + h) - 2 * position(psi) + position(psi - h)) / h**2
    assert np.allclose(dp, D * x_a, atol=1e-7) and np.allclose(ddp, D * y_a, atol=1e-5)
    accel_earth = D * x_a * psi_dd + D * y_a * psi_d**2  # exact form of p'·ψ̈ + p''·ψ̇²
    specific = (accel_earth + np.array([0.0, 0.0, G])) / G
    expect = cabin_to_earth(psi, phi, theta).T @ specific
    assert np.allclose(cabin_g(psi_d, psi_dd, phi, theta, D, G), expect, atol=1e-12)


def test_at_rest_reads_plus_one_gz():
    assert np.allclose(cabin_g(0.0, 0.0, 0.0, 0.0, D, G), (0.0, 0.0, 1.0))


@given(st.floats(0.1, 4.4))
def test_steady_swing_out(psi_d):
    """Constant ψ̇ with Gx = Gy = 0 needs roll = atan(d·ψ̇²/g) (model.md, 5.3₂ with ψ̈ = 0)."""
    phi = steady_roll(psi_d, D, G)
    gx, gy, gz = cabin_g(psi_d, 0.0, phi, 0.0, D, G)
    assert abs(gx) < 1e-12 and abs(gy) < 1e-12
    assert np.isclose(gz, np.sqrt((D * psi_d**2 / G) ** 2 + 1.0), rtol=1e-12)


@given(speed, accel, st.floats(-20, 20), angle, st.floats(-3, 3), angle, st.floats(-3, 3))
def test_rate_is_the_time_derivative(psi_d, psi_dd, jerk, phi, phi_d, theta, theta_d):
    """cabin_g_rate against a central difference of cabin_g along the motion."""
    h = 1e-6

    def at(s):
        return np.array(cabin_g(psi_d + psi_dd * s + jerk * s * s / 2, psi_dd + jerk * s,
                                phi + phi_d * s, theta + theta_d * s, D, G))

    numeric = (at(h) - at(-h)) / (2 * h)
    exact = np.array(cabin_g_rate(psi_d, psi_dd, jerk, phi, phi_d, theta, theta_d, D, G))
    assert np.allclose(exact, numeric, atol=1e-5 * (1 + np.abs(exact).max()))


def test_same_function_on_casadi_symbols():
    x = ca.SX.sym("x", 4)
    f = ca.Function("f", [x], [ca.vertcat(*cabin_g(x[0], x[1], x[2], x[3], D, G))])
    v = [1.3, -0.4, 0.7, -1.1]
    assert np.allclose(np.array(f(v)).ravel(), cabin_g(*v, D, G), atol=1e-14)


def _motion(t, q0, q1, q2):
    """ψ, φ, θ on a quadratic motion q0 + q1·t + q2·t²/2 and their rates and accelerations."""
    q0, q1, q2 = (np.asarray(a, float) for a in (q0, q1, q2))
    return q0 + q1 * t + q2 * t * t / 2, q1 + q2 * t, q2


def _skew_inverse(m):
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


motion = st.tuples(st.floats(-3, 3), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))


@settings(max_examples=60)
@given(motion, motion, motion)
def test_cabin_rate_against_the_rotation_matrices(q0, q1, q2):
    """skew(ω) = Rᵀ·dR/dt, R the cabin → Earth rotation (model.md), differentiated numerically;
    α = dω/dt likewise."""
    from htc_plan.model.kinematics import cabin_angular_acceleration, cabin_rate

    h = 1e-5
    (psi, phi, theta), (psi_d, phi_d, theta_d), (psi_dd, phi_dd, theta_dd) = _motion(0.0, q0, q1, q2)
    r = cabin_to_earth(psi, phi, theta)
    dr = (cabin_to_earth(*_motion(h, q0, q1, q2)[0]) - cabin_to_earth(*_motion(-h, q0, q1, q2)[0])) / (2 * h)
    omega = np.array(cabin_rate(psi_d, phi, phi_d, theta, theta_d))
    assert np.allclose(_skew_inverse(r.T @ dr), omega, atol=1e-7)
    assert np.allclose(r.T @ dr + (r.T @ dr).T, 0.0, atol=1e-7)

    def w(s):
        (a, b, c), (ad, bd, cd), _ = _motion(s, q0, q1, q2)
        return np.array(cabin_rate(ad, b, bd, c, cd))

    alpha = np.array(cabin_angular_acceleration(psi_d, psi_dd, phi, phi_d, phi_dd, theta, theta_d, theta_dd))
    assert np.allclose((w(h) - w(-h)) / (2 * h), alpha, atol=1e-6)


@given(angle, speed, angle, angle)
def test_a_pure_arm_spin(psi, psi_d, phi, theta):
    """Constant arm speed, gimbals still: ω is ψ̇ along the arm's axis (Earth's vertical) in cabin
    coordinates, and there is no cross-coupled term."""
    from htc_plan.model.kinematics import cabin_rate, cross_coupled

    omega = np.array(cabin_rate(psi_d, phi, 0.0, theta, 0.0))
    assert np.allclose(omega, cabin_to_earth(psi, phi, theta).T @ np.array([0.0, 0.0, psi_d]), atol=1e-12)
    assert np.allclose(cross_coupled(psi_d, phi, 0.0, theta, 0.0), 0.0)


@settings(max_examples=60)
@given(motion, motion, motion, st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1.5, 1.5)))
def test_g_at_a_body_point_against_the_3d_route(q0, q1, q2, r):
    """G at a point r fixed in the cabin equals the specific force of that point, from its position
    in the Earth frame (gimbal centre on the arm plus R·r) differentiated numerically twice, plus
    gravity, rotated into the cabin: to 1e-6 g. At r = 0 it is eq 5.3."""
    from htc_plan.model.kinematics import body_g

    (psi, phi, theta), (psi_d, phi_d, theta_d), (psi_dd, phi_dd, theta_dd) = _motion(0.0, q0, q1, q2)
    r = np.array(r)

    def position(s):
        (a, b, c), _, _ = _motion(s, q0, q1, q2)
        return -D * cabin_to_earth(a, 0.0, 0.0)[:, 1] + cabin_to_earth(a, b, c) @ r

    h = 1e-3
    acc = (-position(2 * h) + 16 * position(h) - 30 * position(0.0) + 16 * position(-h) - position(-2 * h)) / (
        12 * h * h)
    expect = cabin_to_earth(psi, phi, theta).T @ (acc + np.array([0.0, 0.0, G])) / G
    got = np.array(body_g(psi_d, psi_dd, phi, phi_d, phi_dd, theta, theta_d, theta_dd, tuple(r), D, G))
    assert np.allclose(got, expect, atol=1e-6)
    centre = body_g(psi_d, psi_dd, phi, phi_d, phi_dd, theta, theta_d, theta_dd, (0.0, 0.0, 0.0), D, G)
    assert np.allclose(centre, cabin_g(psi_d, psi_dd, phi, theta, D, G), atol=1e-15)
