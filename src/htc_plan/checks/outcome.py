"""A plan's outcome: its verification, whether it is a success, and the exit code that says so."""

from __future__ import annotations

from dataclasses import dataclass

from ..model.machine import Machine
from ..model.plan import Plan
from .diagnose import Finding
from .verify import Verification, verify

EXIT_OK, EXIT_LIMIT, EXIT_INPUT = 0, 1, 2


@dataclass(frozen=True)
class Outcome:
    """A plan judged: success when it keeps every limit on its output grid, its solver (if any)
    succeeded and nothing in the demand is infeasible; exit code 0 then, else 1."""

    plan: Plan
    verification: Verification
    findings: tuple[Finding, ...]

    @property
    def solver_ok(self) -> bool:
        return self.plan.solver is None or self.plan.solver.success

    @property
    def success(self) -> bool:
        return self.verification.ok and self.solver_ok and not self.findings

    @property
    def code(self) -> int:
        return EXIT_OK if self.success else EXIT_LIMIT


def outcome(plan: Plan, machine: Machine, findings: tuple[Finding, ...] = ()) -> Outcome:
    """Verify plan on machine and judge it (findings: what diagnose found in the demand)."""
    return Outcome(plan, verify(plan, machine), tuple(findings))
