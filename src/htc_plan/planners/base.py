"""The planner protocol: every planner is (Problem, Hooks) -> Plan."""

from __future__ import annotations

import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from ..model.plan import JOINT_COLUMNS, PLANNER_ERROR, Plan, SolverReport, make_plan
from ..model.problem import Method, Problem


@dataclass(frozen=True)
class Hooks:
    """What a planner may tell its caller while it works; every hook is optional."""

    on_iteration: Callable[[int, float], None] | None = None  # (iteration, objective) of a solver
    on_log: Callable[[str], None] | None = None  # the solver's iteration lines (verbose)
    verbose: bool = False  # let the solver print its own output (IPOPT, fatrop)
    on_result: Callable[[object], None] | None = None  # the optimal planner's solved problem (`optimal.planner.Solved`)


class Planner(Protocol):
    def __call__(self, problem: Problem, hooks: Hooks | None = None) -> Plan: ...


def planner(method: Method | str) -> Planner:
    """The planner of a method (the optimal planner is imported only when asked for)."""
    method = Method(method)
    if method is Method.ANALYTIC:
        from .analytic import plan_analytic

        return plan_analytic
    if method is Method.LIMITED:
        from .limited import plan_limited

        return plan_limited
    from ..optimal.planner import plan_optimal

    return plan_optimal


def fault_text(exc: BaseException) -> str:
    """An exception in one line: its type, its message and where it was raised (file:line)."""
    last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    where = f" (in {Path(last.filename).name}:{last.lineno})" if last else ""
    return f"{type(exc).__name__}: {exc}{where}"


def failed_plan(problem: Problem, method: str, exc: Exception) -> Plan:
    """What a planner that raised leaves: no motion (the machine held at rest on the demand's grid,
    which keeps every joint limit and follows nothing) and a failed report with the reason."""
    t = problem.demand.grid(problem.rate_hz)
    joints = np.zeros((len(t), len(JOINT_COLUMNS)))
    report = SolverReport(False, PLANNER_ERROR, f"the {method} planner raised {fault_text(exc)}; "
                          "there is no plan: the machine stays at rest")
    return make_plan(t, joints, problem.demand.sample(t), problem.machine, method, report,
                     point_m=problem.point_m)
