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

from ..checks.outcome import Outcome
from ..model.problem import Problem
from ..output.verdict import verdict_word

TRACKED_G = 0.05  # g: a plan within this of its demand is not "stopped" by a binding limit (the reports' threshold)
RETRIED = ("error", "timed out")  # a re-run plans these again: the machine may have been busy or broken
ROW_FILE = "row.json"  # written last, atomically: a folder with it is a finished task (resumable studies)
ERROR_COLUMNS = {"gx": "max_error_gx_g", "gy": "max_error_gy_g", "gz": "max_error_gz_g",
                 "|g|": "max_error_g_magnitude_g"}


@dataclass(frozen=True)
class Job:
    """A named problem to plan; `labels` are extra columns of its row (e.g. the envelope's level
    and onset, or the machine variant), `method` None means the problem's own."""

    name: str
    problem: Problem
    method: str | None = None
    labels: tuple[tuple[str, object], ...] = field(default=())

    @property
    def key(self) -> str:
        """A hash of everything the plan depends on: a finished task with the same key is reused."""
        from ..version import __version__  # a new release plans again

        blob = json.dumps([asdict(self.problem), self.method, list(self.labels), __version__], sort_keys=True,
                          default=_plain)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _plain(x: object) -> object:
    """numpy arrays and enums for the task key (exact: floats as their shortest repr)."""
    return x.tolist() if hasattr(x, "tolist") else str(x)


def finished_row(task: Job, folder: Path) -> dict[str, object] | None:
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


def run_task(task: Job, folder: str) -> dict[str, object]:
    """Plan task.problem, write its outputs (plan.csv, summary.json) in folder, return its row."""
    from ..output.files import jsonable, write_atomic, write_outputs
    from ..planning import solve

    out = Path(folder)
    start = time.perf_counter()
    row: dict[str, object] = {"name": task.name, "source": task.problem.source, **dict(task.labels)}
    try:
        out.mkdir(parents=True, exist_ok=True)
        result = solve(task.problem, task.method)
        write_outputs(out, result.plan, result.summary(run_time_s=time.perf_counter() - start),
                      True, task.problem.machine)
        row |= _outcome_columns(result.outcome)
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


def _outcome_columns(result: Outcome) -> dict[str, object]:
    """A judged plan's columns: verdict, exit code, reason, the largest error per axis and limits."""
    v = result.verification
    verdict, reason = verdict_word(result)
    errors = {e.axis: e.max for e in v.tracking}
    return {
        "method": str(result.plan.method),
        "verdict": verdict,
        "exit_code": result.code,
        "reason": reason,
        "stopped_by": stopped_by(result),
        **{column: errors.get(axis) for axis, column in ERROR_COLUMNS.items()},
        "binding": ";".join(c.name for c in v.binding),
        "violated": ";".join(c.name for c in v.violated),
        "findings": ";".join(f"{f.axis}.{f.kind}" for f in result.findings),
    }


def stopped_by(result: Outcome) -> str:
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
