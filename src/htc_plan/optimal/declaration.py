"""The optimal-control problem, declared once: states, controls, named cost terms, named limits.

Everything the optimal planner solves is written here, for one control interval [t_k, t_k+h]:

    states   x = (ψ̇, ψ̈, φ, φ̇, φ̈, θ, θ̇, θ̈)   arm speed and acceleration; roll and pitch angle, rate, acceleration
    controls u = (ψ⃛, φ⃛, θ⃛)                    the three jerks, constant on the interval (chains of integrators)
    cost     h/6·(|e(t_k)|² + 4·|e(t_k + h/2)|² + |e(t_k+1)|²)_W + ρ·h·|u/u_scale|²,  e = G − G_ref
    limits   every row below, by the name `verify` gives the same limit

The tracking error and the onset rates are evaluated at the interval's midpoint too (Simpson's
rule for the error's time integral): with nodes alone the objective cannot see what the cabin
does between them, and the optimum would be free to wiggle there. Accelerations are states, so
they are continuous and their limits hold wherever they hold at the nodes (they are linear in
between); the jerks are the controls and carry the drive's jerk limits.

The shooting form (`shooting`, for IPOPT and fatrop) and the spline form (`spline`, for the banded
interior-point method) both call `stage` with the interval's end states and control in their own
coordinates, and both take their bounds from `bounds`: neither writes a term or a limit of its own.
The machine, grid step and objective terms enter as data (`vectors.Data`, one vector), so compiled
code serves every problem. The demand is tracked at its cabin point; the machine's limits hold at
the gimbal centre. States, controls and data are read by name (`vectors`), never by position.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType
from typing import Any

import casadi as ca
import numpy as np

from ..model.kinematics import body_g, cabin_g, cabin_g_rate, cabin_rate, cross_coupled
from ..model.machine import AXES, Machine
from .vectors import NDATA, NPAR, NU, NX, Controls, Data, Element, Reference, State, Vector

MARGIN = 1 - 1e-6  # bounds shrunk by this: keeps the solver's tolerance and round-off inside
TRACK_RATE = 2.0  # rad/s, the scale of roll and pitch rates (no machine limit; a typical magnitude)


@dataclass(frozen=True)
class Terms:
    """What the objective weighs, the problem's part of the data: the weights of the squared G
    error per axis, the regularisation of the jerks, and the cabin point the demand is for
    (m from the gimbal centre, cabin axes; the paper's head at the centre by default)."""

    weights: tuple[float, float, float] = (1.0, 1.0, 1.0)
    regularisation: float = 1e-4
    point_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_weight: float = 0.0  # on the head's squared angular rate |ω|² (g² per (rad/s)²)
    coupled_weight: float = 0.0  # on the squared cross-coupled angular acceleration (g² per (rad/s²)²)
    cone_deg: float = 0.0  # a misalignment of G within this cone costs nothing (|G| still tracked)
    rest_weight: float = 0.0  # on the squared distance from rest, g² per unit (a stop's; state scales)
    steady_weight: float = 0.0  # on the squared distance from a steady spin, g² per unit (the follower's)


def jerk_bound(m: Machine) -> float:
    """A numerical safeguard on the arm's jerk (rad/s³) where the machine sets none: ten times the
    jerk whose tangential load alone would change G at the fastest onset limit."""
    return 10.0 * max(a.max_onset for a in m.axes) * m.gravity_m_per_s2 / m.arm_length_m


def _jerk_scale(j: Any, fallback: float) -> float:
    """A joint's jerk limit, or where it has none fallback (rad/s³): the scale of its control."""
    return j.max_jerk if j.max_jerk is not None else fallback


def state_scale(m: Machine) -> np.ndarray:
    """Physical state = scale × scaled state (NX,): a typical magnitude of each."""
    arm, roll, pitch = (max(j.max_acceleration, 1e-3) for j in m.joints)
    return State.pack(psi_d=m.arm.max_speed or 4.0, psi_dd=arm, phi=1.0, phi_d=TRACK_RATE, phi_dd=roll,
                      theta=1.0, theta_d=TRACK_RATE, theta_dd=pitch)


def control_scale(m: Machine) -> np.ndarray:
    """Physical jerks = scale × scaled controls (NU,): the jerk limits, or a fallback where none."""
    _, roll, pitch = (max(j.max_acceleration, 1e-3) for j in m.joints)
    return Controls.pack(psi_ddd=_jerk_scale(m.arm, jerk_bound(m)), phi_ddd=_jerk_scale(m.roll, 20.0 * roll),
                         theta_ddd=_jerk_scale(m.pitch, 20.0 * pitch))


def _range(j: Any) -> tuple[float, float]:
    return (j.min_angle, j.max_angle) if j.min_angle is not None and j.max_angle is not None else (-np.inf, np.inf)


def data(m: Machine, h: float, terms: Terms) -> np.ndarray:
    """The data vector of a machine, grid step (s) and objective terms."""
    return Data.pack(
        h=h, weights=terms.weights, reg=terms.regularisation, arm_length_m=m.arm_length_m,
        gravity_m_per_s2=m.gravity_m_per_s2,
        onset=[a.max_onset for a in m.axes], g_low=[a.min_g for a in m.axes], g_high=[a.max_g for a in m.axes],
        arm_speed=m.arm.max_speed if m.arm.max_speed is not None else np.inf,
        arm_acceleration=m.arm.max_acceleration, roll_acceleration=m.roll.max_acceleration,
        pitch_acceleration=m.pitch.max_acceleration, arm_jerk=_jerk_scale(m.arm, jerk_bound(m)),
        roll_jerk=_jerk_scale(m.roll, np.inf), pitch_jerk=_jerk_scale(m.pitch, np.inf),
        roll_range=_range(m.roll), pitch_range=_range(m.pitch), x_scale=state_scale(m), u_scale=control_scale(m),
        point=terms.point_m, rate_weight=terms.rate_weight, coupled_weight=terms.coupled_weight,
        cone_chord2=2 * (1 - np.cos(np.radians(terms.cone_deg))),
        max_rate=m.cabin.max_rate if m.cabin.max_rate is not None else np.inf,
        max_coupled=m.cabin.max_coupled if m.cabin.max_coupled is not None else np.inf,
        rest_weight=terms.rest_weight, steady_weight=terms.steady_weight)


@dataclass(frozen=True)
class Row:
    """One limit row: low <= expr <= high, all divided by scale inside the solver."""

    name: str
    expr: Element
    low: Element
    high: Element
    scale: Element = 1.0


@dataclass(frozen=True)
class Stage:
    """What one interval contributes: named cost terms and limit rows."""

    costs: dict[str, Any]
    rows: tuple[Row, ...]

    @property
    def cost(self) -> Any:
        return sum(self.costs.values())


def integrate(x: Vector, u: Vector, h: Element) -> list[Element]:
    """The state after h seconds of constant jerks u from x, exactly (numpy or casadi), in the
    state's order: the arm's speed and acceleration, roll's and pitch's angle, rate and acceleration."""
    s, j = State.of(x), Controls.of(u)

    def chain(angle: Element, rate: Element, acc: Element, jerk: Element) -> list[Element]:
        return [angle + h * rate + h * h / 2 * acc + h**3 / 6 * jerk, rate + h * acc + h * h / 2 * jerk,
                acc + h * jerk]

    return [s.psi_d + h * s.psi_dd + h * h / 2 * j.psi_ddd, s.psi_dd + h * j.psi_ddd,
            *chain(*s.roll, j.phi_ddd), *chain(*s.pitch, j.theta_ddd)]


def cabin_g_of(x: Vector, c: Data) -> Vector:
    """Eq 5.3 at state x: (Gx, Gy, Gz) at the gimbal centre, in g (where the machine's limits hold)."""
    s = State.of(x)
    return ca.vertcat(*cabin_g(s.psi_d, s.psi_dd, s.phi, s.theta, c.arm_length_m, c.gravity_m_per_s2))


def point_g_of(x: Vector, c: Data) -> Vector:
    """G at the demand's cabin point at state x (g): eq 5.3 plus the rigid-body terms of the offset."""
    s, r = State.of(x), (c.point[0], c.point[1], c.point[2])
    return ca.vertcat(*body_g(s.psi_d, s.psi_dd, *s.roll, *s.pitch, r, c.arm_length_m, c.gravity_m_per_s2))


CONE_SOFTNESS = 0.1  # the cone's edge is smoothed over this share of its own measure v


def tracking_error(g: Any, ref: Any, c: Data) -> Any:
    """The squared error of G against its demand (g²) with a direction tolerance (COHAM: a small
    misalignment that the trainee still perceives as coherent). The error splits exactly as
    |G − ref|² = (|G| − |ref|)² + |G|·|ref|·u, u = 2·(1 − cos β), β the angle between them; the
    direction part counts only beyond the cone (u > v, v the cone's u), through a smooth hinge
    h(x) = (x + sqrt(x² + ε²))/2, ε = CONE_SOFTNESS·v, so that Newton's method sees no kink:
    (|G| − |ref|)² + |G|·|ref|·h(u − v), weighted by the mean of the axis weights."""
    ng, nr = ca.norm_2(g), ca.norm_2(ref)
    # written without dividing by |G|·|ref|, so that a demand of 0 g (no direction) stays smooth:
    # |G|·|ref|·h(u − v) = (X + sqrt(X² + (ε·|G|·|ref|)²))/2, X = |G|·|ref|·(u − v)
    gr = ng * nr
    excess = 2 * (gr - ca.dot(g, ref)) - gr * c.cone_chord2
    eps = CONE_SOFTNESS * c.cone_chord2 * gr
    return ca.sum1(c.weights) / 3 * ((ng - nr) ** 2 + (excess + ca.sqrt(excess**2 + eps**2 + 1e-16)) / 2)


def motion_of(x: Vector) -> tuple[Vector, Vector]:
    """The cabin's angular rate ω and the cross-coupled part of its angular acceleration at x."""
    s = State.of(x)
    rates = (s.psi_d, s.phi, s.phi_d, s.theta, s.theta_d)
    return ca.vertcat(*cabin_rate(*rates)), ca.vertcat(*cross_coupled(*rates))


def onset_of(x: Vector, u: Vector, c: Data) -> tuple[Element, Element, Element]:
    """The onset rates (g/s) at state x under jerks u."""
    s = State.of(x)
    return cabin_g_rate(s.psi_d, s.psi_dd, Controls.of(u).psi_ddd, s.phi, s.phi_d, s.theta, s.theta_d,
                        c.arm_length_m, c.gravity_m_per_s2)


@dataclass(frozen=True)
class Features:
    """Which optional parts a problem declares: terms that cost nothing when their weight is zero
    are left out, so that the default problem stays as small (and fast) as it was."""

    motion_costs: bool = False  # the head-rate and cross-coupling cost terms
    cabin_limits: bool = False  # the limit rows on the cabin's angular rate and cross-coupling
    cone: bool = False  # the direction tolerance of the tracking error
    offset: bool = False  # the demand is for a cabin point away from the gimbal centre
    rest: bool = False  # the distance-from-rest cost term (the follower's stop)
    steady: bool = False  # the distance-from-steady cost term (the follower's tracking)


DEFAULT_FEATURES = Features()


def features(m: Machine, terms: Terms) -> Features:
    return Features(terms.rate_weight > 0 or terms.coupled_weight > 0,
                    m.cabin.max_rate is not None or m.cabin.max_coupled is not None, terms.cone_deg > 0,
                    any(terms.point_m), terms.rest_weight > 0, terms.steady_weight > 0)


def stage(x0: Vector, u: Vector, x1: Vector, p: Vector, c: Data, f: Features = DEFAULT_FEATURES) -> Stage:
    """The interval's cost terms and limit rows from its start and end states and its jerks
    (physical units), its parameters p (NPAR: G_ref at start, midpoint, end) and the data c."""
    xm = ca.vertcat(*integrate(x0, u, c.h / 2))  # the state at the interval's midpoint, exactly
    demand = Reference.of(p)

    def simpson(term: Any) -> Any:  # the interval's time integral of term(state, G_ref), Simpson's rule
        return c.h / 6 * (term(x0, demand.start) + 4 * term(xm, demand.mid) + term(x1, demand.end))

    def error(x: Any, ref: Any) -> Any:
        g = point_g_of(x, c) if f.offset else cabin_g_of(x, c)
        return tracking_error(g, ref, c) if f.cone else ca.dot(c.weights, (g - ref) ** 2)

    g1 = cabin_g_of(x1, c)
    v = u / c.u_scale
    costs = {"tracking": simpson(error), "regularisation": c.reg * c.h * ca.dot(v, v)}  # g²·s
    motion: dict[int, tuple[Any, Any]] = {}  # ω and the cross-coupled α at each point, built once

    def motion_at(x: Any) -> tuple[Any, Any]:
        return motion.setdefault(id(x), motion_of(x))

    if f.motion_costs:
        costs["head rate"] = c.rate_weight * simpson(lambda x, ref: ca.sumsqr(motion_at(x)[0]))
        costs["cross-coupling"] = c.coupled_weight * simpson(lambda x, ref: ca.sumsqr(motion_at(x)[1]))
    def from_rest(x: Any, ref: Any) -> Any:  # the arm's speed, roll's and pitch's angle, rate and acceleration
        s = State.of(x)
        return ((s.psi_d / xs.psi_d) ** 2 + s.phi**2 + s.theta**2 + (s.phi_d / xs.phi_d) ** 2
                + (s.theta_d / xs.theta_d) ** 2 + (s.phi_dd / xs.phi_dd) ** 2 + (s.theta_dd / xs.theta_dd) ** 2)

    def from_steady(x: Any, ref: Any) -> Any:  # the arm's acceleration, roll's and pitch's rates
        s = State.of(x)
        return (s.psi_dd / xs.psi_dd) ** 2 + (s.phi_d / xs.phi_d) ** 2 + (s.theta_d / xs.theta_d) ** 2

    xs = State.of(c.x_scale)
    if f.steady:  # |G| holds as well on an orbit of ψ̇⁴ + ψ̈² = k, the arm swinging, the cabin turning with it
        costs["steady"] = c.steady_weight * simpson(from_steady)
    if f.rest:  # how far from rest, over the states' scales (not the arm's acceleration: it brakes freely)
        costs["rest"] = c.rest_weight * simpson(from_rest)
    onsets = [onset_of(x, u, c) for x in (x0, xm, x1)]
    e, j, us = State.of(x1), Controls.of(u), Controls.of(c.u_scale)  # at the end
    rows = (
        *(Row(f"{a}.onset", rate[i], -c.onset[i], c.onset[i], c.onset[i])
          for rate in onsets for i, a in enumerate(AXES)),  # at the start, midpoint and end
        *(Row(f"{a}.range", g1[i], c.g_low[i], c.g_high[i]) for i, a in enumerate(AXES)),
        Row("arm.speed", e.psi_d, -c.arm_speed, c.arm_speed, xs.psi_d),
        Row("arm.acceleration", e.psi_dd, -c.arm_acceleration, c.arm_acceleration, xs.psi_dd),
        Row("roll.angle", e.phi, c.roll_range[0], c.roll_range[1]),
        Row("roll.acceleration", e.phi_dd, -c.roll_acceleration, c.roll_acceleration, xs.phi_dd),
        Row("pitch.angle", e.theta, c.pitch_range[0], c.pitch_range[1]),
        Row("pitch.acceleration", e.theta_dd, -c.pitch_acceleration, c.pitch_acceleration, xs.theta_dd),
        Row("arm.jerk", j.psi_ddd, -c.arm_jerk, c.arm_jerk, us.psi_ddd),
        Row("roll.jerk", j.phi_ddd, -c.roll_jerk, c.roll_jerk, us.phi_ddd),
        Row("pitch.jerk", j.theta_ddd, -c.pitch_jerk, c.pitch_jerk, us.theta_ddd),
    )
    if f.cabin_limits:  # |ω|² <= limit², at the midpoint and the end
        ends = [motion_at(x) for x in (xm, x1)]
        rows += (*(Row("cabin.rate", ca.sumsqr(w), -np.inf, c.max_rate**2) for w, _ in ends),
                 *(Row("cabin.coupled", ca.sumsqr(a), -np.inf, c.max_coupled**2) for _, a in ends))
    return Stage(costs, rows)


def scaled_rows(s: Stage) -> Any:
    """The limit rows as the solvers see them (each divided by its scale)."""
    return ca.vertcat(*(r.expr / r.scale for r in s.rows))


@dataclass(frozen=True)
class Declared:
    """The declared problem of one set of features, as numeric functions of the data k."""

    row_names: tuple[str, ...]
    cost_names: tuple[str, ...]
    bounds: ca.Function  # k -> scaled (low, high) of every row
    scales: ca.Function  # k -> each row's scale
    costs: ca.Function  # (x0, u, x1, p, k) -> each cost term
    values: ca.Function  # (x0, u, x1, p, k) -> every scaled row (each divided by its scale)

    @property
    def rows(self) -> int:
        return len(self.row_names)


def declared(f: Features = DEFAULT_FEATURES) -> Declared:
    """The declaration of features f, declared once (declared() and declared(f) share it: an
    lru_cache alone keys the two calls apart, and declaring costs ~6 ms)."""
    return _declared(f)


@lru_cache(maxsize=8)
def _declared(f: Features) -> Declared:
    k = ca.SX.sym("k", NDATA)
    x0, x1, u, p = ca.SX.sym("x0", NX), ca.SX.sym("x1", NX), ca.SX.sym("u", NU), ca.SX.sym("p", NPAR)
    s = stage(x0, u, x1, p, Data.of(k), f)
    return Declared(
        tuple(r.name for r in s.rows), tuple(s.costs),
        ca.Function("bounds", [k], [ca.vertcat(*(r.low / r.scale for r in s.rows)),
                                    ca.vertcat(*(r.high / r.scale for r in s.rows))]),
        ca.Function("scales", [k], [ca.vertcat(*(r.scale for r in s.rows))]),
        ca.Function("costs", [x0, u, x1, p, k], [ca.vertcat(*s.costs.values())]),
        ca.Function("values", [x0, u, x1, p, k], [scaled_rows(s)]))


@lru_cache(maxsize=1)
def limit_names() -> frozenset[str]:
    """Every limit a row can carry (built on first use: declaring costs ~10 ms)."""
    return frozenset(declared(Features(cabin_limits=True)).row_names)


def bounds(k: np.ndarray, factors: Mapping[str, float] | None = None, margin: float = MARGIN,
           f: Features = DEFAULT_FEATURES) -> tuple[np.ndarray, np.ndarray]:
    """Scaled low and high of every row for the data k, each limit multiplied by its factor
    (by name; 1 for a limit not named) and by margin."""
    d = declared(f)
    lo, hi = (np.asarray(b, dtype=float).ravel() for b in d.bounds(k))
    scale = np.array([(factors or {}).get(name, 1.0) for name in d.row_names]) * margin
    return lo * scale, hi * scale


@lru_cache(maxsize=16)
def limits(m: Machine) -> Mapping[str, tuple[float, float]]:
    """Each declared limit's physical (low, high) for machine m, by name (read-only; kept per
    machine: every warm start asks, a follower twice a cycle)."""
    k = data(m, 1.0, Terms())
    scale = np.asarray(declared().scales(k), dtype=float).ravel()
    lo, hi = bounds(k, margin=1.0)
    pairs = zip(declared().row_names, lo * scale, hi * scale, strict=True)
    return MappingProxyType({name: (float(a), float(b)) for name, a, b in pairs})  # onset rows twice, same bounds


def tightened(factors: Mapping[str, float], broken: Mapping[str, float]) -> dict[str, float]:
    """Factors with each broken limit shrunk by its ratio of bound to peak (broken: name -> ratio)."""
    out = dict(factors)
    for name, ratio in broken.items():
        if name in limit_names():
            out[name] = out.get(name, 1.0) * min(0.995, 0.995 * ratio)
    return out


def cost_terms(x: np.ndarray, u: np.ndarray, par: np.ndarray, k: np.ndarray, f: Features = DEFAULT_FEATURES
               ) -> dict[str, float]:
    """Each named cost term summed over the grid, for node states x (N+1, NX), controls u (N, NU)
    and stage parameters par (N, NPAR): the objective every solver minimises, for comparing plans."""
    from .buffered import Buffered  # here: buffered is not needed to declare

    d = declared(f)
    values = Buffered(d.costs, len(u), [k])(x[:-1], u, x[1:], par)[0]  # in chunks: a map of N costs more than N
    return dict(zip(d.cost_names, values.sum(axis=0).tolist(), strict=True))
