"""The spline form of the declared problem: its shooting constraints solved in closed form.

The joints are chains of integrators driven by piecewise-constant inputs, so each integrated
quantity (arm speed ψ̇, roll φ, pitch θ) is a C¹ quadratic spline on the control grid: exactly
the trajectories the multiple-shooting NLP admits. Written in uniform quadratic B-spline
coefficients c_0 … c_{N+1} (per joint), interval k [t_k, t_{k+1}] sees only c_k, c_{k+1}, c_{k+2}:

    value at t_k = (c_k + c_{k+1}) / 2,   rate at t_k = (c_{k+1} − c_k) / h,
    input on interval k = (c_k − 2·c_{k+1} + c_{k+2}) / h².

The shooting equations hold identically, the initial state fixes c_0 and c_1, and every cost and
constraint term of interval k depends on one window of 9 coefficients: the Newton matrix of the
remaining 3N unknowns is banded (half-bandwidth 8) and symmetric. Cost and limit rows are the
declared ones (`declaration.stage`), evaluated on the node states and input of each window.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.machine import Machine
from .compiled import compiled
from .declaration import NDATA, NPAR, NX, ROWS, data, limits, scaled_rows, stage, state_scale, unpack
from .ipm import Structure

NB = 3  # coefficients per knot: arm speed, roll, pitch
WINDOW = 3 * NB  # coefficients one interval sees
STRUCTURE = Structure(block=NB, window=WINDOW, fixed=2 * NB)  # the initial state fixes c_0 and c_1


def coefficient_scale(m: Machine) -> np.ndarray:
    """Physical coefficient = scale × variable, per joint (rad/s, rad, rad)."""
    return state_scale(m)[[0, 2, 4]]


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
    machine, grid step, weights and regularisation enter as data (declaration.data), so one
    compiled library serves every problem."""
    full, trial = stage_casadi()
    k = data(m, h, weights, reg)
    return StageFunctions(Buffered(compiled(full), n, [k]), Buffered(compiled(trial), n, [k]))


def _stage_terms(z: ca.SX, p: ca.SX, k: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The declared cost and scaled limit rows of one interval from its 9 scaled coefficients."""
    c = unpack(k)
    cs = ca.vertcat(c.x_scale[0], c.x_scale[2], c.x_scale[4])
    x0, x1, u = _window_states(z * ca.repmat(cs, 3, 1), c.h)
    s = stage(x0, u, x1, p, c)
    return s.cost, scaled_rows(s)


def stage_casadi() -> tuple[ca.Function, ca.Function]:
    """full(z, p, y, k) and trial(z, p, k) of one interval as casadi SX functions, k = declaration.data()."""
    k = ca.SX.sym("k", NDATA)
    z = ca.SX.sym("z", WINDOW)
    p = ca.SX.sym("p", NPAR)
    cost, rows = _stage_terms(z, p, k)
    y = ca.SX.sym("y", ROWS)
    jac = ca.jacobian(rows, z)
    hess = ca.hessian(cost + ca.dot(y, rows), z)[0]
    full = ca.Function("stage_full", [z, p, y, k], [cost, ca.gradient(cost, z), rows, ca.vec(ca.densify(jac)),
                                                    ca.vec(ca.densify(hess))])
    trial = ca.Function("stage_trial", [z, p, k], [cost, rows])
    return full, trial


def stage_function(m: Machine, h: float, weights: tuple[float, float, float], reg: float) -> ca.Function:
    """stage(z, p) -> (cost, rows) of one interval with this problem's data, for a casadi NLP
    of the spline form (assembly.window_nlp): what IPOPT solves when the banded method stops."""
    z, p = ca.SX.sym("z", WINDOW), ca.SX.sym("p", NPAR)
    cost, rows = _stage_terms(z, p, ca.SX(ca.DM(data(m, h, weights, reg))))
    return ca.Function("spline_stage", [z, p], [cost, rows])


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


TRACK_TIME_S = 0.2  # time constant of the warm start's tracking of its guess, at least
TRACK_STEPS = 2.0  # control intervals per time constant: the discrete tracker is stable below 1
TRACK_SHARE = 0.95  # share of each joint limit the tracking may use


def tracked_coefficients(m: Machine, x: np.ndarray, h: float) -> np.ndarray:
    """Scaled coefficients (N+2, 3) of splines that follow node states x (N+1, 6) from x[0], with
    values clipped into the joint ranges and inputs and rates inside the joint limits: a critically
    damped tracker per joint (time constant TRACK_TIME_S, or TRACK_STEPS intervals on a coarser
    grid: with the input held over an interval it is stable only for h below the time constant),
    its input clipped to TRACK_SHARE of the limits. A warm start whose linear limit rows hold
    strictly, which an interior-point method needs: a guess that breaks them (the analytic plan's
    corner accelerations) leaves slacks at their bounds with the rows still broken."""
    tc = max(TRACK_TIME_S, TRACK_STEPS * h)
    kp, kd = 1.0 / tc**2, 2.0 / tc
    lim = limits(m)
    umax = TRACK_SHARE * np.array([lim[j][1] for j in ("arm.jerk", "roll.acceleration", "pitch.acceleration")])
    rmax = TRACK_SHARE * np.array([lim["arm.acceleration"][1], np.inf, np.inf])
    ranges = TRACK_SHARE * np.array([lim[j] for j in ("arm.speed", "roll.angle", "pitch.angle")])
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
