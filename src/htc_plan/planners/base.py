"""The planner protocol: every planner is (Problem, Hooks) -> Plan."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from ..model.plan import Plan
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
