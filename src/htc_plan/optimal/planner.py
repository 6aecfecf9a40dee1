"""The whole profile as one nonlinear program (casadi), multiple shooting on a control grid.

States at each node (6): arm speed ψ̇ and acceleration ψ̈, roll φ and its rate, pitch θ and its
rate. Controls on each interval (3, piecewise constant): arm jerk, roll and pitch angular
accelerations. The joints are chains of integrators, integrated exactly (polynomials), so the
shooting constraints are linear; all nonlinearity is in the output map 5.3 and the onset rates.

    minimise   Σ_k w_k · Σ_axes weight·(G(x_k) − G_ref(t_k))²  +  ρ·h·Σ_k |u_k / u_max|²
    subject to x_{k+1} = A x_k + B u_k                 (exact integration)
               |ψ̈| <= arm limit, |φ̈|, |θ̈| <= roll, pitch limits, |ψ̇| <= arm top speed
               φ, θ in their ranges;  G(x_k) in each axis's range
               |G'(x_k, u_k)|, |G'(x_{k+1}, u_k)| <= onset limit   (both ends of each interval)
               x_0 = the steady state of the first demand sample

w_k are trapezoid weights (s), so the first term is the time integral of the squared error.
The regularisation ρ (default 1e-6) makes the optimum unique where G is insensitive to a control
and keeps controls from chattering between nodes, which the node-based objective cannot see; at
full control authority it costs as much as a 1e-3 g error, far below what it could distort.
The onset rate G' involves the jerk since G depends on ψ̈ (model.md). Every variable is scaled by
its machine limit inside; users see SI units only. No square roots appear, so all derivatives
exist at zero speed.

Solvers: "banded" (default) solves this NLP in spline coordinates, where the shooting equations
hold identically (spline), by a banded interior-point method (ipm), and hands to IPOPT what
it cannot solve; "ipopt" and "fatrop" solve the multiple-shooting form itself (shooting).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import lru_cache

import casadi as ca
import numpy as np

from ..checks.verify import Verification, verify
from ..model.kinematics import arm_frame_g, cabin_g, steady_arm_speed
from ..model.machine import Machine
from ..model.plan import Plan, SolverReport, make_plan
from ..model.problem import Problem
from ..planners.analytic import pitch_angle, plan_analytic, roll_angle
from ..planners.limited import plan_limited
from . import ipm, shooting, spline
from .shooting import NU, NX, input_limits, scales, step_matrices, value_ranges
from .spline import NB

TIGHTEN_ROUNDS = 4


@dataclass(frozen=True)
class Grid:
    """Control grid: n intervals of h seconds from t0."""

    t0: float
    h: float
    n: int

    @property
    def nodes(self) -> np.ndarray:
        return self.t0 + self.h * np.arange(self.n + 1)


def control_grid(problem: Problem) -> Grid:
    duration = problem.demand.duration_s
    n = max(1, int(round(duration / problem.settings.control_dt_s)))
    return Grid(float(problem.demand.t[0]), duration / n, n)


class _Iterations(ca.Callback):
    """IPOPT's per-iteration hook: hands (iteration, objective) to whoever listens now."""

    def __init__(self, nx: int, ng: int, npar: int) -> None:
        ca.Callback.__init__(self)
        self.sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "p": npar, "lam_p": npar, "f": 1}
        self.listener = None
        self.count = 0
        self.construct("iterations", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.sizes.get(ca.nlpsol_out(i), 0), 1)

    def eval(self, arg: list) -> list:  # noqa: ANN001
        self.count += 1
        if self.listener is not None:
            self.listener(self.count, float(arg[ca.nlpsol_out().index("f")]))
        return [0]


@dataclass(frozen=True)
class _NLP:
    solver: ca.Function | spline.StageFunctions
    n_vars: int
    n_cons: int
    iterations: _Iterations | None = None
    max_iter: int = 500  # of the banded solver (IPOPT and fatrop hold their own options)
    tol: float = 1e-10


def _pack_index(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Variable order x0, u0, x1, u1, ..., xN (stage-wise, for a banded KKT system)."""
    stride = NX + NU
    xi = (np.arange(n + 1)[:, None] * stride + np.arange(NX)[None, :])
    ui = (np.arange(n)[:, None] * stride + NX + np.arange(NU)[None, :])
    return xi, ui


@lru_cache(maxsize=16)
def _build(m: Machine, n: int, h: float, weights: tuple[float, float, float], reg: float,
           solver: str, max_iter: int, tol: float, time_limit: float | None, verbose: bool) -> _NLP:
    """The NLP solver for this structure (cached: the reference enters as a parameter)."""
    if solver == "banded":
        fns = spline.stage_functions(m, n, h, weights, reg)
        return _NLP(fns, NB * n, spline.ROWS * n, max_iter=max_iter, tol=tol)
    pieces = shooting.build(m, n, h, weights, reg, solver)
    opts: dict[str, object] = {"print_time": False, "error_on_fail": False}
    limit = {"max_wall_time": time_limit} if time_limit else {}
    hook = None
    if solver == "ipopt":
        opts["ipopt"] = {"max_iter": max_iter, "tol": tol, "print_level": 5 if verbose else 0, "sb": "yes",
                         "mu_strategy": "adaptive", "constr_viol_tol": 1e-9, **limit}
        opts.update(pieces.functions)
        hook = _Iterations(int(pieces.w.shape[0]), int(pieces.g.shape[0]), int(pieces.par.shape[0]))
        opts["iteration_callback"] = hook
    else:  # fatrop takes the derivative functions through casadi's function cache
        names = {"jac_g": "nlp_jac_g", "grad_f": "nlp_grad_f", "hess_lag": "nlp_hess_l"}
        opts["cache"] = {names[k]: fn for k, fn in pieces.functions.items()}
        opts.update(structure_detection="manual", N=n, nx=[NX] * (n + 1), nu=[NU] * n + [0],
                    ng=[shooting.NG - NX] * n + [shooting.NG_END])
        opts["fatrop"] = {"max_iter": max_iter, "tol": tol, "print_level": 10 if verbose else 0,
                          **({"max_wall_time": time_limit} if time_limit else {})}
    nlp = ca.nlpsol("htc", solver, {"x": pieces.w, "p": pieces.par, "f": pieces.f, "g": pieces.g}, opts)
    return _NLP(nlp, int(pieces.w.shape[0]), int(pieces.g.shape[0]), hook)


# Limit factors: onset x, y, z; range x, y, z; arm, roll, pitch acceleration; arm speed;
# roll, pitch angle range.
N_FACTORS = 12
MARGIN = 1 - 1e-6  # keeps round-off of the solver's tolerance and of the re-integration inside


def bounds(m: Machine, grid: Grid, factor: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, ...]:
    """lbx, ubx, lbg, ubg of the scaled NLP, every limit multiplied by its factor."""
    n, sc = grid.n, scales(m)
    f = factor * MARGIN
    xi, ui = _pack_index(n)
    lbx, ubx = np.full((n + 1, NX), -np.inf), np.full((n + 1, NX), np.inf)
    for col, (low, high) in zip((0, 2, 4), value_ranges(m) * f[[9, 10, 11], None], strict=True):
        lbx[:, col], ubx[:, col] = low / sc.x[col], high / sc.x[col]
    amax = m.arm.max_acceleration * f[6] / sc.x[1]
    lbx[:, 1], ubx[:, 1] = -amax, amax
    lbx[0], ubx[0] = x0 / sc.x, x0 / sc.x
    ulim = input_limits(m) * np.array([1.0, f[7], f[8]]) / sc.u
    lb, ub = np.empty((n + 1) * NX + n * NU), np.empty((n + 1) * NX + n * NU)
    lb[xi], ub[xi] = lbx, ubx
    lb[ui], ub[ui] = np.tile(-ulim, (n, 1)), np.tile(ulim, (n, 1))
    lo, hi = np.zeros(NX + 9), np.zeros(NX + 9)
    lo[NX:NX + 6], hi[NX:NX + 6] = -np.tile(f[:3], 2), np.tile(f[:3], 2)
    rng_lo = np.array([ax.min_g for ax in m.axes]) * f[3:6]
    rng_hi = np.array([ax.max_g for ax in m.axes]) * f[3:6]
    lo[NX + 6:], hi[NX + 6:] = rng_lo, rng_hi
    lbg = np.concatenate([np.tile(lo, n), rng_lo])
    ubg = np.concatenate([np.tile(hi, n), rng_hi])
    return lb, ub, lbg, ubg


# --- warm starts ---------------------------------------------------------------------------

def initial_state(problem: Problem) -> np.ndarray:
    """The steady state of the first demand sample: ψ̈ = 0, roll and pitch at rest."""
    m = problem.machine
    g0 = problem.demand.g[:1]
    x = quasi_static(m, g0)
    x[:, [1, 3, 5]] = 0.0
    return x[0]


def quasi_static(m: Machine, g_ref: np.ndarray) -> np.ndarray:
    """Each sample's steady-state arm speed and angles (ψ̈ = 0), rates from differences: (n, 6)."""
    d, gr = m.arm_length_m, m.gravity_m_per_s2
    v = np.minimum(steady_arm_speed(np.linalg.norm(g_ref, axis=1), d, gr), m.arm.max_speed or np.inf)
    gx0, gy0, gz0 = arm_frame_g(v, np.zeros_like(v), d, gr)
    phi = roll_angle(g_ref[:, 1], gx0)
    s = gx0 * np.sin(phi) + gz0 * np.cos(phi)
    theta = pitch_angle(g_ref[:, 0], g_ref[:, 2], s, gy0)
    return np.column_stack([v, np.zeros_like(v), phi, np.zeros_like(v), theta, np.zeros_like(v)])


def guess_from_states(m: Machine, grid: Grid, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Node states (n+1, 6) and controls (n, 3) from node values of ψ̇, ψ̈, φ, θ: rates and
    controls by differences on the control grid, clipped to the machine's limits."""
    x = states.copy()
    h = grid.h
    for p in (2, 4):
        x[:, p + 1] = np.gradient(x[:, p], h) if len(x) > 2 else 0.0
    x[:, 1] = np.clip(x[:, 1], -m.arm.max_acceleration, m.arm.max_acceleration)
    u = np.diff(x[:, [1, 3, 5]], axis=0) / h
    lim = input_limits(m)
    return x, np.clip(u, -lim, lim)


def guess_from_plan(m: Machine, grid: Grid, plan: Plan) -> tuple[np.ndarray, np.ndarray]:
    """A warm start from any plan (analytic, limited, ...) sampled at the control nodes."""
    states = np.zeros((grid.n + 1, NX))
    for i, c in ((0, "psi_d"), (1, "psi_dd"), (2, "phi"), (4, "theta")):
        states[:, i] = np.interp(grid.nodes, plan.t, plan.column(c))
    return guess_from_states(m, grid, states)


def rollout(x0: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
    """Node states from x0 under piecewise-constant controls, integrated exactly."""
    a, b = step_matrices(h)
    x = np.empty((len(u) + 1, NX))
    x[0] = x0
    for k in range(len(u)):
        x[k + 1] = a @ x[k] + b @ u[k]
    return x


def dense(grid: Grid, x: np.ndarray, u: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Joint columns ψ, ψ̇, ψ̈, φ, φ̇, φ̈, θ, θ̇, θ̈ at times t from the exact polynomials."""
    h = grid.h
    psi_nodes = np.concatenate([[0.0], np.cumsum(x[:-1, 0] * h + x[:-1, 1] * h**2 / 2 + u[:, 0] * h**3 / 6)])
    k = np.clip(((t - grid.t0) / h).astype(int), 0, grid.n - 1)
    tau = t - grid.nodes[k]
    xs, us = x[k], u[k]
    j = us[:, 0]
    psi_dd = xs[:, 1] + j * tau
    psi_d = xs[:, 0] + xs[:, 1] * tau + j * tau**2 / 2
    psi = psi_nodes[k] + xs[:, 0] * tau + xs[:, 1] * tau**2 / 2 + j * tau**3 / 6
    cols = [psi, psi_d, psi_dd]
    for p, i in ((2, 1), (4, 2)):
        acc = us[:, i]
        cols += [xs[:, p] + xs[:, p + 1] * tau + acc * tau**2 / 2, xs[:, p + 1] + acc * tau, acc]
    return np.column_stack(cols)


# --- solving --------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Solution:
    x: np.ndarray
    u: np.ndarray
    objective: float
    stats: dict[str, object]
    solve_s: float


def _solve(nlp: _NLP, m: Machine, grid: Grid, par: np.ndarray, x: np.ndarray, u: np.ndarray,
           x0: np.ndarray, factor: np.ndarray, verbose: bool,
           on_iteration: Callable[[int, float], None] | None = None, deadline: float = math.inf) -> _Solution:
    if isinstance(nlp.solver, spline.StageFunctions):
        return _solve_banded(nlp, m, grid, par, x, x0, factor, verbose, on_iteration, deadline)
    sc = scales(m)
    xi, ui = _pack_index(grid.n)
    w0 = np.empty(nlp.n_vars)
    w0[xi], w0[ui] = x / sc.x, u / sc.u
    lbx, ubx, lbg, ubg = bounds(m, grid, factor, x0)
    w0 = np.clip(w0, lbx, ubx)
    start = time.perf_counter()
    if nlp.iterations is not None:
        nlp.iterations.count, nlp.iterations.listener = 0, on_iteration
    try:
        with _quiet(not verbose), _interruptible() as interrupted:
            res = nlp.solver(x0=w0, p=par.ravel(), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    finally:
        if nlp.iterations is not None:
            nlp.iterations.listener = None
    if interrupted:  # casadi turns Ctrl-C into a failed solve; make it an interrupt again
        raise KeyboardInterrupt
    elapsed = time.perf_counter() - start
    w = np.asarray(res["x"]).ravel()
    return _Solution(w[xi] * sc.x, w[ui] * sc.u, float(res["f"]), dict(nlp.solver.stats()), elapsed)


def _solve_banded(nlp: _NLP, m: Machine, grid: Grid, par: np.ndarray, x: np.ndarray,
                  x0: np.ndarray, factor: np.ndarray, verbose: bool,
                  on_iteration: Callable[[int, float], None] | None, deadline: float) -> _Solution:
    """The same NLP in spline coordinates (spline), by the banded interior-point method."""
    start_x = x.copy()
    start_x[0] = x0
    c0 = spline.tracked_coefficients(m, start_x, grid.h)
    lo, hi = spline.row_bounds(m, factor, MARGIN)
    lo, hi = np.tile(lo, (grid.n, 1)), np.tile(hi, (grid.n, 1))
    start = time.perf_counter()
    res = ipm.solve(nlp.solver, spline.stage_parameters(par), c0.ravel(), lo, hi, max_iter=nlp.max_iter,
                    tol=nlp.tol, deadline=deadline, on_iteration=on_iteration, verbose=verbose)
    elapsed = time.perf_counter() - start
    xs, us = spline.states_and_inputs(m, res.y.reshape(-1, NB), grid.h)
    stats = {"success": res.success, "return_status": res.status, "iter_count": res.iterations}
    return _Solution(xs, us, res.objective, stats, elapsed)


@contextlib.contextmanager
def _interruptible():
    """Record a SIGINT that arrives during a solve (casadi swallows it into a solver failure)."""
    flag: list[bool] = []

    def handler(signum, frame):  # noqa: ANN001
        flag.append(True)
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread: leave signals alone
        yield flag
        return
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def _quiet(on: bool):
    """Silence the solver's C-level output (IPOPT's banner, casadi's warnings) unless verbose:
    what matters of it reaches the user through the SolverReport."""
    if not on:
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        for fd, target in zip(saved, (1, 2), strict=True):
            os.dup2(fd, target)
            os.close(fd)


def parameters(problem: Problem, grid: Grid) -> np.ndarray:
    """Per node: G_ref (3) and the trapezoid weight (s): (n+1, 4)."""
    ref = problem.demand.sample(grid.nodes)
    wq = np.full(grid.n + 1, grid.h)
    wq[[0, -1]] = grid.h / 2
    return np.column_stack([ref, wq])


def objective(problem: Problem, grid: Grid, x: np.ndarray, u: np.ndarray) -> float:
    """The NLP's objective at node states x and controls u (numpy), for comparing plans."""
    m, s = problem.machine, problem.settings
    par = parameters(problem, grid)
    g = np.column_stack(cabin_g(x[:, 0], x[:, 1], x[:, 2], x[:, 4], m.arm_length_m, m.gravity_m_per_s2))
    track = float(np.sum(par[:, 3] * ((g - par[:, :3]) ** 2 @ np.array(s.weights))))
    return track + s.regularisation * grid.h * float(np.sum((u / scales(m).u) ** 2))


def _settled_error(problem: Problem, plan: Plan, settle_s: float = 2.0) -> float:
    """Largest |G error| (g) where the demand is constant for settle_s before and after: a good
    optimum tracks there exactly whenever the level is within the machine's ranges."""
    g_ref, t = plan.g_ref, plan.t
    step = np.any(np.abs(np.diff(g_ref, axis=0)) > 1e-12, axis=1)  # changes between i and i+1
    idx = np.arange(len(t))
    changed_before = np.concatenate([[False], step])
    last = np.maximum.accumulate(np.where(changed_before, idx, 0))
    changes_after = np.concatenate([step, [False]])
    nxt = np.minimum.accumulate(np.where(changes_after, idx, len(t) - 1)[::-1])[::-1]
    settled = ((t - t[last]) >= settle_s) & ((t[nxt] - t) >= settle_s)
    if not settled.any():
        return 0.0
    return float(np.abs(plan.g - g_ref)[settled].max())


@dataclass(frozen=True)
class _Attempt:
    """One solve and what it gives on the output grid."""

    sol: _Solution
    x: np.ndarray  # node states re-integrated from the controls
    plan: Plan
    ver: Verification

    @property
    def converged(self) -> bool:
        return bool(self.sol.stats.get("success", False))

    def key(self) -> tuple[bool, bool, float]:
        """Sort key: a converged solve first, then one that keeps the limits, then the lower objective."""
        return (not self.converged, not self.ver.ok, self.sol.objective)


def plan_optimal(problem: Problem, warm_start: Plan | None = None, verbose: bool = False,
                 on_iteration: Callable[[int, float], None] | None = None) -> Plan:
    """Plan the whole profile as one NLP, warm-started from warm_start (default: the analytic
    plan); checked on the output grid and re-solved with tightened limits until verify passes.

    A poor local minimum shows as an error on settled plateaus of the demand, which a good optimum
    tracks exactly: then the NLP is solved again from the quasi-static guess and the better kept.
    """
    total = time.perf_counter()
    m, s = problem.machine, problem.settings
    grid = control_grid(problem)
    nlp = _build(m, grid.n, grid.h, tuple(s.weights), s.regularisation, s.solver, s.max_iter, s.tol,
                 s.time_limit_s, verbose)
    setup = time.perf_counter() - total  # ~0 when the NLP of this structure was built before
    par = parameters(problem, grid)
    x0 = initial_state(problem)
    t_out = problem.demand.grid(problem.rate_hz)
    g_ref = problem.demand.sample(t_out)
    first, (x_guess, u_guess) = _first_guess(problem, grid, warm_start)
    setup = time.perf_counter() - total

    deadline = total + s.time_limit_s if s.time_limit_s else math.inf
    fallbacks: list[str] = []

    def attempt(x: np.ndarray, u: np.ndarray, factor: np.ndarray) -> _Attempt:
        sol = _solve(nlp, m, grid, par, x, u, x0, factor, verbose, on_iteration, deadline)
        status = str(sol.stats.get("return_status"))
        if s.solver == "banded" and not sol.stats.get("success") and status != "Maximum_WallTime_Exceeded":
            # The banded method has no feasibility restoration: hand what it could not solve to IPOPT.
            backup = _build(m, grid.n, grid.h, tuple(s.weights), s.regularisation, "ipopt", s.max_iter, s.tol,
                            s.time_limit_s, verbose)
            again = _solve(backup, m, grid, par, x, u, x0, factor, verbose, on_iteration, deadline)
            fallbacks.append(status)
            sol = replace(again, solve_s=sol.solve_s + again.solve_s)
        xs = rollout(x0, sol.u, grid.h)
        plan = make_plan(t_out, dense(grid, xs, sol.u, t_out), g_ref, m, "optimal")
        return _Attempt(sol, xs, plan, verify(plan, m))

    factor = np.ones(N_FACTORS)
    tried = [first]
    best = attempt(x_guess, u_guess, factor)
    iterations, solve_s = _iters(best.sol), best.sol.solve_s
    if (_settled_error(problem, best.plan) > 0.02 or not best.converged) and time.perf_counter() < deadline:
        second = "analytic" if first == "quasi-static" else "quasi-static"
        alt = attempt(*_guess(problem, grid, second), factor)
        iterations, solve_s = iterations + _iters(alt.sol), solve_s + alt.sol.solve_s
        tried.append(second)
        best = min(best, alt, key=_Attempt.key)
    rounds = 0
    while not best.ver.ok and rounds < TIGHTEN_ROUNDS and best.converged and time.perf_counter() < deadline:
        factor = _tighten(factor, best.ver)
        best = attempt(best.sol.x, best.sol.u, factor)
        iterations, solve_s, rounds = iterations + _iters(best.sol), solve_s + best.sol.solve_s, rounds + 1
    kept = _keep_warm_start(problem, grid, x0, u_guess, best, t_out, g_ref)
    report = _report(best, nlp, iterations, setup, solve_s, rounds, tried, grid, factor, kept, s.time_limit_s,
                     fallbacks)
    settings = {"control_dt_s": grid.h, "intervals": grid.n, "solver": s.solver,
                "warm_start": tried[0], "planning_s": time.perf_counter() - total}
    chosen = kept.plan if kept is not None else best.plan
    return make_plan(t_out, chosen.joints, g_ref, m, "optimal", report, settings)


def _guess(problem: Problem, grid: Grid, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Node states and controls of a named warm start: analytic, limited or quasi-static."""
    m = problem.machine
    if name == "quasi-static":
        return guess_from_states(m, grid, quasi_static(m, problem.demand.sample(grid.nodes)))
    if name == "limited":
        return guess_from_plan(m, grid, plan_limited(problem))
    return guess_from_plan(m, grid, plan_analytic(problem))


def _first_guess(problem: Problem, grid: Grid, warm_start: Plan | None
                 ) -> tuple[str, tuple[np.ndarray, np.ndarray]]:
    if warm_start is not None:
        return "given plan", guess_from_plan(problem.machine, grid, warm_start)
    name = problem.settings.warm_start
    return name, _guess(problem, grid, name)


def _keep_warm_start(problem: Problem, grid: Grid, x0: np.ndarray, u_guess: np.ndarray, best: _Attempt,
                     t_out: np.ndarray, g_ref: np.ndarray) -> _Attempt | None:
    """The warm start's own controls, re-integrated, when that plan keeps every limit and scores
    better than the solver's point (a solver never hands back worse than a feasible start)."""
    xs = rollout(x0, u_guess, grid.h)
    plan = make_plan(t_out, dense(grid, xs, u_guess, t_out), g_ref, problem.machine, "optimal")
    ver = verify(plan, problem.machine)
    score = objective(problem, grid, xs, u_guess)
    if ver.ok and (not best.ver.ok or score < best.sol.objective):
        stats = {"success": True, "return_status": "warm start kept"}
        return _Attempt(_Solution(xs, u_guess, score, stats, 0.0), xs, plan, ver)
    return None


def _iters(sol: _Solution) -> int:
    return int(sol.stats.get("iter_count", 0) or 0)


_FACTOR_OF = {**{f"{a}.onset": i for i, a in enumerate(("gx", "gy", "gz"))},
              **{f"{a}.range": 3 + i for i, a in enumerate(("gx", "gy", "gz"))},
              "arm.acceleration": 6, "roll.acceleration": 7, "pitch.acceleration": 8, "arm.speed": 9,
              "roll.angle": 10, "pitch.angle": 11}


def _tighten(factor: np.ndarray, ver: Verification) -> np.ndarray:
    """Shrink each limit that the output grid found broken by the ratio of limit to peak."""
    out = factor.copy()
    for c in ver.violated:
        i = _FACTOR_OF.get(c.name)
        if i is not None:
            bound = c.high if c.peak > 0 else c.low
            out[i] *= min(0.995, 0.995 * abs(bound) / max(abs(c.peak), 1e-12))
    return out


_FAILURES = {
    "Maximum_Iterations_Exceeded": "the solver did not converge within its iteration limit",
    "Invalid_Number_Detected": "the solver did not converge: a NaN or inf came up in the problem's functions",
    "Infeasible_Problem_Detected": "the solver did not converge: it found no point that keeps every limit",
    "Restoration_Failed": "the solver did not converge: its feasibility restoration failed",
    "Line_Search_Failed": "the solver did not converge: its line search found no acceptable step",
    "Diverging_Iterates": "the solver did not converge: its iterates diverged",
    "Regularisation_Failed": "the solver did not converge: its Newton matrix could not be made positive definite",
}


def _failure(status: str, limit_s: float | None) -> str:
    if status == "Maximum_WallTime_Exceeded" or status == "time limit":
        return f"the solver did not converge within the time limit of {limit_s:g} s"
    return _FAILURES.get(status, f"the solver did not converge ({status})") + f" [{status}]"


def _report(best: _Attempt, nlp: _NLP, iterations: int, setup_s: float, solve_s: float, rounds: int,
            tried: list[str], grid: Grid, factor: np.ndarray, kept: _Attempt | None,
            limit_s: float | None, fallbacks: list[str]) -> SolverReport:
    sol, ver = best.sol, best.ver
    stats = sol.stats
    status = str(stats.get("return_status", "unknown"))
    finite = bool(np.all(np.isfinite(sol.x)) and np.all(np.isfinite(sol.u)) and math.isfinite(sol.objective))
    gap = float(np.abs(best.x - sol.x).max()) if finite else float("nan")  # dynamics residual, scaled out
    if kept is not None:
        success, message = True, "the warm start keeps every limit and scores better than the solver's point"
    elif not finite:
        success, message = False, "the solver returned NaN or inf"
    elif not best.converged:
        success, message = False, _failure(status, limit_s)
    elif not ver.ok:
        broken = ", ".join(c.name for c in ver.violated)
        success, message = False, f"limits broken on the output grid after {rounds} tightenings: {broken}"
    else:
        success, message = True, "converged; every limit holds on the output grid"
    return SolverReport(
        success=success, status=status, message=message, iterations=iterations,
        objective=kept.sol.objective if kept is not None else sol.objective, constraint_violation=gap,
        setup_s=setup_s, solve_s=solve_s,
        extra={"nlp_variables": nlp.n_vars, "nlp_constraints": nlp.n_cons, "tighten_rounds": rounds,
               "guesses_tried": tried, "limit_factors": factor.round(6).tolist(), "intervals": grid.n,
               "warm_start_kept": kept is not None, "fallbacks_to_ipopt": fallbacks},
    )
