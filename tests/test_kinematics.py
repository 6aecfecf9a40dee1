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
