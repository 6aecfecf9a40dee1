"""The spline form of the declared problem: its shooting constraints solved in closed form.

The joints are chains of integrators driven by piecewise-constant jerks, so the arm speed ψ̇ is
a C¹ quadratic spline and roll φ and pitch θ are C² cubic splines on the control grid: exactly
the trajectories the multiple-shooting NLP admits. Written in uniform B-spline coefficients, the
arm's a_0 … a_N+1 and roll's (and pitch's) c_0 … c_N+2, interval k [t_k, t_k+1] sees a_k … a_k+2
and c_k … c_k+3:

    arm:   ψ̇(t_k) = (a_k + a_k+1)/2,   ψ̈(t_k) = (a_k+1 − a_k)/h,   jerk = (a_k − 2a_k+1 + a_k+2)/h²
    roll:  φ(t_k) = (c_k + 4c_k+1 + c_k+2)/6,  φ̇(t_k) = (c_k+2 − c_k)/(2h),
           φ̈(t_k) = (c_k − 2c_k+1 + c_k+2)/h²,  jerk = (c_k+3 − 3c_k+2 + 3c_k+1 − c_k)/h³

Knot j holds (a_j−1, c_j of roll, c_j of pitch) (knot 0's arm entry is a fixed placeholder), so
interval k's terms depend on the window of knots k … k+3, WINDOW = 12 coefficients; the initial
state fixes the first three knots, and the Newton matrix of the rest is symmetric and banded. Its
band is stored as the windows' (STRUCTURE: half-bandwidth WINDOW − 1 = 11); the outermost
diagonal stays zero, as a window's first coefficient (knot k's a_k−1) is not in interval k's
terms, so the matrix's own half-bandwidth is 10. Cost and limit rows are the declared ones
(`declaration.stage`), evaluated on the node states and jerks of each window.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from ..model.machine import Machine
from .buffered import Buffered
from .compiled import compiled_as
from .declaration import DEFAULT_FEATURES, Features, Terms, data, features, limits, scaled_rows, stage, state_scale
from .vectors import NDATA, NPAR, Controls, Data, State
from .windows import Structure

NB = 3  # coefficients per knot: arm speed, roll, pitch
KNOTS = 4  # knots one interval sees
WINDOW = KNOTS * NB  # coefficients one interval sees
STRUCTURE = Structure(block=NB, window=WINDOW, fixed=3 * NB)  # the initial state fixes knots 0, 1, 2


@lru_cache(maxsize=16)
def coefficient_scale(m: Machine) -> np.ndarray:
    """Physical coefficient = scale × variable, per joint (rad/s, rad, rad); read-only, kept per
    machine (every solve asks twice)."""
    s = State.of(state_scale(m))
    scale = np.array([s.psi_d, s.phi, s.theta])
    scale.setflags(write=False)
    return scale


def cubic_at_knots(k: Any, h: Any) -> tuple[Any, Any, Any]:
    """A uniform cubic B-spline's value, rate and acceleration at each inner knot, from its
    coefficients k (a numpy array or a casadi column, one entry a knot): one entry fewer at each end."""
    return (k[:-2] + 4 * k[1:-1] + k[2:]) / 6, (k[2:] - k[:-2]) / (2 * h), (k[:-2] - 2 * k[1:-1] + k[2:]) / h**2


def cubic_jerks(k: Any, h: Any) -> Any:
    """Its jerk on each interval (constant there), from the four coefficients around it."""
    return (k[3:] - 3 * k[2:-1] + 3 * k[1:-2] - k[:-3]) / h**3


def arm_at_nodes(a: Any, h: Any) -> tuple[Any, Any]:
    """The arm's quadratic B-spline in speed: its speed and acceleration at each node (between
    two coefficients)."""
    return (a[:-1] + a[1:]) / 2, (a[1:] - a[:-1]) / h


def arm_jerks(a: Any, h: Any) -> Any:
    """Its jerk on each interval, from the three coefficients around it."""
    return (a[:-2] - 2 * a[1:-1] + a[2:]) / h**2


def _window_states(zc: ca.SX, h: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Node states at both ends and the jerks of one interval from its 12 physical coefficients."""
    a = ca.vertcat(*(zc[NB * i] for i in (1, 2, 3)))
    r = ca.vertcat(*(zc[NB * i + 1] for i in range(KNOTS)))
    p = ca.vertcat(*(zc[NB * i + 2] for i in range(KNOTS)))
    speed, acc = arm_at_nodes(a, h)
    roll, pitch = cubic_at_knots(r, h), cubic_at_knots(p, h)

    def node(i: int) -> ca.SX:
        return ca.vertcat(speed[i], acc[i], *(v[i] for v in roll), *(v[i] for v in pitch))

    return node(0), node(1), ca.vertcat(arm_jerks(a, h), cubic_jerks(r, h), cubic_jerks(p, h))


@dataclass(frozen=True)
class StageFunctions:
    """Evaluators over N intervals of windows Z (N×12, scaled) and parameters P (N×NPAR), as
    windows.WindowFunctions: full(Z, P, Y, S) -> cost, grad, d, jac, upper, lagrangian grad;
    trial(Z, P) -> cost, d."""

    full: Buffered
    trial: Buffered


def stage_functions(m: Machine, n: int, h: float, terms: Terms, threads: int | None = None
                    ) -> StageFunctions:
    """The cost, limits and derivatives of one interval, evaluated over n intervals, as compiled
    code where a C compiler is at hand (compiled.py), by casadi's virtual machine otherwise. The
    machine, grid step, weights and regularisation enter as data (declaration.data), so one
    compiled library serves every problem. threads: the full function's (default
    evaluation_threads())."""
    full, trial = compiled_stage(features(m, terms))
    k = data(m, h, terms)
    # trial (cost and rows, no derivatives) on one thread: 3.0 against 6.2 ms on two over 12,000
    # intervals here; full on evaluation_threads(): 15.4 against 9.4 ms on two
    return StageFunctions(Buffered(full, n, [k], reuse=True, threads=threads),
                          Buffered(trial, n, [k], reuse=True, threads=1))


def compiled_stage(f: Features) -> tuple[ca.Function, ca.Function]:
    """stage_casadi(f)'s full and trial functions as compiled code where a C compiler is at hand,
    loaded from the cache without declaring them where they were compiled before."""
    return (compiled_as("stage_full", repr(f), lambda: stage_casadi(f)[0]),
            compiled_as("stage_trial", repr(f), lambda: stage_casadi(f)[1]))


def _stage_terms(z: ca.SX, p: ca.SX, k: ca.SX, f: Features) -> tuple[ca.SX, ca.SX]:
    """The declared cost and scaled limit rows of one interval from its WINDOW (12) scaled coefficients."""
    c = Data.of(k)
    xs = State.of(c.x_scale)
    cs = ca.vertcat(xs.psi_d, xs.phi, xs.theta)
    x0, x1, u = _window_states(z * ca.repmat(cs, KNOTS, 1), c.h)
    s = stage(x0, u, x1, p, c, f)
    return s.cost, scaled_rows(s)


@lru_cache(maxsize=8)
def stage_casadi(f: Features = DEFAULT_FEATURES) -> tuple[ca.Function, ca.Function]:
    """full(z, p, y, s, k) and trial(z, p, k) of one interval as casadi SX functions, k =
    declaration.data(); full's last outputs are the upper triangle (windows.upper_pairs' order) of
    its block of the condensed Newton matrix ∇²(cost + y·rows) + Jᵀ·diag(s)·J and the gradient
    ∇(cost + y·rows), formed here in the compiled code with the Jacobian's sparsity, not by numpy
    over dense blocks."""
    k = ca.SX.sym("k", NDATA)
    z = ca.SX.sym("z", WINDOW)
    p = ca.SX.sym("p", NPAR)
    cost, rows = _stage_terms(z, p, k, f)
    y = ca.SX.sym("y", rows.shape[0])
    s = ca.SX.sym("s", rows.shape[0])
    jac = ca.jacobian(rows, z)
    hess, lagrangian_grad = ca.hessian(cost + ca.dot(y, rows), z)
    block = ca.triu(ca.densify(hess + ca.mtimes(jac.T, ca.mtimes(ca.diag(s), jac))))
    full = ca.Function("stage_full", [z, p, y, s, k], [cost, ca.gradient(cost, z), rows, ca.vec(ca.densify(jac)),
                                                       block.nz[:], ca.densify(lagrangian_grad)])
    trial = ca.Function("stage_trial", [z, p, k], [cost, rows])
    return full, trial


def stage_function(m: Machine, h: float, terms: Terms) -> ca.Function:
    """stage(z, p) -> (cost, rows) of one interval with this problem's data, for a casadi NLP
    of the spline form (assembly.window_nlp): what IPOPT solves when the banded method stops."""
    z, p = ca.SX.sym("z", WINDOW), ca.SX.sym("p", NPAR)
    cost, rows = _stage_terms(z, p, ca.SX(ca.DM(data(m, h, terms))), features(m, terms))
    return ca.Function("spline_stage", [z, p], [cost, rows])


def _cubic_triple(v: np.ndarray | float, r: np.ndarray | float, a: np.ndarray | float, h: float) -> np.ndarray:
    """The three cubic B-spline coefficients (…, 3) around a knot with value v, rate r, acceleration a."""
    c1 = v - a * h * h / 6
    return np.stack([c1 - r * h + a * h * h / 2, c1, c1 + r * h + a * h * h / 2], axis=-1)


def coefficients_from_states(m: Machine, x: np.ndarray, h: float) -> np.ndarray:
    """Scaled coefficients (N+3, 3) of splines through node states x (N+1, 8): exact for the
    trajectories of piecewise-constant jerks. The arm's a_0, a_1 exactly from x_0, each later
    a_k+1 the mean of what nodes k and k+1 imply (speed ± acceleration·h/2); roll's and pitch's
    c_0 … c_2 from x_0 and each later c_k+2 from node k."""
    n, s = len(x) - 1, State.of(x)
    c = np.empty((n + 3, NB))
    ahead, behind = s.psi_d + s.psi_dd * h / 2, s.psi_d - s.psi_dd * h / 2
    arm = np.concatenate([[behind[0], ahead[0]], (ahead[1:-1] + behind[2:]) / 2, [ahead[-1]]])
    c[1:, 0], c[0, 0] = arm, arm[0]
    for col, chain in ((1, s.roll), (2, s.pitch)):
        t = _cubic_triple(*chain, h)
        c[:3, col] = t[0]
        c[3:, col] = t[1:, 2]
    return c / coefficient_scale(m)


def states_and_inputs(m: Machine, c: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Node states (N+1, 8) and jerks (N, 3) in SI units from scaled coefficients (N+3, 3)."""
    cc = c * coefficient_scale(m)
    arm, roll, pitch = cc[1:, 0], cc[:, 1], cc[:, 2]
    (phi, phi_d, phi_dd), (theta, theta_d, theta_dd) = cubic_at_knots(roll, h), cubic_at_knots(pitch, h)
    psi_d, psi_dd = arm_at_nodes(arm, h)
    x = State.stack(psi_d=psi_d, psi_dd=psi_dd, phi=phi, phi_d=phi_d, phi_dd=phi_dd, theta=theta, theta_d=theta_d,
                    theta_dd=theta_dd)
    u = Controls.stack(psi_ddd=arm_jerks(arm, h), phi_ddd=cubic_jerks(roll, h), theta_ddd=cubic_jerks(pitch, h))
    return x, u


TRACK_TIME_S = 0.2  # time constant of the warm start's tracking of its guess, at least
TRACK_STEPS = 3.0  # control intervals per time constant: a discrete tracker needs h well below it
TRACK_SHARE = 0.95  # share of each joint limit the tracking may use


def tracked_coefficients(m: Machine, x: np.ndarray, h: float) -> np.ndarray:
    """Scaled coefficients (N+3, 3) of splines that follow node states x (N+1, 8) from x[0], with
    values clipped into the joint ranges and jerks and accelerations inside the joint limits:
    a critically damped tracker per joint (its poles at −1/T, T = TRACK_TIME_S or TRACK_STEPS
    intervals on a coarser grid), its jerk clipped to TRACK_SHARE of the limits. A warm start
    whose linear limit rows hold strictly, which an interior-point method needs: a guess that
    breaks them (the analytic plan's corner accelerations) leaves slacks at their bounds with the
    rows still broken."""
    tc = max(TRACK_TIME_S, TRACK_STEPS * h)
    bounds = limits(m)
    lim = {name: TRACK_SHARE * hi for name, (_, hi) in bounds.items()}
    n, s = len(x) - 1, State.of(x)
    c = np.empty((n + 3, NB))
    # the arm: speed and acceleration under jerk (second order)
    vmax, amax, jmax = lim["arm.speed"], lim["arm.acceleration"], lim["arm.jerk"]
    ref_v, ref_a = np.clip(s.psi_d, -vmax, vmax).tolist(), s.psi_dd.tolist()
    v, a = float(s.psi_d[0]), float(s.psi_dd[0])  # the start as it is: it fixes the first knots
    col = [v - a * h / 2, v + a * h / 2]
    kp, kd = 1.0 / tc**2, 2.0 / tc
    hh, c0, c1 = h * h, col[0], col[1]
    for k in range(n):  # the last two coefficients kept in locals, not indexed (bitwise the same)
        j = (ref_a[k + 1] - ref_a[k]) / h + kp * (ref_v[k] - v) + kd * (ref_a[k] - a)
        j = min(jmax, (amax - a) / h, max(-jmax, (-amax - a) / h, j))  # held to ±jmax and to ±amax after h
        c0, c1 = c1, 2 * c1 - c0 + hh * j
        col.append(c1)
        v, a = v + h * a + hh * j / 2, a + h * j
    c[1:, 0], c[0, 0] = col, col[0]
    # roll and pitch: angle, rate and acceleration under jerk (third order)
    k1, k2, k3 = 3.0 / tc, 3.0 / tc**2, 1.0 / tc**3
    for cj, ((angle, rate, acc), name) in enumerate(((s.roll, "roll"), (s.pitch, "pitch")), start=1):
        low, high = (TRACK_SHARE * b for b in bounds[f"{name}.angle"])
        amax, jmax = lim[f"{name}.acceleration"], lim[f"{name}.jerk"]
        ref_p, ref_r, ref_a = np.clip(angle, low, high).tolist(), rate.tolist(), acc.tolist()
        p, r, a = float(angle[0]), float(rate[0]), float(acc[0])  # the start as it is
        col = _cubic_triple(p, r, a, h).tolist()
        h3, (c0, c1, c2) = h**3, col
        for k in range(n):
            j = (ref_a[k + 1] - ref_a[k]) / h + k1 * (ref_a[k] - a) + k2 * (ref_r[k] - r) + k3 * (ref_p[k] - p)
            j = min(jmax, (amax - a) / h, max(-jmax, (-amax - a) / h, j))
            c0, c1, c2 = c1, c2, h3 * j + 3 * c2 - 3 * c1 + c0
            col.append(c2)
            p, r, a = p + h * r + hh * a / 2 + h3 * j / 6, r + h * a + hh * j / 2, a + h * j
        c[:, cj] = col
    return c / coefficient_scale(m)
