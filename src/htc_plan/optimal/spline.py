"""The optimal planner's NLP with its shooting constraints solved in closed form.

The joints are chains of integrators driven by piecewise-constant inputs, so each integrated
quantity (arm speed ψ̇, roll φ, pitch θ) is a C¹ quadratic spline on the control grid: exactly
the trajectories the multiple-shooting NLP admits. Written in uniform quadratic B-spline
coefficients c_0 … c_{N+1} (per joint), interval k [t_k, t_{k+1}] sees only c_k, c_{k+1}, c_{k+2}:

    value at t_k = (c_k + c_{k+1}) / 2,   rate at t_k = (c_{k+1} − c_k) / h,
    input on interval k = (c_k − 2·c_{k+1} + c_{k+2}) / h².

The shooting equations hold identically, the initial state fixes c_0 and c_1, and every cost and
constraint term of interval k depends on one window of 9 coefficients: the Newton matrix of the
remaining 3N unknowns is banded (half-bandwidth 8) and symmetric. Objective and limits are those
of `shooting` (the same node-based tracking cost, regularisation and scaled limits).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.kinematics import cabin_g, cabin_g_rate
from ..model.machine import Machine
from .compiled import compiled
from .shooting import NX, input_limits, scales, value_ranges

NB = 3  # coefficients per knot: arm speed, roll, pitch
WINDOW = 3 * NB  # coefficients one interval sees
ROWS = 16  # constraint rows of one interval: onset at both ends (6), G range (3), node bounds (4), inputs (3)
NPAR = 8  # parameters of one interval: G_ref at both ends (6), the two nodes' cost weights (s)


def coefficient_scale(m: Machine) -> np.ndarray:
    """Physical coefficient = scale × variable, per joint (rad/s, rad, rad)."""
    sc = scales(m)
    return sc.x[[0, 2, 4]]


def _window_states(zc: ca.SX, h: float) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Node states at both ends and the input of one interval from its 9 physical coefficients."""
    c0, c1, c2 = zc[0:3], zc[3:6], zc[6:9]
    v0, r0 = (c0 + c1) / 2, (c1 - c0) / h
    v1, r1 = (c1 + c2) / 2, (c2 - c1) / h
    u = (c0 - 2 * c1 + c2) / h**2

    def state(v: ca.SX, r: ca.SX) -> ca.SX:
        return ca.vertcat(v[0], r[0], v[1], r[1], v[2], r[2])

    return state(v0, r0), state(v1, r1), u


class Buffered:
    """A casadi function of one interval evaluated over N intervals in place on numpy arrays (no
    conversions): inputs and outputs are (N, size) arrays, row k holding interval k's values;
    trailing inputs given as constants are set once for every interval.
    Mapped in chunks of CHUNK intervals, since building a map costs more than linearly in its width."""

    CHUNK = 500

    def __init__(self, fn: ca.Function, n: int, constants: list[np.ndarray] | None = None) -> None:
        self.inputs = [np.zeros((n, fn.nnz_in(i))) for i in range(fn.n_in())]
        for dst, value in zip(self.inputs[len(self.inputs) - len(constants or []):], constants or [], strict=True):
            dst[...] = value  # the trailing inputs, the same for every interval, set once
        self.outputs = [np.zeros((n, fn.nnz_out(i))) for i in range(fn.n_out())]
        maps: dict[int, ca.Function] = {}
        self._calls = []
        for start in range(0, n, self.CHUNK):
            stop = min(n, start + self.CHUNK)
            width = stop - start
            if width not in maps:
                maps[width] = fn.map(width)
            buffer, evaluate = maps[width].buffer()
            for i, a in enumerate(self.inputs):
                buffer.set_arg(i, memoryview(a[start:stop].reshape(-1)))
            for i, a in enumerate(self.outputs):
                buffer.set_res(i, memoryview(a[start:stop].reshape(-1)))
            self._calls.append((buffer, evaluate))

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        for dst, src in zip(self.inputs, args, strict=False):  # the leading inputs; constants stay
            dst[...] = src
        for buffer, evaluate in self._calls:
            evaluate()
            if buffer.ret() != 0:
                raise FloatingPointError("stage function evaluation failed")
        return [a.copy() for a in self.outputs]


@dataclass(frozen=True)
class StageFunctions:
    """Evaluators over N intervals of windows Z (N×9, scaled) and parameters P (N×8):

    full(Z, P, Y) -> cost (N×1), grad (N×9), d (N×16), jac (N×144, each row a column-major 16×9),
    hess (N×81) of cost + Σ Y·d;  trial(Z, P) -> cost, d."""

    full: Buffered
    trial: Buffered


def stage_functions(m: Machine, n: int, h: float, weights: tuple[float, float, float], reg: float
                    ) -> StageFunctions:
    """The cost, limits and derivatives of one interval, evaluated over n intervals, as compiled
    code where a C compiler is at hand (compiled.py), by casadi's virtual machine otherwise. The
    machine, grid step, weights and regularisation enter as data (constants), so one compiled
    library serves every problem."""
    full, trial = stage_casadi()
    k = constants(m, h, weights, reg)
    return StageFunctions(Buffered(compiled(full), n, [k]), Buffered(compiled(trial), n, [k]))


def constants(m: Machine, h: float, weights: tuple[float, float, float], reg: float) -> np.ndarray:
    """The data of the stage functions: h (s), weights, regularisation, arm length (m), gravity
    (m/s²), onset limits (g/s), state and input scales."""
    sc = scales(m)
    onset = [ax.max_onset for ax in m.axes]
    return np.concatenate([[h], weights, [reg, m.arm_length_m, m.gravity_m_per_s2], onset, sc.x, sc.u])


NCONST = 19


def stage_casadi() -> tuple[ca.Function, ca.Function]:
    """full(z, p, y, k) and trial(z, p, k) of one interval as casadi SX functions, k = constants()."""
    k = ca.SX.sym("k", NCONST)
    h, w, reg, d, g, onset, sx, su = k[0], k[1:4], k[4], k[5], k[6], k[7:10], k[10:16], k[16:19]
    z = ca.SX.sym("z", WINDOW)
    p = ca.SX.sym("p", NPAR)
    cs = ca.vertcat(sx[0], sx[2], sx[4])
    x0, x1, u = _window_states(z * ca.repmat(cs, 3, 1), h)
    g0 = ca.vertcat(*cabin_g(x0[0], x0[1], x0[2], x0[4], d, g))
    g1 = ca.vertcat(*cabin_g(x1[0], x1[1], x1[2], x1[4], d, g))
    rate0 = ca.vertcat(*cabin_g_rate(x0[0], x0[1], u[0], x0[2], x0[3], x0[4], x0[5], d, g))
    rate1 = ca.vertcat(*cabin_g_rate(x1[0], x1[1], u[0], x1[2], x1[3], x1[4], x1[5], d, g))
    e0, e1 = g0 - p[0:3], g1 - p[3:6]
    v = u / su
    cost = p[6] * ca.dot(w, e0 * e0) + p[7] * ca.dot(w, e1 * e1) + reg * h * ca.dot(v, v)
    nodes = ca.vertcat(x1[0] / sx[0], x1[1] / sx[1], x1[2], x1[4])
    rows = ca.vertcat(rate0 / onset, rate1 / onset, g1, nodes, v)
    y = ca.SX.sym("y", ROWS)
    lag = cost + ca.dot(y, rows)
    jac = ca.jacobian(rows, z)
    hess = ca.hessian(lag, z)[0]
    full = ca.Function("stage_full", [z, p, y, k], [cost, ca.gradient(cost, z), rows, ca.vec(ca.densify(jac)),
                                                    ca.vec(ca.densify(hess))])
    trial = ca.Function("stage_trial", [z, p, k], [cost, rows])
    return full, trial


def row_bounds(m: Machine, factor: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the 16 rows of an interval, each limit times its factor
    (factors in the order of optimal.N_FACTORS)."""
    f = factor * margin
    sc = scales(m)
    rng = value_ranges(m) * f[[9, 10, 11], None]
    amax = m.arm.max_acceleration * f[6] / sc.x[1]
    ulim = input_limits(m) * np.array([1.0, f[7], f[8]]) / sc.u
    hi = np.concatenate([np.tile(f[:3], 2), [ax.max_g for ax in m.axes] * f[3:6],
                         [rng[0, 1] / sc.x[0], amax, rng[1, 1], rng[2, 1]], ulim])
    lo = np.concatenate([-np.tile(f[:3], 2), [ax.min_g for ax in m.axes] * f[3:6],
                         [rng[0, 0] / sc.x[0], -amax, rng[1, 0], rng[2, 0]], -ulim])
    return lo, hi


def stage_parameters(par: np.ndarray) -> np.ndarray:
    """Per-interval parameters (N, 8) from per-node G_ref and trapezoid weights (N+1, 4): each node's
    cost is counted once, by the interval it starts, the last node by the last interval."""
    n = len(par) - 1
    out = np.zeros((n, NPAR))
    out[:, 0:3] = par[:-1, :3]
    out[:, 3:6] = par[1:, :3]
    out[:, 6] = par[:-1, 3]
    out[-1, 7] = par[-1, 3]
    return out


def coefficients_from_states(m: Machine, x: np.ndarray, h: float) -> np.ndarray:
    """Scaled coefficients (N+2, 3) of splines through node states x (N+1, 6): c_0, c_1 exactly from
    x_0; each later c_{k+1} the mean of what nodes k and k+1 imply (value ± rate·h/2)."""
    v, r = x[:, [0, 2, 4]], x[:, [1, 3, 5]]
    ahead, behind = v + r * h / 2, v - r * h / 2  # c_{k+1} from node k, c_k from node k
    c = np.empty((len(x) + 1, NB))
    c[0] = behind[0]
    c[1] = ahead[0]
    c[2:-1] = (ahead[1:-1] + behind[2:]) / 2
    c[-1] = ahead[-1]
    return c / coefficient_scale(m)


def states_and_inputs(m: Machine, c: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Node states (N+1, 6) and inputs (N, 3) in SI units from scaled coefficients (N+2, 3)."""
    cc = c * coefficient_scale(m)
    v, r = (cc[:-1] + cc[1:]) / 2, (cc[1:] - cc[:-1]) / h
    x = np.empty((len(v), NX))
    x[:, [0, 2, 4]], x[:, [1, 3, 5]] = v, r
    u = (cc[:-2] - 2 * cc[1:-1] + cc[2:]) / h**2
    return x, u


TRACK_TIME_S = 0.2  # time constant of the warm start's tracking of its guess
TRACK_SHARE = 0.95  # share of each joint limit the tracking may use


def tracked_coefficients(m: Machine, x: np.ndarray, h: float) -> np.ndarray:
    """Scaled coefficients (N+2, 3) of splines that follow node states x (N+1, 6) from x[0], with
    values clipped into the joint ranges and inputs and rates inside the joint limits: a critically
    damped tracker per joint (time constant TRACK_TIME_S), its input clipped to TRACK_SHARE of the
    limits. A warm start whose linear limit rows hold strictly, which an interior-point method
    needs: a guess that breaks them (the analytic plan's corner accelerations) leaves slacks at
    their bounds with the rows still broken."""
    kp, kd = 1.0 / TRACK_TIME_S**2, 2.0 / TRACK_TIME_S
    umax = TRACK_SHARE * input_limits(m)
    rmax = TRACK_SHARE * np.array([m.arm.max_acceleration, np.inf, np.inf])
    ranges = TRACK_SHARE * value_ranges(m)
    n = len(x) - 1
    c = np.empty((n + 2, NB))
    for j, (pcol, rcol) in enumerate(((0, 1), (2, 3), (4, 5))):
        low, high = ranges[j]
        ref_p, ref_r = np.clip(x[:, pcol], low, high).tolist(), x[:, rcol].tolist()
        p, r = ref_p[0], ref_r[0]
        um, rm = float(umax[j]), float(rmax[j])
        col = [p - r * h / 2, p + r * h / 2]
        for k in range(n):
            acc = (ref_r[k + 1] - ref_r[k]) / h
            u = acc + kp * (ref_p[k] - p) + kd * (ref_r[k] - r)
            u = min(um, (rm - r) / h, max(-um, (-rm - r) / h, u))
            col.append(2 * col[-1] - col[-2] + h * h * u)
            p, r = p + h * r + h * h * u / 2, r + h * u
        c[:, j] = col
    return c / coefficient_scale(m)
