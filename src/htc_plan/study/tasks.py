"""One task of a study: one problem planned, judged and written, returning its row of the table.

A task runs wherever the engine puts it (this process, a local worker process or a cluster's
worker); it never raises: a planner that fails, or any error, becomes a row with its reason.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..model.problem import Problem

TRACKED_G = 0.05  # g: a plan within this of its demand is not "stopped" by a binding limit (the reports' threshold)
RETRIED = ("error", "timed out")  # a re-run plans these again: the machine may have been busy or broken
ROW_FILE = "row.json"  # written last, atomically: a folder with it is a finished task (resumable studies)
ERROR_COLUMNS = {"gx": "max_error_gx_g", "gy": "max_error_gy_g", "gz": "max_error_gz_g",
                 "|g|": "max_error_g_magnitude_g"}


@dataclass(frozen=True)
class Task:
    """A named problem to plan; `labels` are extra columns of its row (e.g. the envelope's level
    and onset, or the machine variant), `method` None means the problem's own."""

    name: str
    problem: Problem
    method: str | None = None
    labels: tuple[tuple[str, object], ...] = field(default=())

    @property
    def key(self) -> str:
        """A hash of everything the plan depends on: a finished task with the same key is reused."""
        from .. import __version__  # a new release plans again

        blob = json.dumps([asdict(self.problem), self.method, list(self.labels), __version__], sort_keys=True,
                          default=_plain)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _plain(x: object) -> object:
    """numpy arrays and enums for the task key (exact: floats as their shortest repr)."""
    return x.tolist() if hasattr(x, "tolist") else str(x)


def finished_row(task: Task, folder: Path) -> dict[str, object] | None:
    """The row of an earlier run of the same task in folder, or None."""
    try:
        row = json.loads((folder / ROW_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if row.get("key") != task.key or row.get("verdict") in RETRIED:
        return None
    return row


def _worker() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return "local"


def run_task(task: Task, folder: str) -> dict[str, object]:
    """Plan task.problem, write its outputs (plan.csv, summary.json) in folder, return its row."""
    from .. import judge, plan, write_outputs
    from ..output.files import jsonable, write_atomic

    out = Path(folder)
    start = time.perf_counter()
    row: dict[str, object] = {"name": task.name, "source": task.problem.source, **dict(task.labels)}
    try:
        out.mkdir(parents=True, exist_ok=True)
        result = judge(plan(task.problem, task.method), task.problem)
        elapsed = time.perf_counter() - start
        write_outputs(out, task.problem, result, elapsed)
        row |= _outcome_columns(result)
    except Exception as exc:  # noqa: BLE001 - a study never ends for one task: the row says why
        from ..planners.base import fault_text

        row |= {"method": task.method or str(task.problem.settings.method), "verdict": "error", "exit_code": 1,
                "reason": fault_text(exc)}
    row |= {"planning_time_s": round(time.perf_counter() - start, 4), "worker": _worker(), "key": task.key}
    try:
        write_atomic(out / ROW_FILE, json.dumps(jsonable(row), indent=1) + "\n")
    except OSError:
        pass  # the row still reaches the table; only resuming this task is lost
    return row


def _outcome_columns(result) -> dict[str, object]:  # noqa: ANN001
    """A judged plan's columns: verdict, exit code, reason, the largest error per axis and limits."""
    v = result.verification
    if result.success:
        verdict, reason = "ok", "every limit kept"
    elif v.violated:  # the plan itself breaks a limit: worse than a demand it cannot follow
        verdict, reason = "violated", "breaks " + ", ".join(c.name for c in v.violated)
    elif result.findings:
        verdict = "infeasible"
        worst: dict[tuple[str, str], object] = {}
        for f in result.findings:  # the worst of each kind on each axis
            key = (f.axis, f.kind)
            if key not in worst or abs(f.worst) > abs(worst[key].worst):
                worst[key] = f
        reason = "; ".join(f"{f.axis} {f.kind}: {f.worst:.3g} {f.unit} (limit {f.limit:.3g} {f.unit})"
                           for f in worst.values())
    else:
        status = str(result.plan.solver.status)
        verdict = "timed out" if "WallTime" in status or "time" in status.lower() else "solver failed"
        reason = f"solver: {status}"
    errors = {e.axis: e.max for e in v.tracking}
    return {
        "method": result.plan.method,
        "verdict": verdict,
        "exit_code": result.code,
        "reason": reason,
        "stopped_by": stopped_by(result),
        **{column: errors.get(axis) for axis, column in ERROR_COLUMNS.items()},
        "binding": ";".join(c.name for c in v.binding),
        "violated": ";".join(c.name for c in v.violated),
        "findings": ";".join(f"{f.axis}.{f.kind}" for f in result.findings),
    }


def stopped_by(result) -> str:  # noqa: ANN001
    """What keeps the plan from the demand: the first finding of the demand check (an infeasible
    demand), else the first violated limit, else the binding limit nearest the largest G error,
    else "" (the plan tracks within its limits, or its largest error is under TRACKED_G)."""
    if result.findings:
        f = result.findings[0]
        return f"{f.axis}.{f.kind}"
    v = result.verification
    if v.violated:
        return v.violated[0].name
    worst = max(v.tracking, key=lambda e: e.max)
    if worst.max < TRACKED_G:
        return ""
    near = [c for c in v.binding if c.binding_windows]
    if not near:
        return ""
    gap = [min(max(a - worst.max_time_s, worst.max_time_s - b, 0.0) for a, b in c.binding_windows) for c in near]
    return near[gap.index(min(gap))].name
