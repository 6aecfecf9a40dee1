"""The planner protocol: every planner is (Problem, Hooks) -> Planned, a plan and its verification."""

from __future__ import annotations

import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from ..checks.verify import Verification, verify
from ..model.plan import JOINT_COLUMNS, Plan, SolverReport, make_plan
from ..model.problem import Method, Problem
from ..model.status import SolverStatus


class Cancelled(Exception):
    """Raised from a hook to abandon a plan (a newer edit replaced it): planning.solve lets it
    through, as it does a ProblemError, instead of making it a failed plan."""


@dataclass(frozen=True)
class Hooks:
    """What a planner may tell its caller while it works (progress and log lines only); every
    hook is optional."""

    on_iteration: Callable[[int, float], None] | None = None  # (iteration, objective) of a solver
    on_log: Callable[[str], None] | None = None  # the solver's iteration lines (verbose)
    verbose: bool = False  # let the solver print its own output (IPOPT, fatrop)


@dataclass(frozen=True)
class Planned:
    """A planner's answer: its plan and verify's judgement of it on the problem's machine, made
    once, by the planner (each judges its own plans to report on them or to choose one)."""

    plan: Plan
    verification: Verification


class Planner(Protocol):
    def __call__(self, problem: Problem, hooks: Hooks | None = None) -> Planned: ...


def fault_text(exc: BaseException) -> str:
    """An exception in one line: its type, its message and where it was raised (file:line)."""
    last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    where = f" (in {Path(last.filename).name}:{last.lineno})" if last else ""
    return f"{type(exc).__name__}: {exc}{where}"


def failed(problem: Problem, method: Method, exc: Exception) -> Planned:
    """What a planner that raised leaves: no motion (the machine held at rest on the demand's grid,
    which keeps every joint limit and follows nothing) and a failed report with the reason."""
    t = problem.demand.grid(problem.rate_hz)
    joints = np.zeros((len(t), len(JOINT_COLUMNS)))
    report = SolverReport(False, SolverStatus.PLANNER_ERROR, f"the {method} planner raised {fault_text(exc)}; "
                          "there is no plan: the machine stays at rest")
    plan = make_plan(t, joints, problem.demand.sample(t), problem.machine, method, report, point_m=problem.point_m)
    return Planned(plan, verify(plan, problem.machine))
