"""Forward kinematics of the centrifuge, eqs 5.1-5.3 of the paper, and their time derivative.

Every function here is written once and evaluates numpy arrays and casadi symbols alike.
Loads are in units of g, positive as the pilot feels them; angles in rad; d in m; g in m/s².
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np


def _lib(*args: Any) -> Any:
    """casadi for symbolic arguments, numpy otherwise (casadi is not imported here: a casadi symbol
    exists only once its caller has imported casadi)."""
    ca = sys.modules.get("casadi")
    if ca is not None and any(isinstance(a, (ca.SX, ca.MX, ca.DM)) for a in args):
        return ca
    return np


def arm_frame_g(psi_d: Any, psi_dd: Any, d: float, g: float) -> tuple[Any, Any, float]:
    """Eq 5.1: (Gx0, Gy0, Gz0) at the gimbal centre: radial, tangential, vertical (g)."""
    return d * psi_d**2 / g, -d * psi_dd / g, 1.0


def cabin_g(psi_d: Any, psi_dd: Any, phi: Any, theta: Any, d: float, g: float) -> tuple[Any, Any, Any]:
    """Eq 5.3: (Gx, Gy, Gz) in the cabin (head) frame from arm speed/acceleration, roll, pitch."""
    m = _lib(psi_d, psi_dd, phi, theta)
    gx0, gy0, gz0 = arm_frame_g(psi_d, psi_dd, d, g)
    sp, cp, st, ct = m.sin(phi), m.cos(phi), m.sin(theta), m.cos(theta)
    s = gx0 * sp + gz0 * cp
    gx = st * s - gy0 * ct
    gy = gx0 * cp - gz0 * sp
    gz = ct * s + gy0 * st
    return gx, gy, gz


def cabin_g_rate(
    psi_d: Any,
    psi_dd: Any,
    psi_ddd: Any,
    phi: Any,
    phi_d: Any,
    theta: Any,
    theta_d: Any,
    d: float,
    g: float,
) -> tuple[Any, Any, Any]:
    """Time derivative of eq 5.3, the onset rates (g/s); psi_ddd is the arm's jerk (rad/s³).

    With s = Gx0·sinφ + cosφ:  s' = Gx0'·sinφ + Gy·φ',  Gy' = Gx0'·cosφ − s·φ',
    Gx' = θ'·Gz + sinθ·s' − Gy0'·cosθ,  Gz' = −θ'·Gx + cosθ·s' + Gy0'·sinθ.
    """
    m = _lib(psi_d, psi_dd, psi_ddd, phi, phi_d, theta, theta_d)
    gx0, gy0, _ = arm_frame_g(psi_d, psi_dd, d, g)
    gx0_d = 2.0 * d * psi_d * psi_dd / g
    gy0_d = -d * psi_ddd / g
    sp, cp, st, ct = m.sin(phi), m.cos(phi), m.sin(theta), m.cos(theta)
    s = gx0 * sp + cp
    gy = gx0 * cp - sp
    gx = st * s - gy0 * ct
    gz = ct * s + gy0 * st
    s_d = gx0_d * sp + gy * phi_d
    gy_d = gx0_d * cp - s * phi_d
    gx_d = theta_d * gz + st * s_d - gy0_d * ct
    gz_d = -theta_d * gx + ct * s_d + gy0_d * st
    return gx_d, gy_d, gz_d


def g_magnitude_squared(psi_d: Any, psi_dd: Any, d: float, g: float) -> Any:
    """|G|² = Gx0² + Gy0² + 1: the rotation of 5.3 preserves length, so the arm alone sets it."""
    gx0, gy0, _ = arm_frame_g(psi_d, psi_dd, d, g)
    return gx0**2 + gy0**2 + 1.0


def steady_arm_speed(g_mag: Any, d: float, g: float) -> np.ndarray:
    """Arm speed (rad/s) giving |G| in steady state (ψ̈ = 0); 0 where |G| <= 1 (numpy only)."""
    k = (np.maximum(np.asarray(g_mag, dtype=float) ** 2 - 1.0, 0.0)) * (g / d) ** 2
    return k**0.25


def steady_roll(psi_d: Any, d: float, g: float) -> Any:
    """Roll angle (rad) of a free swing-out, Gy = 0 at constant arm speed: atan(d·ψ̇²/g)."""
    return np.arctan(d * np.asarray(psi_d) ** 2 / g)


def cabin_rate(psi_d: Any, phi: Any, phi_d: Any, theta: Any, theta_d: Any) -> tuple[Any, Any, Any]:
    """The cabin's absolute angular velocity ω in cabin (head) axes (rad/s), composed from the
    joints (cabin → Earth rotation A(ψ)·L_xr(φ)·L_yp(θ); model.md):
    ω_x = ψ̇ sinθ cosφ − φ̇ cosθ,  ω_y = −ψ̇ sinφ − θ̇,  ω_z = ψ̇ cosθ cosφ + φ̇ sinθ."""
    m = _lib(psi_d, phi, phi_d, theta, theta_d)
    sp, cp, st, ct = m.sin(phi), m.cos(phi), m.sin(theta), m.cos(theta)
    return psi_d * st * cp - phi_d * ct, -psi_d * sp - theta_d, psi_d * ct * cp + phi_d * st


def cross_coupled(psi_d: Any, phi: Any, phi_d: Any, theta: Any, theta_d: Any) -> tuple[Any, Any, Any]:
    """The cross-coupled (Coriolis) part of the cabin's angular acceleration in cabin axes (rad/s²):
    the terms of dω/dt that are products of the arm's rate with the roll and pitch rates, the
    stimulus of turning the gimbals inside the spinning arm."""
    m = _lib(psi_d, phi, phi_d, theta, theta_d)
    sp, cp, st, ct = m.sin(phi), m.cos(phi), m.sin(theta), m.cos(theta)
    return (psi_d * (theta_d * ct * cp - phi_d * st * sp), -psi_d * phi_d * cp,
            -psi_d * (theta_d * st * cp + phi_d * ct * sp))


def cabin_angular_acceleration(psi_d: Any, psi_dd: Any, phi: Any, phi_d: Any, phi_dd: Any, theta: Any,
                               theta_d: Any, theta_dd: Any) -> tuple[Any, Any, Any]:
    """α = dω/dt in cabin axes (rad/s²): the joints' accelerations, the cross-coupled terms
    (cross_coupled) and the roll-pitch products φ̇θ̇."""
    m = _lib(psi_d, psi_dd, phi, phi_d, phi_dd, theta, theta_d, theta_dd)
    sp, cp, st, ct = m.sin(phi), m.cos(phi), m.sin(theta), m.cos(theta)
    cx, cy, cz = cross_coupled(psi_d, phi, phi_d, theta, theta_d)
    return (psi_dd * st * cp - phi_dd * ct + phi_d * theta_d * st + cx,
            -psi_dd * sp - theta_dd + cy,
            psi_dd * ct * cp + phi_dd * st + phi_d * theta_d * ct + cz)


def point_g(g_centre: tuple[Any, Any, Any], omega: tuple[Any, Any, Any], alpha: tuple[Any, Any, Any],
            r: tuple[Any, Any, Any], g: float) -> tuple[Any, Any, Any]:
    """G at a point fixed in the cabin, r metres from the gimbal centre in cabin axes (g): the
    centre's specific force plus the rigid-body terms of the offset, G_r = G_C + (α×r + ω×(ω×r))/g."""
    wx, wy, wz = omega
    ax, ay, az = alpha
    rx, ry, rz = r
    vx, vy, vz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx  # ω × r
    return (g_centre[0] + (ay * rz - az * ry + wy * vz - wz * vy) / g,
            g_centre[1] + (az * rx - ax * rz + wz * vx - wx * vz) / g,
            g_centre[2] + (ax * ry - ay * rx + wx * vy - wy * vx) / g)


def body_g(psi_d: Any, psi_dd: Any, phi: Any, phi_d: Any, phi_dd: Any, theta: Any, theta_d: Any,
           theta_dd: Any, r: tuple[Any, Any, Any], d: float, g: float) -> tuple[Any, Any, Any]:
    """G (g) at the cabin point r (m, cabin axes) from the joint states; eq 5.3 where r = 0."""
    centre = cabin_g(psi_d, psi_dd, phi, theta, d, g)
    omega = cabin_rate(psi_d, phi, phi_d, theta, theta_d)
    alpha = cabin_angular_acceleration(psi_d, psi_dd, phi, phi_d, phi_dd, theta, theta_d, theta_dd)
    return point_g(centre, omega, alpha, r, g)
