"""Text tables and the summary.json contents, from a Problem, its Plan and its Verification."""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass

from ..checks.departures import Departure, departures
from ..checks.diagnose import Finding
from ..checks.outcome import Outcome
from ..checks.verify import BINDING_RTOL, LimitCheck, Verification
from ..checks.vestibular import Vestibular, vestibular
from ..model.plan import Plan
from ..model.problem import Method, Problem
from ..version import __version__
from .text import WIDTH, fmt_windows, table
from .verdict import plan_verdict


def _status(c: LimitCheck) -> str:
    return "VIOLATED" if c.violated else ("binding" if c.binding else "ok")


def limit_table(v: Verification) -> str:
    """One row per named limit: the peak (largest magnitude reached) and when, the limit, the
    margin (smallest distance to it) and when, the status by one rule (binding within 1 % of the
    bound, BINDING_RTOL) and the windows of violation."""
    rows = [[c.name, f"{c.peak:.4g}", f"{c.peak_time_s:.3f}", f"{c.bound_text()} {c.unit}",
             f"{c.margin:.4g}", f"{c.nearest_time_s:.3f}", _status(c), fmt_windows(c.windows)] for c in v.checks]
    text = table(["limit", "peak", "at s", "limit", "margin", "at s", "status", "violated during"], rows)
    note = f"\n(binding: within {BINDING_RTOL:.0%} of the bound, at least {BINDING_RTOL:g} of its unit)"
    if any(c.name.endswith(".consistency") for c in v.checks):
        note += ("\n(*.consistency: how far a joint's angle, rate and acceleration columns disagree beyond the "
                 "tolerance\n the grid step and its jerk limit allow, in rad/s; 0: they describe one motion)")
    return text + note


def departures_text(deps: tuple[Departure, ...], most: int = 8) -> str:
    """The departures in time order, each with its largest error and its causes."""
    lines = []
    for d in deps[:most]:
        lines.append(f"departs {d.start_s:.2f}-{d.end_s:.2f} s by up to {d.max_error[d.worst_axis]:.3f} g on "
                     f"{d.worst_axis} (at {d.worst_time_s:.2f} s)")
        lines.append(textwrap.fill(f"because: {d.cause_text()}", WIDTH, initial_indent="  ",
                                   subsequent_indent="    "))
    if len(deps) > most:
        lines.append(f"(+{len(deps) - most} more departures above 0.05 g; all in summary.json)")
    return "\n".join(lines)


def solver_text(plan: Plan) -> str:
    """What the planner said: status and message; for the optimal planner the iterations, adding
    up over the attempts (each guess, each tightening; a banded solve's IPOPT hand-over named)."""
    s = plan.solver
    if s is None:
        return ""
    if plan.method is not Method.OPTIMAL:
        return f"planner: {s.status} ({s.message}); {s.solve_s:.3f} s"
    parts = [f"{a.label}: {a.iterations}" + (f" {a.solver} + {a.handover.ipopt_iterations} IPOPT" if a.handover else "")
             for a in s.attempts]
    detail = f" ({', '.join(parts)})" if len(parts) > 1 or s.handovers else ""
    lines = [f"solver: {s.status} ({s.message}); {s.iterations} iterations{detail}, "
             f"setup {s.setup_s:.3f} s, solve {s.solve_s:.3f} s"]
    for a in s.attempts:
        if a.handover is not None:
            lines.append(f"  {a.label}: the {a.solver} solver stopped ({a.status}) after {a.iterations} iterations; "
                         f"IPOPT went on from its point for {a.handover.ipopt_iterations} ({a.handover.ipopt_status})")
    return "\n".join(lines)


def tracking_table(v: Verification) -> str:
    rows = [[e.axis, f"{e.rms:.4g}", f"{e.max:.4g}", f"{e.max_time_s:.3f}"] for e in v.tracking]
    return table(["error", "rms g", "max g", "max at s"], rows)


def vestibular_text(v: Vestibular) -> str:
    """The vestibular load in three lines: peaks, RMS and time above the detection thresholds, in
    °/s and °/s² as the thresholds and the vestibular literature give them (summary.json keeps rad)."""
    th = v.thresholds
    lines = []
    for key, label, unit, limit in (("|omega|", "cabin angular rate", "°/s", th.rate_deg_per_s),
                                    ("|alpha|", "cabin angular acceleration", "°/s²", th.acceleration_deg_per_s2),
                                    ("|coupled|", "  of it cross-coupled", "°/s²", th.acceleration_deg_per_s2)):
        m = v.measure(key)
        lines.append(f"{label}: peak {math.degrees(m.peak):.3g} {unit} at {m.peak_time_s:.2f} s, RMS "
                     f"{math.degrees(m.rms):.3g} {unit}, above {limit:g} {unit} for {m.time_above_s:.1f} s")
    return "\n".join(lines)


def findings_text(findings: tuple[Finding, ...]) -> str:
    if not findings:
        return "No infeasibility found in the demand."
    lines = [f"{len(findings)} {'infeasibility' if len(findings) == 1 else 'infeasibilities'} in the demand:"]
    for f in findings:
        lines.append(f"- {f.kind} on {f.axis}: worst {f.worst:.4g} {f.unit} against {f.limit:.4g} {f.unit}, "
                     f"during {fmt_windows(f.windows)}. {f.advice}.")
    return "\n".join(lines)


def demand_text(problem: Problem) -> str:
    """A short description of the problem and its demand."""
    d = problem.demand
    t = d.grid(problem.rate_hz)
    g = d.sample(t)
    lines = [f"problem  {problem.name} ({problem.source})",
             f"machine  {problem.machine.name}",
             f"demand   {d.duration_s:.2f} s, {len(d.t)} points, {len(t)} samples at {problem.rate_hz:g} Hz"]
    if problem.seat_back_deg:
        lines.append(f"seat     reclined {problem.seat_back_deg:g}° (the demand's segments were along the body)")
    if any(problem.point_m):
        lines.append(f"point    {problem.point} {list(problem.point_m)} m from the gimbal centre")
    for i, axis in enumerate(("gx", "gy", "gz")):
        lines.append(f"  {axis}  {g[:, i].min():8.3f} .. {g[:, i].max():8.3f} g")
    return "\n".join(lines)


@dataclass(frozen=True)
class Reading:
    """What the report says of a judged plan beyond its verification: where it departs from the
    demand and why, and what the trainee's head feels (computed once for summary.json and text)."""

    departures: tuple[Departure, ...]
    motion: Vestibular


def reading(problem: Problem, result: Outcome, stops: tuple[tuple[float, str], ...] = ()) -> Reading:
    """The departures and their causes (stops: when a stop to rest began, s, and why) and the
    trainee's load."""
    return Reading(departures(result.plan, result.verification, problem.machine, result.findings, stops=stops),
                   vestibular(result.plan, problem.vestibular))


def summary(problem: Problem, result: Outcome, run_time_s: float, read: Reading | None = None,
            verdict: str | None = None) -> dict[str, object]:
    """The contents of summary.json (a public format: extend, never rename); read and verdict:
    the plan's reading and verdict, if already computed."""
    plan, verification, findings = result.plan, result.verification, result.findings
    read = read or reading(problem, result)
    return {
        "htc_plan_version": __version__,
        "problem": problem.source,
        "name": problem.name,
        "machine": problem.machine.name,
        "point": {"name": problem.point, "offset_m": list(problem.point_m),
                  "note": "gx, gy, gz and their demands in plan.csv are G at this cabin point"},
        "method": str(plan.method),
        "rate_hz": problem.rate_hz,
        "settings": {**problem.settings.as_dict(), **plan.settings, "method": str(plan.method)},
        "success": result.success,
        "exit_code": result.code,
        "verdict": verdict if verdict is not None else plan_verdict(result, problem.machine),
        "demand": {
            "duration_s": problem.demand.duration_s,
            "samples": len(plan.t),
            "seat_back_deg": problem.seat_back_deg,
            "feasible": not findings,
            "findings": [f.as_dict() for f in findings],
        },
        "tracking": {e.axis: e.as_dict() for e in verification.tracking},
        "deviations": [d.as_dict() for d in read.departures],
        "limits": [c.as_dict() for c in verification.checks],
        "violated": [c.name for c in verification.violated],
        "binding": [c.name for c in verification.binding],
        "vestibular": read.motion.as_dict(),
        "solver": plan.solver.as_dict() if plan.solver is not None else None,
        "run_time_s": run_time_s,
    }


def compare_row(method: str, result: Outcome, run_time_s: float) -> dict[str, object]:
    """One planner's line of the comparison."""
    v = result.verification
    return {
        "method": method,
        "tracking": {e.axis: {"rms": e.rms, "max": e.max} for e in v.tracking},
        "violated": [c.name for c in v.violated],
        "binding": [c.name for c in v.binding],
        "solver_success": result.solver_ok,
        "solver_message": "" if result.solver_ok else result.plan.solver.message,  # why it did not succeed
        "coupled_peak": vestibular(result.plan).measure("|coupled|").peak,
        "run_time_s": run_time_s,
    }


def compare_table(rows: list[dict[str, object]]) -> str:
    """Tracking RMS/max per axis and |G|, the cross-coupled peak and run time, one row per planner
    (a --vs variant labelled "vs N" there and named below), then each planner's limits violated and
    binding, wrapped to WIDTH columns."""
    axes = ("gx", "gy", "gz", "|g|")
    header = ["method", *[f"{a} rms/max g" for a in axes], "coupled rad/s²", "time s"]
    body, notes, variants = [], [], 0
    for r in rows:
        tr, name = r["tracking"], str(r["method"])
        label = name
        if len(name) > 8:
            variants += 1
            label = f"vs {variants}"
            notes.append(f"{label}: {name}")
        body.append([label, *[f"{tr[a]['rms']:.2g}/{tr[a]['max']:.2g}" for a in axes],
                     f"{r['coupled_peak']:.3g}", f"{r['run_time_s']:.3f}"])
        limits = f"violates {', '.join(r['violated']) or 'none'}; binding {', '.join(r['binding']) or 'none'}"
        if r.get("solver_message"):
            limits += f"; {r['solver_message']}"
        notes.append(textwrap.fill(f"{label}: {limits}", WIDTH, subsequent_indent="  "))
    return table(header, body) + "\n" + "\n".join(notes)
