"""Solver back-ends of the optimal planner, one call shape: solve(task, x, u, factors) -> Solution.

- Banded: the spline form by the banded interior-point method (ipm); when it stops short,
  `continue_with_ipopt` hands its last point to IPOPT on the same spline NLP.
- Shooting: the multiple-shooting form by IPOPT or fatrop (casadi's nlpsol).
Each back-end is built once per structure (machine, grid, objective terms, options) and cached.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, replace
from functools import lru_cache

import casadi as ca
import numpy as np

from ..model.machine import Machine
from ..model.problem import Solver
from ..model.status import SolverStatus
from . import ipm, shooting, spline
from .assembly import WindowNLP, window_nlp
from .buffered import sole_blas_thread
from .declaration import DEFAULT_FEATURES, NX, Features, Terms, bounds, control_scale, declared, features, state_scale
from .grid import Grid


@dataclass(frozen=True)
class Task:
    """One problem on one grid: what a back-end needs besides its structure."""

    grid: Grid
    k: np.ndarray  # declaration data
    par: np.ndarray  # (N, NPAR) stage parameters
    x0: np.ndarray  # initial state (physical)
    deadline: float = math.inf
    on_iteration: Callable[[int, float], None] | None = None
    on_log: Callable[[str], None] | None = None
    features: Features = DEFAULT_FEATURES  # which optional terms and rows the problem declares
    # physical (low, high) of named limit rows in the last END_INTERVALS intervals, or from
    # interval end_from on (a stop's rest at the end of its horizon, or from end_from on); the
    # banded back-end only
    at_end: tuple[tuple[str, float, float], ...] = ()
    end_from: int | None = None
    duals: Duals | None = None  # the banded back-end's multipliers to start from (a warm start), else its own


END_INTERVALS = 2  # Task.at_end bounds the rows of this many last intervals


def row_bounds(task: Task, factors: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Scaled (low, high) of every row of every interval, (N, rows): the declared bounds times
    factors, and task.at_end's in the last END_INTERVALS intervals or from task.end_from on
    (read-only; kept for the last few tasks' data, factors and ends: a follower asks twice a cycle)."""
    key = tuple(sorted(factors.items()))
    first = task.grid.n - END_INTERVALS if task.end_from is None else task.end_from
    return _row_bounds(np.asarray(task.k, dtype=float).tobytes(), task.grid.n, key, task.features, task.at_end,
                       max(first, 0))


@lru_cache(maxsize=8)
def _row_bounds(k_bytes: bytes, n: int, factors: tuple[tuple[str, float], ...], f: Features,
                at_end: tuple[tuple[str, float, float], ...], first: int) -> tuple[np.ndarray, np.ndarray]:
    k = np.frombuffer(k_bytes)
    lo, hi = (np.tile(b, (n, 1)) for b in bounds(k, dict(factors), f=f))
    if at_end:
        d = declared(f)
        scale = np.asarray(d.scales(k), dtype=float).ravel()
        last = slice(first, None)
        for name, low, high in at_end:
            rows = [i for i, row in enumerate(d.row_names) if row == name]
            if not rows:
                raise ValueError(f"{name} is not a limit row")
            for i in rows:
                lo[last, i], hi[last, i] = low / scale[i], high / scale[i]
    for b in (lo, hi):
        b.setflags(write=False)
    return lo, hi


@dataclass(frozen=True)
class Duals:
    """The multipliers of the declared limit rows at a solve's point (scaled rows, each divided by
    its scale as the solvers see it): low and high (N, rows), both >= 0, of the rows' lower and
    upper bounds. Every row belongs to one interval, so the whole problem's multipliers are these
    arrays; a limit's multiplier is the sum over its rows."""

    low: np.ndarray
    high: np.ndarray
    source: str  # the solver that computed them: "banded", "ipopt" or "fatrop"

    @staticmethod
    def of_signed(lam: np.ndarray, source: str) -> Duals:
        """From casadi's signed lam_g (N, rows): positive where an upper bound is active."""
        return Duals(np.maximum(-lam, 0.0), np.maximum(lam, 0.0), source)


@dataclass(frozen=True)
class Solution:
    """A solve's point in physical units and how it ended."""

    x: np.ndarray  # node states (N+1, 8)
    u: np.ndarray  # jerks (N, 3)
    objective: float
    status: SolverStatus
    iterations: int
    solve_s: float
    y: np.ndarray | None = None  # the spline coefficients (scaled), where the back-end has them
    resume: np.ndarray | None = None  # where another solver may go on from (banded: y, or its start)
    detail: str = ""  # the solver's own word for a status htc_plan does not name
    duals: Duals | None = None  # the limit rows' multipliers, where the solver hands them back

    @property
    def converged(self) -> bool:
        return self.status.converged


@dataclass(frozen=True)
class Options:
    """Solver options that shape a back-end (and so its cache key)."""

    solver: Solver
    max_iter: int
    tol: float
    time_limit_s: float | None
    verbose: bool


class _Iterations(ca.Callback):
    """IPOPT's per-iteration hook: hands (iteration, objective) to whoever listens now."""

    def __init__(self, nx: int, ng: int, npar: int) -> None:
        ca.Callback.__init__(self)
        self.sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "p": npar, "lam_p": npar, "f": 1}
        self.listener: Callable[[int, float], None] | None = None
        self.count = 0
        self.raised: Exception | None = None  # what the listener raised (casadi would swallow it)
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
        """0: go on; 1 (the listener raised, e.g. Cancelled): the solver is asked to stop here, and
        the exception is raised again once it has (casadi turns an exception in a callback into a
        failed solve, which would start the next attempt)."""
        self.count += 1
        if self.listener is not None:
            try:
                self.listener(self.count, float(arg[ca.nlpsol_out().index("f")]))
            except Exception as exc:  # noqa: BLE001 - kept and raised after the solve
                self.raised = exc
                return [1]
        return [0]


@dataclass(frozen=True)
class NlpResult:
    """One solve of casadi's nlpsol: its point (scaled variables), objective, status, iterations and
    time (s), the constraints' multipliers (casadi's sign: positive where an upper bound is active)
    and the solver's own word for a status htc_plan does not name."""

    w: np.ndarray
    objective: float
    status: SolverStatus
    iterations: int
    solve_s: float
    lam_g: np.ndarray
    detail: str


class _Nlpsol:
    """casadi's nlpsol on a window NLP, quiet unless verbose, interruptible, with iteration hook."""

    def __init__(self, nlp: WindowNLP, solver: Solver, o: Options, fatrop_structure: dict | None = None) -> None:
        opts: dict[str, object] = {"print_time": False, "error_on_fail": False}
        limit = {"max_wall_time": o.time_limit_s} if o.time_limit_s else {}
        self.hook = None
        if solver is Solver.IPOPT:
            opts["ipopt"] = {"max_iter": o.max_iter, "tol": o.tol, "print_level": 5 if o.verbose else 0, "sb": "yes",
                             "mu_strategy": "adaptive", "constr_viol_tol": 1e-9, **limit}
            opts.update(nlp.functions)
            self.hook = _Iterations(int(nlp.w.shape[0]), int(nlp.g.shape[0]), int(nlp.par.shape[0]))
            opts["iteration_callback"] = self.hook
        else:  # fatrop takes the derivative functions through casadi's function cache
            names = {"jac_g": "nlp_jac_g", "grad_f": "nlp_grad_f", "hess_lag": "nlp_hess_l"}
            opts["cache"] = {names[k]: fn for k, fn in nlp.functions.items()}
            opts.update(structure_detection="manual", **(fatrop_structure or {}))
            opts["fatrop"] = {"max_iter": o.max_iter, "tol": o.tol, "print_level": 10 if o.verbose else 0, **limit}
        self.fn = ca.nlpsol("htc", str(solver), {"x": nlp.w, "p": nlp.par, "f": nlp.f, "g": nlp.g}, opts)
        self.verbose, self.max_iter = o.verbose, o.max_iter
        self.n_vars, self.n_cons = int(nlp.w.shape[0]), int(nlp.g.shape[0])

    def __call__(self, task: Task, w0: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, lbg: np.ndarray,
                 ubg: np.ndarray) -> NlpResult:
        start = time.perf_counter()
        if self.hook is not None:
            self.hook.count, self.hook.listener, self.hook.raised = 0, task.on_iteration, None
        try:
            with quiet(not self.verbose), _interruptible() as interrupted:
                res = self.fn(x0=w0, p=task.par.ravel(), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        finally:
            raised = self.hook.raised if self.hook is not None else None
            if self.hook is not None:
                self.hook.count, self.hook.listener, self.hook.raised = 0, None, None
        if interrupted:  # casadi turns Ctrl-C into a failed solve; make it an interrupt again
            raise KeyboardInterrupt
        if raised is not None:  # the iteration listener's exception (a replaced edit's Cancelled)
            raise raised
        stats = dict(self.fn.stats())
        status = SolverStatus.of(stats, self.max_iter)
        return NlpResult(np.asarray(res["x"]).ravel(), float(res["f"]), status, int(stats.get("iter_count", 0) or 0),
                         time.perf_counter() - start, np.asarray(res["lam_g"], dtype=float).ravel(),
                         str(stats.get("return_status", "")) if status is SolverStatus.OTHER else "")


class Shooting:
    """The multiple-shooting form by IPOPT or fatrop."""

    def __init__(self, m: Machine, grid: Grid, terms: Terms, o: Options) -> None:
        n = grid.n
        nlp = shooting.build(m, n, grid.h, terms, str(o.solver))
        structure = {"N": n, "nx": [NX] * (n + 1), "nu": [shooting.NU] * n + [0],
                     "ng": [declared(features(m, terms)).rows] * n + [0]}
        self.nlpsol = _Nlpsol(nlp, o.solver, o, structure)
        self.xs, self.us = state_scale(m), control_scale(m)
        self.options = o
        self.n_vars, self.n_cons = self.nlpsol.n_vars, self.nlpsol.n_cons

    def solve(self, task: Task, x: np.ndarray, u: np.ndarray, factors: Mapping[str, float]) -> Solution:
        if task.at_end:
            raise ValueError("bounds at the end of the horizon (Task.at_end) are for the banded back-end")
        n = task.grid.n
        w0 = shooting.pack(x, u, self.xs, self.us)
        lbx, ubx = np.full(len(w0), -np.inf), np.full(len(w0), np.inf)
        lbx[:NX] = ubx[:NX] = w0[:NX] = task.x0 / self.xs
        lo, hi = bounds(task.k, factors, f=task.features)
        gap = np.zeros(NX)
        lbg, ubg = np.tile(np.concatenate([gap, lo]), n), np.tile(np.concatenate([gap, hi]), n)
        r = self.nlpsol(task, w0, lbx, ubx, lbg, ubg)
        xs, us = shooting.unpack_variables(r.w, n, self.xs, self.us)
        lam = r.lam_g.reshape(n, -1)[:, NX:]  # each interval: its gap rows, then the limit rows
        return Solution(xs, us, r.objective, r.status, r.iterations, r.solve_s, detail=r.detail,
                        duals=Duals.of_signed(lam, str(self.options.solver)))


class Banded:
    """The spline form by the banded interior-point method, with IPOPT on the same NLP behind it."""

    def __init__(self, m: Machine, grid: Grid, terms: Terms, o: Options, threads: int | None = None) -> None:
        self.m, self.grid, self.terms, self.options = m, grid, terms, o
        self.fns = spline.stage_functions(m, grid.n, grid.h, terms, threads)
        self.n_vars, self.n_cons = spline.NB * grid.n, declared(features(m, terms)).rows * grid.n

    def solve(self, task: Task, x: np.ndarray, u: np.ndarray, factors: Mapping[str, float]) -> Solution:
        start_x = x.copy()
        start_x[0] = task.x0
        c0 = spline.tracked_coefficients(self.m, start_x, task.grid.h)
        return self.solve_from(task, c0.ravel(), factors)

    def solve_from(self, task: Task, y0: np.ndarray, factors: Mapping[str, float]) -> Solution:
        lo, hi = row_bounds(task, factors)
        start = time.perf_counter()
        with sole_blas_thread():
            res = ipm.solve(self.fns, task.par, y0, lo, hi, spline.STRUCTURE, max_iter=self.options.max_iter,
                            tol=self.options.tol, deadline=task.deadline, callback=_ipm_listener(task),
                            duals=None if task.duals is None else (task.duals.low, task.duals.high))
        sol = replace(self._solution(res.y, res.objective, res.status, res.iterations, time.perf_counter() - start),
                      detail=res.detail)
        if res.point is not None:
            sol = replace(sol, duals=Duals(res.point.lam_l, res.point.lam_u, "banded"))
        lost = res.status in (SolverStatus.DIVERGING, SolverStatus.INVALID_NUMBER) or not np.all(np.isfinite(res.y))
        return replace(sol, resume=y0.copy() if lost else sol.y)  # from a diverged point, go on from the start

    def continue_with_ipopt(self, task: Task, y: np.ndarray, factors: Mapping[str, float],
                            max_iter: int | None = None) -> Solution:
        """IPOPT on the same spline NLP from the point where the banded method stopped (within
        max_iter iterations; default the planner's own limit)."""
        o = self.options if max_iter is None else replace(self.options, max_iter=max_iter)
        nlpsol = _spline_ipopt(self.m, self.grid.n, self.grid.h, self.terms, o)
        lbx, ubx = np.full(len(y), -np.inf), np.full(len(y), np.inf)
        fixed = spline.STRUCTURE.fixed
        lbx[:fixed] = ubx[:fixed] = y[:fixed]
        lo, hi = row_bounds(task, factors)
        r = nlpsol(task, y, lbx, ubx, lo.ravel(), hi.ravel())
        return replace(self._solution(r.w, r.objective, r.status, r.iterations, r.solve_s), detail=r.detail,
                       duals=Duals.of_signed(r.lam_g.reshape(task.grid.n, -1), "ipopt"))

    def _solution(self, y: np.ndarray, f: float, status: SolverStatus, iters: int, secs: float) -> Solution:
        xs, us = spline.states_and_inputs(self.m, y.reshape(-1, spline.NB), self.grid.h)
        return Solution(xs, us, f, status, iters, secs, y.copy())


@lru_cache(maxsize=4)
def _spline_ipopt(m: Machine, n: int, h: float, terms: Terms, o: Options
                  ) -> _Nlpsol:
    nlp = window_nlp(spline.stage_function(m, h, terms), n, spline.NB, upper_hessian=True)
    return _Nlpsol(nlp, Solver.IPOPT, Options(Solver.IPOPT, o.max_iter, o.tol, o.time_limit_s, o.verbose))


def _ipm_listener(task: Task) -> Callable[[ipm.Iterate], None] | None:
    if task.on_iteration is None and task.on_log is None:
        return None

    def listen(it: ipm.Iterate) -> None:
        if task.on_iteration is not None:
            task.on_iteration(it.iteration, it.objective)
        if task.on_log is not None:
            task.on_log(it.line())

    return listen


Backend = Banded | Shooting


@lru_cache(maxsize=16)
def backend(m: Machine, grid: Grid, terms: Terms, o: Options) -> Backend:
    """The back-end of this structure (cached: the demand enters through the Task)."""
    if o.solver is Solver.BANDED:
        return Banded(m, grid, terms, o)
    return Shooting(m, grid, terms, o)


@contextlib.contextmanager
def _interruptible() -> Iterator[list[bool]]:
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
def quiet(on: bool) -> Iterator[None]:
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
