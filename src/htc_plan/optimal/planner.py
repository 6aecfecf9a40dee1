"""The optimal planner: the declared problem solved on a control grid, checked on the output grid.

The problem itself (states, controls, cost terms, limits) is written once in `declaration`; its
shooting form goes to IPOPT or fatrop, its spline form to the banded interior-point method
(`backends`). This module chooses the guesses, re-solves with tightened limits until `verify`
passes on the output grid, and reports what happened.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from ..checks.verify import Verification, verify
from ..model.plan import Attempt, Handover, Plan, SolverReport, make_plan
from ..model.problem import Method, Problem, WarmStart
from ..model.status import SolverStatus
from ..planners.base import Hooks, Planned
from .backends import Banded, Options, Solution, Task, backend
from .declaration import Terms, cost_terms, data, features, tightened
from .grid import Grid, control_grid, dense, rollout, stage_parameters
from .warmstart import guess_from_plan, initial_state, named_guess

TIGHTEN_ROUNDS = 4
# summary.json's solver.extra.limit_factors keeps its earlier form, a list in this order
# (limit_factors_by_name holds the same by name)
FACTOR_ORDER = ("gx.onset", "gy.onset", "gz.onset", "gx.range", "gy.range", "gz.range", "arm.acceleration",
                "roll.acceleration", "pitch.acceleration", "arm.speed", "roll.angle", "pitch.angle")
SETTLED_ERROR_G = 0.02  # an error this large on a settled plateau means a poor local minimum
MIN_HANDOVER_ITERATIONS = 50  # IPOPT's least budget after the banded method ran out of iterations
NEAR_REST_G = 1.05  # below this |G| the arm is near rest, where it tracks slowly by geometry


def terms_of(problem: Problem) -> Terms:
    """The objective terms a problem asks for."""
    s = problem.settings
    return Terms(tuple(s.weights), s.regularisation, tuple(problem.point_m),  # type: ignore[arg-type]
                 s.rate_weight, s.coupled_weight, s.cone_deg)


def objective(problem: Problem, grid: Grid, x: np.ndarray, u: np.ndarray) -> float:
    """The declared objective at node states x and controls u (physical units), for comparing plans."""
    terms = terms_of(problem)
    k = data(problem.machine, grid.h, terms)
    return sum(cost_terms(x, u, stage_parameters(problem, grid), k, features(problem.machine, terms)).values())


def _settled_error(plan: Plan, settle_s: float = 2.0) -> float:
    """Largest |G error| (g) where the demand is constant for settle_s before and after: a good
    optimum tracks there exactly whenever the level is within the machine's ranges. Plateaus
    near 1 g are left out: there the arm is near rest, and bringing it to rest takes longer than
    settle_s without any fault of the optimum (its deceleration adds a tangential load)."""
    g_ref, t = plan.g_ref, plan.t
    step = np.any(np.abs(np.diff(g_ref, axis=0)) > 1e-12, axis=1)  # changes between i and i+1
    idx = np.arange(len(t))
    last = np.maximum.accumulate(np.where(np.concatenate([[False], step]), idx, 0))
    nxt = np.minimum.accumulate(np.where(np.concatenate([step, [False]]), idx, len(t) - 1)[::-1])[::-1]
    settled = ((t - t[last]) >= settle_s) & ((t[nxt] - t) >= settle_s)
    settled &= np.linalg.norm(g_ref, axis=1) >= NEAR_REST_G
    return float(np.abs(plan.g - g_ref)[settled].max()) if settled.any() else 0.0


@dataclass(frozen=True)
class Solved(Planned):
    """The optimal planner's answer: the plan kept and its verification (made to choose it), and
    what the plan rests on: the problem and grid it was solved on, the task (data, demand, initial
    state), the solve (with the limit rows' multipliers where the solver gives them) and the
    factors its limits were tightened by (for the sensitivity)."""

    problem: Problem
    grid: Grid
    task: Task
    solution: Solution
    factors: Mapping[str, float]


@dataclass(frozen=True)
class _Candidate:
    """One solve and what it gives on the output grid."""

    sol: Solution
    x: np.ndarray  # node states re-integrated from the controls
    plan: Plan
    ver: Verification

    def key(self) -> tuple[bool, bool, float]:
        """Sort key: a converged solve first, then one that keeps the limits, then the lower objective."""
        return (not self.sol.converged, not self.ver.ok, self.sol.objective)


@dataclass
class _Run:
    """The state of one call of plan_optimal: what every attempt needs and what they add up to."""

    problem: Problem
    grid: Grid
    task: Task
    t_out: np.ndarray
    g_ref: np.ndarray
    solver: Banded | object
    iterations: int = 0
    solve_s: float = 0.0
    attempts: list[Attempt] = field(default_factory=list)  # each solve, in order

    def attempt(self, x: np.ndarray, u: np.ndarray, factors: Mapping[str, float], label: str) -> _Candidate:
        """Solve from (x, u); label names the attempt in the report ("analytic guess", "tightening 1")."""
        sol = self.solver.solve(self.task, x, u, factors)
        self.iterations, self.solve_s = self.iterations + sol.iterations, self.solve_s + sol.solve_s
        part = Attempt(label, str(self.problem.settings.solver), sol.iterations, sol.status)
        if (isinstance(self.solver, Banded) and not sol.converged and sol.status is not SolverStatus.TIME_LIMIT
                and sol.resume is not None and time.perf_counter() < self.task.deadline):
            # The banded method ends where its restoration cannot go on: IPOPT goes on from where it stopped.
            # After the banded method's whole iteration budget IPOPT gets a tenth of it: the
            # hand-over is for what the banded method cannot do (a step it cannot find), not for
            # more iterations on a problem that converges slowly for both.
            limit = self.problem.settings.max_iter
            budget = (min(limit, max(MIN_HANDOVER_ITERATIONS, limit // 10))
                      if sol.status is SolverStatus.MAX_ITERATIONS else None)
            more = self.solver.continue_with_ipopt(self.task, sol.resume, factors, budget)
            part = replace(part, handover=Handover(sol.status, more.status, more.iterations))
            self.iterations, self.solve_s = self.iterations + more.iterations, self.solve_s + more.solve_s
            sol = replace(more, solve_s=sol.solve_s + more.solve_s)
        self.attempts.append(part)
        return self.judge(sol)

    def judge(self, sol: Solution) -> _Candidate:
        m = self.problem.machine
        xs = rollout(self.task.x0, sol.u, self.grid.h)
        plan = make_plan(self.t_out, dense(self.grid, xs, sol.u, self.t_out), self.g_ref, m, Method.OPTIMAL,
                         point_m=self.problem.point_m)
        return _Candidate(sol, xs, plan, verify(plan, m))


def plan_optimal(problem: Problem, hooks: Hooks | None = None, warm_start: Plan | None = None) -> Plan:
    """The optimal plan with its report (solve_optimal's plan)."""
    return solve_optimal(problem, hooks, warm_start).plan


def solve_optimal(problem: Problem, hooks: Hooks | None = None, warm_start: Plan | None = None) -> Solved:
    """Plan the whole profile as one NLP, warm-started from warm_start (default: the problem's
    warm start); checked on the output grid and re-solved with tightened limits until verify passes.

    A poor local minimum shows as an error on settled plateaus of the demand, which a good optimum
    tracks exactly: then the NLP is solved again from a second guess and the better kept (not
    where the objective trades tracking for the vestibular load or allows a direction cone: there
    a plateau error can be the optimum's choice).
    """
    hooks = hooks or Hooks()
    total = time.perf_counter()
    m, s = problem.machine, problem.settings
    grid = control_grid(problem)
    options = Options(s.solver, s.max_iter, s.tol, s.time_limit_s, hooks.verbose)
    terms = terms_of(problem)
    solver = backend(m, grid, terms, options)
    k = data(m, grid.h, terms)
    deadline = total + s.time_limit_s if s.time_limit_s else math.inf
    task = Task(grid, k, stage_parameters(problem, grid), initial_state(problem), deadline,
                hooks.on_iteration, hooks.on_log, features(m, terms))
    t_out = problem.demand.grid(problem.rate_hz)
    run = _Run(problem, grid, task, t_out, problem.demand.sample(t_out), solver)
    if warm_start is not None:
        first, (x_guess, u_guess) = "given plan", guess_from_plan(m, grid, warm_start)
    else:
        first, (x_guess, u_guess) = str(s.warm_start), named_guess(problem, grid, s.warm_start)
    setup = time.perf_counter() - total

    factors: dict[str, float] = {}
    tried = [first]
    best = run.attempt(x_guess, u_guess, factors, f"{first} guess")
    traded = task.features.motion_costs or task.features.cone  # plateau errors may then be the optimum's choice
    poor = not traded and _settled_error(best.plan) > SETTLED_ERROR_G
    if (poor or not best.sol.converged) and time.perf_counter() < deadline:
        second = WarmStart.ANALYTIC if first == WarmStart.QUASI_STATIC else WarmStart.QUASI_STATIC
        tried.append(str(second))
        best = min(best, run.attempt(*named_guess(problem, grid, second), factors, f"{second} guess"),
                   key=_Candidate.key)
    rounds = 0
    while not best.ver.ok and rounds < TIGHTEN_ROUNDS and best.sol.converged and time.perf_counter() < deadline:
        broken = {c.name: abs(c.high if c.nearest > 0 else c.low) / max(abs(c.nearest), 1e-12)
                  for c in best.ver.violated}
        factors = tightened(factors, broken)
        best, rounds = run.attempt(best.sol.x, best.sol.u, factors, f"tightening {rounds + 1}"), rounds + 1
    kept = _keep_warm_start(run, u_guess, best)
    report = _report(run, best, kept, setup, rounds, tried, factors, solver)
    chosen = kept or best
    settings = {"control_dt_s": grid.h, "intervals": grid.n, "solver": str(s.solver),
                "warm_start": tried[0], "planning_s": time.perf_counter() - total}
    plan = replace(chosen.plan, solver=report, settings=settings)  # its G is the forward kinematics already
    return Solved(plan, chosen.ver, problem, grid, task, chosen.sol, dict(factors))


def _keep_warm_start(run: _Run, u_guess: np.ndarray, best: _Candidate) -> _Candidate | None:
    """The warm start's own controls, re-integrated, when that plan keeps every limit and scores
    better than the solver's point (a solver never hands back worse than a feasible start)."""
    xs = rollout(run.task.x0, u_guess, run.grid.h)
    score = objective(run.problem, run.grid, xs, u_guess)
    if best.ver.ok and score >= best.sol.objective:
        return None
    kept = run.judge(Solution(xs, u_guess, score, SolverStatus.WARM_START_KEPT, 0, 0.0))
    return kept if kept.ver.ok and (not best.ver.ok or score < best.sol.objective) else None


def _report(run: _Run, best: _Candidate, kept: _Candidate | None, setup_s: float, rounds: int, tried: list[str],
            factors: Mapping[str, float], solver: object) -> SolverReport:
    """The solver's word on its best attempt (status, dynamics gap), and the outcome of the plan
    that is kept (the warm start's own where it keeps every limit and scores better)."""
    sol, ver = best.sol, best.ver
    finite = bool(np.all(np.isfinite(sol.x)) and np.all(np.isfinite(sol.u)) and math.isfinite(sol.objective))
    gap = float(np.abs(best.x - sol.x).max()) if finite else float("nan")  # dynamics residual
    if kept is not None:
        success, message = True, "the warm start keeps every limit and scores better than the solver's point"
    elif not finite:
        success, message = False, "the solver returned NaN or inf"
    elif not sol.converged:
        success, message = False, sol.status.failure(run.problem.settings.time_limit_s, sol.detail)
    elif not ver.ok:
        broken = ", ".join(c.name for c in ver.violated)
        success, message = False, f"limits broken on the output grid after {rounds} tightenings: {broken}"
    else:
        success, message = True, "converged; every limit holds on the output grid"
    return SolverReport(
        success=success, status=sol.status, message=message, iterations=run.iterations,
        objective=(kept or best).sol.objective, constraint_violation=gap, setup_s=setup_s, solve_s=run.solve_s,
        extra={"nlp_variables": solver.n_vars, "nlp_constraints": solver.n_cons, "tighten_rounds": rounds,
               "guesses_tried": tried, "limit_factors": [round(factors.get(n, 1.0), 6) for n in FACTOR_ORDER],
               "limit_factors_by_name": {k: round(v, 6) for k, v in factors.items()},
               "intervals": run.grid.n, "warm_start_kept": kept is not None},
        attempts=tuple(run.attempts),
    )


