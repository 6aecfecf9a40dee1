"""What each limit costs: the optimal plan's objective and largest G error as functions of a limit.

For a limit L of the machine (a key of `model.variants`, e.g. `pitch.acceleration`) raised by a
share (default 10 %) to L':

- predicted objective, from the multipliers: J* + ΔL(p), the change of the
  Lagrangian L = f + Σ λ_high·(d − high) − Σ λ_low·(d − low) at the optimal point when the
  machine's data change from p to p' (envelope theorem: dJ*/dp = ∂L/∂p at the optimum). For a
  limit that enters as a bound only this is −Σ λ·Δbound (scaled rows), so that raising a binding
  limit never raises it; a limit that also enters the objective (the jerk limits scale the
  jerks' regularisation) or the rows (the arm's length) is handled by the same difference. The
  problem is one NLP over the whole grid (the banded solver's "windows" are the variables each
  interval sees, not separate solves), so each row has one multiplier and a limit's multiplier
  is the plain sum over its rows. That is the first-order prediction (`objective_first_order`);
  the one reported (`objective`) integrates dJ*/dp by the trapezoid rule between the optimum
  and the point of the sensitivity step below, with that step's multipliers: second order, and
  exact for a quadratic value function (a squared error that a wider G range shrinks).
- predicted largest G error: the plan after one Newton step of the interior-point method on
  the changed problem from the optimal point, its multipliers and slacks kept (the linearised
  KKT system with the bounds moved: the parametric sensitivity step of sIPOPT, Pirnay,
  López-Negrete and Biegler, Math. Prog. Comp. 4, 2012). Rows active at the optimum stay active;
  a row that would become active is not seen, which is what a re-solve is for.
- re-solved (optional): the optimal planner run afresh on the changed machine, exactly as
  `plan --machine-limit KEY=L'` would.

Objective in g²·s (the planner's: weighted squared G error and jerk regularisation), errors in g.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace

import numpy as np

from ..checks.verify import Verification
from ..model.machine import Machine
from ..model.plan import Plan, make_plan
from ..model.problem import Problem
from ..model.variants import machine_keys, value_of, with_value
from . import spline
from .buffered import Buffered
from .declaration import bounds, data, declared
from .grid import dense, rollout
from .newton import NewtonSystem, dual_residual
from .planner import Solved, solve_optimal, terms_of
from .windows import Evaluation, Layout, Point, factorise

SHARE = 0.1  # the default change of a limit: 10 % more of it
SIGNIFICANT = 1e-4  # a limit whose predicted change of the objective exceeds this share of it is listed
SIDE_SHARE = 0.01  # a G range's side is listed when its multipliers are at least this share of the other side's
TINY_SLACK = 1e-14  # slacks of the scaled rows are kept at least this far inside their bounds
AXES = ("gx", "gy", "gz")


@dataclass(frozen=True)
class Score:
    """The objective (g²·s) and the largest G error (g, on which axis) of one plan."""

    objective: float
    max_error_g: float
    axis: str

    def as_dict(self) -> dict[str, object]:
        return {"objective": self.objective, "max_error_g": self.max_error_g, "max_error_axis": self.axis}


@dataclass(frozen=True)
class Predicted(Score):
    """The prediction: objective by the trapezoid rule, and to first order (multipliers at the optimum)."""

    first_order: float = math.nan

    def as_dict(self) -> dict[str, object]:
        return {**super().as_dict(), "objective_first_order": self.first_order}


@dataclass(frozen=True)
class Resolved(Score):
    """A re-solve on the changed machine: its outcome, whether it keeps every limit, its run time."""

    success: bool = False
    status: str = ""
    planning_s: float = 0.0

    def as_dict(self) -> dict[str, object]:
        return {**super().as_dict(), "success": self.success, "status": self.status, "planning_s": self.planning_s}


@dataclass(frozen=True)
class Sensitivity:
    """What one limit costs: its value and the changed value, the plan now, the first-order
    prediction for the changed machine (None where the solver gave no multipliers to trust) and
    the re-solve (None unless asked for)."""

    limit: str  # the limit's name in verify's table (gz.range for gz.max_g)
    key: str  # the machine key changed (model.variants)
    unit: str
    value: float
    changed_value: float
    now: Score
    slope: float | None  # dJ*/d(limit), g²·s per unit of the limit, from the multipliers
    predicted: Predicted | None
    resolved: Resolved | None
    multipliers: str  # where the prediction comes from: "banded", "ipopt", "fatrop", or why there is none

    @property
    def gain(self) -> float:
        """The objective's decrease (g²·s): re-solved where computed, else predicted, else 0."""
        other = self.resolved or self.predicted
        return self.now.objective - other.objective if other is not None else 0.0

    def as_dict(self) -> dict[str, object]:
        return {"limit": self.limit, "key": self.key, "unit": self.unit, "value": self.value,
                "changed_value": self.changed_value, **{f"now_{k}": v for k, v in self.now.as_dict().items()},
                "d_objective_d_limit": self.slope, "multipliers": self.multipliers,
                "predicted": self.predicted.as_dict() if self.predicted is not None else None,
                "resolved": self.resolved.as_dict() if self.resolved is not None else None}


def _largest_error(plan: Plan) -> tuple[float, str]:
    err = np.abs(plan.g - plan.g_ref).max(axis=0)
    i = int(np.argmax(err))
    return float(err[i]), AXES[i]


def changed(value: float, key: str, share: float = SHARE) -> float:
    """The value with `share` more of the limit: a lower limit (min_g) moves down."""
    return value - share * abs(value) if key.endswith(".min_g") else value + share * abs(value)


def keys_of(name: str, v: Verification, solved: Solved | None) -> list[str]:
    """The machine keys behind a limit of verify's table: a G range has two sides (the side it
    binds on, from the multipliers where there are any, else the side its margin is to)."""
    if name.endswith(".range"):
        axis = name.partition(".")[0]
        d = solved.solution.duals if solved is not None else None
        rows = [i for i, n in enumerate(declared(solved.task.features).row_names) if n == name]
        sums = {"max_g": float(d.high[:, rows].sum()), "min_g": float(d.low[:, rows].sum())} if d else {}
        if sums and max(sums.values()) > 0:  # the sides whose multipliers count (at least 1 % of the larger)
            return [f"{axis}.{side}" for side, v in sums.items() if v >= SIDE_SHARE * max(sums.values())]
        c = v.check(name)
        return [f"{axis}.{'max_g' if abs(c.high - c.nearest) <= abs(c.nearest - c.low) else 'min_g'}"]
    return [name] if name in machine_keys() else []


def _limit_name(key: str) -> str:
    part, _, item = key.partition(".")
    return f"{part}.range" if item in ("max_g", "min_g") else key


@dataclass(frozen=True)
class _Functions:
    """The spline form's stage functions over N intervals with one machine's data k (N, NDATA)."""

    full_all: Buffered
    trial_all: Buffered
    k: np.ndarray

    def full(self, z: np.ndarray, p: np.ndarray, y: np.ndarray, s: np.ndarray) -> list[np.ndarray]:
        return self.full_all(z, p, y, s, self.k)

    def trial(self, z: np.ndarray, p: np.ndarray) -> list[np.ndarray]:
        return self.trial_all(z, p, self.k)


@dataclass(frozen=True)
class Evaluated:
    """The spline form at node states with one machine's data: the scaled rows, their bounds and
    scales (N, rows), the objective (g²·s) and the scaled spline coefficients (flat)."""

    rows: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    scale: np.ndarray
    cost: float
    y: np.ndarray


class Predictor:
    """First-order predictions about the optimal plan of a Solved problem, for changed machines.
    Everything is evaluated on the spline form (the banded solver's, compiled where a C compiler
    is at hand) at the optimal node states, whichever solver found them: both forms declare the
    same rows and costs, so their multipliers are the same."""

    def __init__(self, solved: Solved) -> None:
        self.solved = solved
        s, task = solved.solution, solved.task
        self.problem, self.grid, self.terms = solved.problem, solved.grid, terms_of(solved.problem)
        self.d = declared(task.features)
        n = self.grid.n
        full, trial = spline.compiled_stage(task.features)
        self._full, self._trial = Buffered(full, n), Buffered(trial, n)
        self.lay_idx = Layout.of(n, np.zeros((n, self.d.rows)), np.zeros((n, self.d.rows)), spline.STRUCTURE).idx
        duals = s.duals
        self.trusted = duals is not None and s.converged and bool(
            np.all(np.isfinite(duals.low)) and np.all(np.isfinite(duals.high)))
        self.lam_low = duals.low if duals is not None else np.zeros((n, self.d.rows))
        self.lam_high = duals.high if duals is not None else np.zeros((n, self.d.rows))
        self.optimum = self._at(solved.problem.machine)

    def functions(self, m: Machine) -> _Functions:
        return _Functions(self._full, self._trial, np.tile(data(m, self.grid.h, self.terms), (self.grid.n, 1)))

    def _at(self, m: Machine, x: np.ndarray | None = None) -> Evaluated:
        """The spline form at node states x (default: the optimal point) with machine m's data."""
        n, k = self.grid.n, data(m, self.grid.h, self.terms)
        x = self.solved.solution.x if x is None else x
        y = spline.coefficients_from_states(m, x, self.grid.h).ravel()
        cost, rows = self.functions(m).trial(y[self.lay_idx], self.solved.task.par)
        lo, hi = (np.tile(b, (n, 1)) for b in bounds(k, self.solved.factors, f=self.solved.task.features))
        scale = np.tile(np.asarray(self.d.scales(k), dtype=float).ravel(), (n, 1))
        return Evaluated(rows, lo, hi, scale, float(cost.sum()), y)

    def lagrangian_change(self, m: Machine, x: np.ndarray | None = None,
                          lam: tuple[np.ndarray, np.ndarray] | None = None) -> float:
        """ΔL from this machine's data to m's (g²·s) at node states x with multipliers lam (low,
        high; rows in the old scales): default the optimal point and its multipliers."""
        opt = self.optimum
        old = opt if x is None else self._at(self.problem.machine, x)
        new = self._at(m, x)
        lam_low, lam_high = lam or (self.lam_low, self.lam_high)
        ratio = new.scale / opt.scale  # a new scaled residual in the old row's scale

        def change(new_bound: np.ndarray, old_bound: np.ndarray) -> np.ndarray:
            ok = np.isfinite(new_bound) & np.isfinite(old_bound)
            moved = np.where(ok, (new.rows - np.where(ok, new_bound, 0.0)) * ratio, 0.0)
            return moved - np.where(ok, old.rows - np.where(ok, old_bound, 0.0), 0.0)

        return (new.cost - old.cost) + float((lam_high * change(new.hi, opt.hi)).sum()
                                             - (lam_low * change(new.lo, opt.lo)).sum())

    def step(self, m: Machine) -> tuple[Plan, np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """One sensitivity Newton step on machine m's problem from the optimal point: the plan there,
        its node states and its multipliers (low, high; >= 0, in the old rows' scales)."""
        solved, grid = self.solved, self.grid
        opt, new = self.optimum, self._at(m)
        y = new.y
        ratio = opt.scale / new.scale  # old scaled quantities into the new rows' scales
        lay = Layout.of(grid.n, new.lo, new.hi, spline.STRUCTURE)
        old = Layout.of(grid.n, opt.lo, opt.hi, spline.STRUCTURE)  # the slacks to the relaxed bounds, as solved
        s_l = np.where(lay.has_l, np.maximum((opt.rows - old.lo) * ratio, TINY_SLACK), 1.0)
        s_u = np.where(lay.has_u, np.maximum((old.hi - opt.rows) * ratio, TINY_SLACK), 1.0)
        pt = Point(y, s_l, s_u, np.where(lay.has_l, self.lam_low / ratio, 0.0),
                   np.where(lay.has_u, self.lam_high / ratio, 0.0))
        ev = Evaluation(self.functions(m), lay, solved.task.par, pt)
        r_l, r_u = lay.violation(ev.d, pt.s_l, pt.s_u)
        chol, _ = factorise(lay.free_band(ev.upper), 0.0)
        if chol is None:
            raise FloatingPointError("the sensitivity system could not be factorised")
        newton = NewtonSystem(lay, ev, pt, chol, (r_l, r_u, dual_residual(lay, ev)))
        zero = np.zeros_like(pt.s_l)
        st = newton.step(zero, zero)  # complementarity products kept as they are
        _, u = spline.states_and_inputs(m, (y + st.y).reshape(-1, spline.NB), grid.h)
        xs = rollout(solved.task.x0, u, grid.h)
        plan = solved.plan
        lam = (np.maximum(pt.lam_l + st.lam_l, 0.0) * ratio, np.maximum(pt.lam_u + st.lam_u, 0.0) * ratio)
        return make_plan(plan.t, dense(grid, xs, u, plan.t), plan.g_ref, m, plan.method, point_m=plan.point_m), xs, lam

    def predict(self, m: Machine) -> Predicted:
        """The changed machine's objective, to first order (the multipliers at the optimum) and by the
        trapezoid rule on dJ*/dp (with the step's point and multipliers too), and its largest error."""
        objective = self.solved.plan.solver.objective if self.solved.plan.solver else self.optimum.cost
        plan, xs, lam = self.step(m)
        first = self.lagrangian_change(m)
        second = 0.5 * (first + self.lagrangian_change(m, xs, lam))
        return Predicted(objective + second, *_largest_error(plan), first_order=objective + first)


def resolve(problem: Problem, machine: Machine, hooks: object | None = None) -> Resolved:
    """The optimal planner afresh on the problem with this machine."""
    start = time.perf_counter()
    solved = solve_optimal(replace(problem, machine=machine), hooks)  # type: ignore[arg-type]
    plan, ver = solved.plan, solved.verification
    s = plan.solver
    return Resolved(s.objective if s else math.nan, *_largest_error(plan), success=bool(s and s.success and ver.ok),
                    status=s.status if s else "", planning_s=time.perf_counter() - start)


def sensitivities(solved: Solved, keys: Iterable[str] | None = None, share: float = SHARE,
                  re_solve: bool = False, on_stage: Callable[[str], None] | None = None) -> list[Sensitivity]:
    """What each limit costs, ranked by the objective's decrease. keys: the machine keys to
    change (default: every binding limit of the plan and every limit whose multipliers predict a
    change of the objective above SIGNIFICANT of it); share: how much more of each (0.1: 10 %);
    re_solve: also plan afresh on each changed machine (costs a plan each)."""
    problem, plan, ver = solved.problem, solved.plan, solved.verification
    m = problem.machine
    pred = Predictor(solved)
    why = pred.solved.solution.duals.source if pred.trusted and pred.solved.solution.duals else (
        "none: the solve did not converge" if not solved.solution.converged
        else "none: the solver gave no multipliers (re-solve only)")
    if keys is None:
        keys = _default_keys(solved, ver, pred, share)
    now = Score(plan.solver.objective if plan.solver else pred.optimum.cost, *_largest_error(plan))
    units = machine_keys()
    out = []
    for key in dict.fromkeys(keys):
        value = value_of(m, key)
        if value is None or not math.isfinite(value):
            continue
        new_value = changed(value, key, share)
        if new_value == value:
            continue
        varied = with_value(m, key, new_value)
        if on_stage is not None:
            on_stage(f"sensitivity: {key} {value:g} → {new_value:g}")
        slope = predicted = None
        if pred.trusted:
            slope = pred.lagrangian_change(varied) / (new_value - value)
            try:
                predicted = pred.predict(varied)
            except FloatingPointError:
                predicted = None
        resolved = resolve(problem, varied) if re_solve else None
        out.append(Sensitivity(_limit_name(key), key, units[key], value, new_value, now, slope, predicted, resolved,
                               why))
    return sorted(out, key=lambda s: -s.gain)


def _default_keys(solved: Solved, ver: Verification, pred: Predictor, share: float) -> list[str]:
    names = [c.name for c in ver.binding]
    keys = [k for n in names for k in keys_of(n, ver, solved)]
    if pred.trusted:  # limits the multipliers say matter, though the output grid does not show them binding
        lam = (pred.lam_low + pred.lam_high).sum(axis=0)
        for name in dict.fromkeys(pred.d.row_names):
            total = sum(lam[i] for i, n in enumerate(pred.d.row_names) if n == name)
            if total * share > SIGNIFICANT * max(pred.optimum.cost, 1e-300):
                keys += keys_of(name, ver, solved)
    return list(dict.fromkeys(keys))
