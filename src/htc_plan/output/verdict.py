"""The verdict in words: what the exit code means for this problem ("exit 1: the demand asks for
12 g on gx, the machine's range is ±10 g, during 15.01-29.00 s; the plan holds 9.95 g there"),
from the Outcome: the demand's findings, the verification's broken limits and the solver."""

from __future__ import annotations

import numpy as np

from ..checks.diagnose import Finding
from ..checks.outcome import EXIT_LIMIT, EXIT_OK, Outcome
from ..checks.verify import bound_text
from ..model.machine import AXES, Machine
from ..model.plan import Plan
from ..model.problem import Method
from ..model.status import SolverStatus
from .text import fmt_windows

MOST = 3  # findings and broken limits named one by one; the rest counted


def _inside(plan: Plan, f: Finding) -> np.ndarray:
    sel = np.zeros(len(plan.t), dtype=bool)
    for a, b in f.windows:
        sel |= (plan.t >= a) & (plan.t <= b)
    return sel


def _range_text(machine: Machine, axis: str) -> str:
    ax = next(a for a in machine.axes if a.name == axis)
    return f"{bound_text(ax.min_g, ax.max_g)} g"


def finding_text(f: Finding, machine: Machine) -> str:
    """What the demand asks for that the machine cannot give, and when."""
    when = f"during {fmt_windows(f.windows, most=2)}"
    if f.kind == "range":
        return (f"the demand asks for {f.worst:.4g} g on {f.axis}, the machine's range is "
                f"{_range_text(machine, f.axis)}, {when}")
    if f.kind == "hypogravity":
        return f"the demand asks for |G| down to {f.worst:.3g} g, below the 1 g that no motion goes under, {when}"
    if f.kind == "magnitude":
        return (f"the demand asks for |G| up to {f.worst:.4g} g, above the {f.limit:.4g} g of the arm's top speed, "
                f"{when}")
    if f.kind == "onset":
        return (f"the demand asks for {f.worst:.4g} g/s of onset on {f.axis}, the machine's limit is "
                f"{f.limit:g} g/s, {when}")
    if f.kind == "arm-onset":
        return (f"the demand asks for a |G| onset the arm cannot deliver from its speed (it would need "
                f"{f.worst:.3g} rad/s² of arm acceleration, the limit is {f.limit:g} rad/s²), {when}")
    if f.kind == "gz-reversal":
        return (f"the demand reverses Gz in {f.worst:.2f} s where the cabin needs at least {f.limit:.2f} s, "
                f"{when}")
    return f"the demand: {f.kind} on {f.axis} ({f.worst:.4g} {f.unit} against {f.limit:.4g} {f.unit}), {when}"


def held_text(f: Finding, plan: Plan) -> str:
    """What the plan does where the finding is: the value it holds (a range, |G|) or its largest
    departure from the demand there."""
    sel = _inside(plan, f)
    if not sel.any():
        return ""
    if f.kind == "range" and f.axis in AXES:
        x = plan.g[sel, AXES.index(f.axis)]
        return f"; the plan holds {x[int(np.argmax(np.abs(x)))]:.4g} g there"
    mag = np.linalg.norm(plan.g[sel], axis=1)
    if f.kind == "hypogravity":
        return f"; the plan holds |G| at {mag.min():.3g} g there"
    if f.kind == "magnitude":
        return f"; the plan reaches {mag.max():.4g} g"
    err = max(float(np.abs(plan.g[sel] - plan.g_ref[sel]).max()),
              float(np.abs(mag - np.linalg.norm(plan.g_ref[sel], axis=1)).max()))
    return f"; the plan departs from it by up to {err:.3g} g there"


def _when(ws: tuple[tuple[float, float], ...]) -> str:
    if len(ws) == 1:
        return f"during {fmt_windows(ws)}"
    return f"{len(ws)} times from {ws[0][0]:.2f} s to {ws[-1][1]:.2f} s"


def _counted(items: list[str], noun: str) -> list[str]:
    return items[:MOST] + ([f"{len(items) - MOST} more {noun}"] if len(items) > MOST else [])


def plan_verdict(result: Outcome, machine: Machine) -> str:
    """The verdict of a plan (plan, verify, report): its exit code and why, for this problem."""
    plan, v, findings = result.plan, result.verification, result.findings
    if result.code == EXIT_OK:
        worst = max(v.tracking, key=lambda e: e.max)
        return (f"exit {EXIT_OK}: the plan keeps every limit of {machine.name} on its {len(plan.t)}-sample grid and "
                f"the demand is feasible; it follows the demand within {worst.max:.3g} g "
                f"({worst.axis} at {worst.max_time_s:.2f} s)")
    reasons = _counted([finding_text(f, machine) + held_text(f, plan) for f in findings], "findings in the demand")
    worst_first = sorted(v.violated, key=lambda c: c.margin / max(abs(c.high if c.nearest > 0 else c.low), 1.0))
    broken = [f"the plan breaks {c.name} (reaching {c.nearest:.4g} against {c.bound_text()} {c.unit}, "
              f"{_when(c.windows)})" for c in worst_first]
    reasons += _counted(broken, "broken limits")
    s = plan.solver
    if s is not None and not s.success and (plan.method is Method.OPTIMAL or not v.violated):
        failed = f"the solver did not succeed ({s.status}: {s.message})"
        reasons.append(s.message if s.status is SolverStatus.PLANNER_ERROR else failed)
    if findings and v.ok and result.solver_ok:
        reasons.append("the plan itself keeps every limit")
    return f"exit {EXIT_LIMIT}: " + "; ".join(reasons)


def demand_verdict(findings: tuple[Finding, ...], machine: Machine) -> str:
    """The verdict of check: whether anything in the demand is infeasible, and what."""
    if not findings:
        return (f"exit {EXIT_OK}: nothing in the demand is infeasible for {machine.name} (G ranges, onset rates, "
                "|G| from 1 g to the arm's top speed, the arm's onsets, Gz reversals)")
    reasons = _counted([finding_text(f, machine) for f in findings], "findings")
    return f"exit {EXIT_LIMIT}: " + "; ".join(reasons)


def compare_verdict(optimal: Outcome, machine: Machine) -> str:
    """compare exits as the optimal plan does: its verdict, said so."""
    code, _, rest = plan_verdict(optimal, machine).partition(": ")
    return f"{code} (the optimal plan's): {rest}"


def verdict_word(result: Outcome) -> tuple[str, str]:
    """The verdict in one word of a study's table ("ok", "violated", "infeasible", "timed out",
    "solver failed") and its reason in a phrase, by the same order as plan_verdict: a plan that
    breaks a limit is worse than a demand it cannot follow."""
    v = result.verification
    if result.success:
        return "ok", "every limit kept"
    if v.violated:
        return "violated", "breaks " + ", ".join(c.name for c in v.violated)
    if result.findings:
        worst: dict[tuple[str, str], Finding] = {}
        for f in result.findings:  # the worst of each kind on each axis
            key = (f.axis, f.kind)
            if key not in worst or abs(f.worst) > abs(worst[key].worst):
                worst[key] = f
        return "infeasible", "; ".join(f"{f.axis} {f.kind}: {f.worst:.3g} {f.unit} (limit {f.limit:.3g} {f.unit})"
                                       for f in worst.values())
    status = result.plan.solver.status if result.plan.solver is not None else SolverStatus.OTHER
    return ("timed out" if status is SolverStatus.TIME_LIMIT else "solver failed"), f"solver: {status}"
