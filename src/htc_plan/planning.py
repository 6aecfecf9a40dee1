"""One planning call: a problem planned by any method, judged once, and everything said about it.

    result = solve(problem)            # the problem's method (default optimal)
    result.plan, result.verification   # the plan and every named limit checked on its grid
    result.findings                    # what in the demand no motion can produce
    result.solver                      # the planner's report (attempts, hand-overs, iterations)
    result.success, result.code        # exit code 0: every limit kept and the demand feasible
    result.verdict                     # the same in words
    result.summary()                   # summary.json's contents

The command line, compare, report, sensitivity, the studies, the server and the follower all
plan through `solve`; a planner that raises is a result with its reason (the machine held at
rest), never an exception, except for a user's mistake (ProblemError).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .checks.diagnose import Finding, diagnose
from .checks.outcome import Outcome
from .checks.verify import Verification, verify
from .model.errors import ProblemError
from .model.plan import Attempt, Handover, Plan, SolverReport
from .model.problem import Method, Problem
from .output.report import Reading, compare_row, reading, summary
from .output.verdict import plan_verdict
from .planners.base import Cancelled, Hooks, Planned, Planner, failed

if TYPE_CHECKING:
    from .optimal.planner import Solved


def planner(method: Method | str) -> Planner:
    """The planner of a method (the optimal planner is imported only when asked for)."""
    method = Method(method)
    if method is Method.ANALYTIC:
        from .planners.analytic import solve_analytic

        return solve_analytic
    if method is Method.LIMITED:
        from .planners.limited import solve_limited

        return solve_limited
    if method is Method.OPTIMAL:
        from .optimal.planner import solve_optimal

        return solve_optimal
    raise ValueError(f"{method} is not a planner")


@dataclass(frozen=True)
class Result:
    """A problem planned and judged: the plan, its verification (made once), the demand's
    findings, what the report says of the plan (departures and their causes, the vestibular
    load), the verdict in words, and the time it took (s). solved: the optimal planner's grid,
    task and solution (with the limit rows' multipliers) behind the plan; None for the others."""

    problem: Problem
    plan: Plan
    verification: Verification
    findings: tuple[Finding, ...]
    reading: Reading
    verdict: str
    run_time_s: float
    solved: Solved | None = None

    @property
    def outcome(self) -> Outcome:
        return Outcome(self.plan, self.verification, self.findings)

    @property
    def success(self) -> bool:
        return self.outcome.success

    @property
    def code(self) -> int:
        return self.outcome.code

    @property
    def method(self) -> Method:
        return self.plan.method

    @property
    def solver(self) -> SolverReport | None:
        return self.plan.solver

    @property
    def attempts(self) -> tuple[Attempt, ...]:
        return self.solver.attempts if self.solver is not None else ()

    @property
    def handovers(self) -> tuple[Handover, ...]:
        return self.solver.handovers if self.solver is not None else ()

    @property
    def multipliers(self) -> object | None:
        """The limit rows' multipliers where the solver gave them (optimal.backends.Duals), else None."""
        return self.solved.solution.duals if self.solved is not None else None

    def summary(self, **extra: object) -> dict[str, object]:
        """summary.json's contents (a public format), with any extra keys after them
        (machine_variant, sensitivity)."""
        return {**summary(self.problem, self.outcome, self.run_time_s, self.reading, self.verdict), **extra}

    def compare_row(self, label: str | None = None) -> dict[str, object]:
        """Its line of compare's table and compare.json, labelled by its method unless label is given."""
        return compare_row(label or str(self.method), self.outcome, self.run_time_s)


def solve(problem: Problem, method: Method | str | None = None, hooks: Hooks | None = None,
          findings: tuple[Finding, ...] | None = None, warm_start: Plan | None = None) -> Result:
    """Plan problem with method (default: the problem's own) and judge the plan. findings: the
    demand's diagnosis where the caller has it already (several methods on one problem);
    warm_start: a plan the optimal planner starts from instead of the problem's warm start."""
    start = time.perf_counter()
    chosen = Method(method or problem.settings.method)
    problem = problem.with_settings(method=chosen) if chosen != problem.settings.method else problem
    found = diagnose(problem) if findings is None else tuple(findings)
    try:
        if warm_start is not None:
            if chosen is not Method.OPTIMAL:
                raise ValueError(f"a warm start is for the optimal planner, not the {chosen} one")
            from .optimal.planner import solve_optimal

            planned: Planned = solve_optimal(problem, hooks, warm_start)
        else:
            planned = planner(chosen)(problem, hooks)
    except (ProblemError, Cancelled):
        raise
    except Exception as exc:  # noqa: BLE001 - a planner's fault is a result with its reason, never a traceback
        planned = failed(problem, chosen, exc)
    solved = None
    if chosen is Method.OPTIMAL:  # (casadi is imported only where the optimal planner ran)
        from .optimal.planner import Solved

        solved = planned if isinstance(planned, Solved) else None
    return judged(problem, planned.plan, found, planned.verification, start, solved)


def judged(problem: Problem, plan: Plan, findings: tuple[Finding, ...] | None = None,
           verification: Verification | None = None, start: float | None = None,
           solved: Solved | None = None, stops: tuple[tuple[float, str], ...] = ()) -> Result:
    """A plan (made here, or read from a file) judged for problem: verified on its own grid
    unless verification is given, with the demand's findings (diagnosed unless given), its
    reading and verdict; start: the perf_counter time the run began (default: now); stops: when
    a stop to rest began in it (s) and why (the follower's), a cause of what departs after."""
    start = time.perf_counter() if start is None else start
    found = diagnose(problem) if findings is None else tuple(findings)
    checked = verify(plan, problem.machine) if verification is None else verification
    outcome = Outcome(plan, checked, found)
    read = reading(problem, outcome, stops)
    return Result(problem, plan, checked, found, read, plan_verdict(outcome, problem.machine),
                  time.perf_counter() - start, solved)


def sensitivity(result: Result, re_solve: bool = True, on_stage: Callable[[str], None] | None = None) -> list:
    """What each binding limit of an optimal result costs (optimal.sensitivity.Sensitivity,
    ranked): predicted from its multipliers, and re-solved unless re_solve is False."""
    if result.solved is None:
        raise ProblemError(result.problem.source or result.problem.name, "method", str(result.method),
                           "the sensitivity needs an optimal plan (its multipliers)")
    from .optimal.sensitivity import sensitivities

    return sensitivities(result.solved, re_solve=re_solve, on_stage=on_stage)
