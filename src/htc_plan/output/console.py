"""What the command prints: the texts of a judged plan and of a comparison, composed of the
report's tables (the command only prints them)."""

from __future__ import annotations

from ..checks.diagnose import Finding
from ..checks.verify import Verification
from ..model.machine import default_machine
from ..model.plan import Plan
from ..model.problem import Problem
from .costs import sensitivity_text
from .report import (
    Reading,
    compare_table,
    departures_text,
    findings_text,
    limit_table,
    solver_text,
    tracking_table,
    vestibular_text,
)
from .text import wrapped


def plan_text(problem: Problem, plan: Plan, v: Verification, findings: tuple[Finding, ...], read: Reading,
              verdict: str, costs: list[dict] | None = None) -> str:
    """plan's, report's and verify's text: the run, the solver, the findings, the limits (and what
    each costs, with --sensitivity), the tracking, the departures, the trainee's load, the verdict."""
    seat = f", seat reclined {problem.seat_back_deg:g}°" if problem.seat_back_deg else ""
    lines = [f"{problem.name}: method {plan.method}, {len(plan.t)} samples at {problem.rate_hz:g} Hz{seat}"]
    if problem.machine.name != default_machine().name or "=" in problem.machine.name:
        lines.append(f"machine: {problem.machine.name}")
    if plan.solver is not None:
        lines.append(solver_text(plan))
    if findings:
        lines.append(findings_text(findings))
    lines.append(limit_table(v))
    if costs is not None:
        lines.append(sensitivity_text(costs, binding=tuple(c.name for c in v.binding)))
    lines.append(tracking_table(v))
    if read.departures:
        lines.append(departures_text(read.departures))
    lines.append(vestibular_text(read.motion))
    bad = ", ".join(c.name for c in v.violated) or "none"
    binding = ", ".join(c.name for c in v.binding) or "none"
    lines += [f"violated: {bad}\nbinding: {binding}", wrapped(verdict)]
    return "\n".join(lines)


def compare_text(problem: Problem | None, rows: list[dict[str, object]], findings: tuple[Finding, ...], verdict: str,
                 machine_changed: bool = False) -> str:
    """compare's text: the problem (None: not named), the machine where changed, the findings, the
    table, the verdict."""
    lines = []
    if problem is not None:
        lines.append(f"{problem.name}: {len(problem.demand.grid(problem.rate_hz))} samples at {problem.rate_hz:g} Hz")
    if machine_changed and problem is not None:
        lines.append(f"machine: {problem.machine.name}")
    if findings:
        lines.append(findings_text(findings))
    return "\n".join([*lines, compare_table(rows), wrapped(verdict)])


def compare_document(problem: Problem, rows: list[dict[str, object]], findings: tuple[Finding, ...],
                     verdict: str) -> dict[str, object]:
    """compare.json's contents (a public format)."""
    return {"problem": problem.source, "rows": rows, "findings": [f.as_dict() for f in findings], "verdict": verdict}
